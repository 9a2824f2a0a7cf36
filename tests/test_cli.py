"""The command line, driven as a user or another program would: subprocesses and pipes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from zeroplay.games import GAMES
from zeroplay.games.registry import GAME_MODULES as GAME_NAMES


def zeroplay(*args: str, stdin: str = "", timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "zeroplay.cli.main", *args],
        input=stdin, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip


def test_cli_game_names_match_the_registry():
    assert set(GAME_NAMES) == set(GAMES)


def test_help_lists_the_commands_and_version_prints():
    result = zeroplay("--help")
    assert result.returncode == 0
    for command in ("analyze", "play", "arena", "bench", "eval", "report"):
        assert command in result.stdout
    version = zeroplay("--version")
    assert version.returncode == 0 and version.stdout.startswith("zeroplay 0.")


@pytest.mark.parametrize(
    "args",
    [
        ("analyze", "--game", "chess"),
        ("analyze",),
        ("analyze", "--game", "connect4", "--frobnicate"),
        ("arena", "random", "random", "--game", "connect4", "--games", "0"),
        ("nosuchcommand",),
    ],
)
def test_bad_arguments_give_one_line_and_status_2(args):
    result = zeroplay(*args)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr


def test_unknown_agent_is_one_line_status_2():
    result = zeroplay("analyze", "--game", "connect4", "--agent", "mcts:x")
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "mcts:x" in result.stderr


def test_analyze_fields_and_errors():
    lines = ["4453", "", "1111111", "1212121", "4x", "123456789", "12121212"]
    result = zeroplay("analyze", "--game", "connect4", "--agent", "random", "--seed", "1",
                      stdin="\n".join(lines))
    assert result.returncode == 0
    records = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["moves"] for r in records] == lines
    first = records[0]
    assert first["to_move"] == 1 and not first["terminal"] and first["winner"] is None
    assert first["legal"] == list("1234567") and first["best"] in first["legal"]
    assert records[1]["to_move"] == 1
    assert "move 7" in records[2]["error"] and "full" in records[2]["error"]
    won = records[3]
    assert won["terminal"] and won["winner"] == 1 and won["best"] is None and won["legal"] == []
    assert "move 2" in records[4]["error"]
    assert "move 8" in records[5]["error"]
    assert "over" in records[6]["error"]


def test_analyze_random_agent_is_reproducible_with_a_seed():
    stdin = "\n".join(["", "4", "44", "444"] * 20)
    runs = [zeroplay("analyze", "--game", "connect4", "--agent", "random", "--seed", "5",
                     stdin=stdin).stdout
            for _ in range(2)]
    assert runs[0] == runs[1]
    bests = {json.loads(line)["best"] for line in runs[0].splitlines()}
    assert len(bests) > 3  # random, not constant


def test_analyze_answers_each_line_before_the_next_arrives():
    # Interactive use: write one line, read its answer, then write the next.
    process = subprocess.Popen(
        [sys.executable, "-m", "zeroplay.cli.main", "analyze", "--game", "tictactoe", "--agent",
         "random"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        for moves, to_move in (("", 1), ("5", 2), ("51", 1)):
            process.stdin.write(moves + "\n")
            process.stdin.flush()
            record = json.loads(process.stdout.readline())
            assert record["moves"] == moves and record["to_move"] == to_move
    finally:
        process.stdin.close()
        assert process.wait(timeout=60) == 0


def test_analyze_mcts_reports_policy_value_visits():
    result = zeroplay("analyze", "--game", "connect4", "--agent", "mcts:300",
                      stdin="445566\n")
    record = json.loads(result.stdout)
    assert record["best"] in ("3", "7")
    assert sum(record["visits"].values()) == 300
    assert abs(sum(record["policy"].values()) - 1) < 1e-3
    assert record["value"] == 1.0  # a proven win


def test_analyze_perfect_tictactoe():
    result = zeroplay("analyze", "--game", "tictactoe", "--agent", "perfect",
                      stdin="1524\n\n")
    first, empty = (json.loads(line) for line in result.stdout.splitlines())
    assert first["best"] == "3" and first["value"] == 1.0  # X completes 1-2-3
    assert empty["value"] == 0.0


def play(stdin: str, *extra: str) -> subprocess.CompletedProcess:
    return zeroplay("play", "--human", "--game", "connect4", "--agent", "mcts:50",
                    "--seed", "3", *extra, stdin=stdin)


def test_play_handles_garbage_and_illegal_moves():
    result = play("hello\n9\n0\n\n4\nhelp\nhint\nundo\nundo\n4\n")
    assert result.returncode == 0
    out = result.stdout
    assert "'hello' is not a move or a command" in out
    assert "there is no move 9" in out and "there is no move 0" in out
    assert "Commands:" in out and "hint: " in out
    assert "took back your last move" in out and "nothing to undo" in out
    assert out.count("engine plays") == 2  # after each of the two moves 4
    assert "end of input" in out
    assert "Traceback" not in result.stderr


def test_play_reports_a_full_column():
    # Column 1 filled by both sides (no four), so the game goes on and 1 must be refused.
    result = play("1\n2\n", "--position", "111111")
    assert "1 is not legal here: that column is full" in result.stdout
    assert "your move (2, 3, 4, 5, 6, 7; or help)" in result.stdout
    assert result.stdout.count("engine plays") == 1  # after the legal 2


def test_undo_recomputes_the_legal_moves():
    result = zeroplay("play", "--human", "--game", "tictactoe", "--agent", "mcts:50",
                      "--seed", "0", stdin="5\nundo\n5\n")
    out = result.stdout
    assert "took back your last move" in out
    after_undo = out.split("took back your last move")[1]
    assert "your move (1, 2, 3, 4, 5, 6, 7, 8, 9; or help)" in after_undo
    assert "not legal" not in out and out.count("engine plays") == 2


def test_play_marks_the_last_move_and_echoes_piped_moves():
    result = play("4\n")
    out = result.stdout
    assert "your move (1, 2, 3, 4, 5, 6, 7; or help): 4\n" in out  # the move read, echoed
    board_after = out.split("your move (1, 2, 3, 4, 5, 6, 7; or help): 4\n")[1]
    assert "| . . .[X]. . . |" in board_after.splitlines()[5]  # bottom row, column 4
    assert "Another game" not in out  # piped input: no offer of another game
    assert "Evaluations: -1.00 lost" in out  # the scale, explained once at the start
    assert "-0.00" not in out


def test_a_long_bad_line_is_cut():
    result = play("x" * 5000 + "\n")
    line = next(text for text in result.stdout.splitlines()
                if "is not a move or a command" in text)
    assert len(line) < 120 and "..." in line


def test_play_to_the_end_names_the_winner():
    # The human plays every column in turn; the engine wins, and says where its four is.
    moves = "\n".join(str(1 + i % 7) for i in range(200)) + "\n"
    result = zeroplay("play", "--human", "--game", "connect4", "--agent", "mcts:200",
                      "--seed", "1", stdin=moves)
    assert result.returncode == 0
    assert "Game over: the engine wins (player 2)." in result.stdout
    final_board = result.stdout.split("winning line:")[0].rstrip().splitlines()[-8:]
    assert final_board[-1].split() == list("1234567")
    line = result.stdout.split("winning line: ")[1].splitlines()[0].split(", ")
    assert len(line) >= 4 and all(cell.startswith("column ") for cell in line)
    assert any("[O]" in row for row in final_board)  # the winning move is marked


def test_play_quit_and_human_second():
    result = zeroplay("play", "--human", "--game", "tictactoe", "--agent", "perfect",
                      "--human-second", stdin="quit\n")
    assert result.returncode == 0
    assert result.stdout.count("engine plays") == 1 and "bye" in result.stdout


def test_arena_json_counts_add_up():
    result = zeroplay("arena", "mcts:100", "random", "--game", "connect4", "--games", "20",
                      "--json")
    assert result.returncode == 0, result.stderr
    record = json.loads(result.stdout)
    assert record["games"] == 20
    assert record["wins"] + record["draws"] + record["losses"] == 20
    assert record["score"] == (record["wins"] + 0.5 * record["draws"]) / 20
    assert record["wins"] >= 18
    if record["losses"] + record["draws"]:  # an estimate inside its interval
        assert record["elo_low"] <= record["elo"] <= record["elo_high"]
    else:  # a perfect score: a lower bound alone, no estimate or upper bound
        assert record["elo"] is None and record["elo_high"] is None
    assert record["elo_low"] > 0  # 18+ wins in 20: clearly stronger


def test_sims_0_plays_the_raw_policy_against_agents_without_simulations():
    from zeroplay.games import TICTACTOE
    from zeroplay.play.agents import AgentSpecError, PolicyAgent, RandomAgent, make_agent

    result = zeroplay("arena", "checkpoints/tictactoe.pt", "random", "--game", "tictactoe",
                      "--sims", "0", "--games", "4", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["games"] == 4
    assert isinstance(make_agent("random", TICTACTOE, simulations=0), RandomAgent)
    assert isinstance(make_agent("checkpoints/tictactoe.pt", TICTACTOE, simulations=0),
                      PolicyAgent)
    assert make_agent("mcts:30", TICTACTOE, simulations=0).config.simulations == 30
    with pytest.raises(AgentSpecError, match="bare mcts"):
        make_agent("mcts", TICTACTOE, simulations=0)


def test_configure_changes_what_the_next_search_spends():
    from zeroplay.games import TICTACTOE
    from zeroplay.play.agents import make_agent

    agent = make_agent("mcts:30", TICTACTOE, simulations=0)
    state = TICTACTOE.initial_state()
    assert agent.analyze(state).simulations == 30
    agent.configure(agent.config.with_(simulations=7))
    assert agent.searcher.config.simulations == 7
    assert agent.analyze(state).simulations == 7
