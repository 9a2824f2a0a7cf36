"""Mistake rates against perfect play (``zeroplay.evaluate.mistakes``, ``zeroplay eval``)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from zeroplay.evaluate import mistakes as evaluation
from zeroplay.evaluate.mistakes import (
    STAGES,
    PositionFileError,
    evaluate_agent,
    load_positions,
    raw_network_mistake_rate,
    read_positions,
    solved_positions,
)
from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.games import reference_rules as rules
from zeroplay.net.network import NetworkConfig, NetworkEvaluator, PolicyValueNet
from zeroplay.play.agents import Agent, Analysis, PolicyAgent, make_agent

ROOT = Path(__file__).resolve().parent.parent


def zeroplay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args], capture_output=True,
                          text=True, timeout=300, cwd=ROOT)


class LowestMoveAgent(Agent):
    """Always the lowest-numbered legal move: a deliberately bad agent."""

    name = "lowest"

    def analyze(self, state: np.ndarray) -> Analysis:
        return Analysis(best=int(np.flatnonzero(self.game.legal_mask(state))[0]))


@cache
def reference_value(board: tuple[tuple[int, ...], ...], player: int) -> int:
    """Plain-Python minimax on the reference rules: 1 / 0 / -1 for the side to move."""
    state = rules.new_tictactoe()
    state.board = [list(row) for row in board]
    state.player = player
    state.result = rules.winner(state)
    return _negamax(state)


def _negamax(state) -> int:
    if rules.is_over(state):
        return 0 if rules.winner(state) == 0 else -1  # the side to move has lost
    return max(-reference_value(rules.board_key(child), child.player)
               for child in (rules.play(state, m) for m in rules.legal_moves(state)))


def reference_is_mistake(moves: str, move: int) -> bool:
    state = rules.from_notation("tictactoe", moves)
    values = {m: -reference_value(rules.board_key(rules.play(state, m)), 3 - state.player)
              for m in rules.legal_moves(state)}
    return values[move] < max(values.values())


def test_tictactoe_set_is_every_reachable_position_and_cached():
    positions = solved_positions(TICTACTOE)
    assert len(positions) == 4520
    assert len({(int(s[0]), int(s[1])) for s in positions.states}) == 4520
    assert np.all(positions.keeps <= positions.legal) and positions.keeps.any(axis=1).all()
    for index in range(0, len(positions), 97):  # the moves reach the state
        state, _ = TICTACTOE.play_sequence(positions.moves[index])
        assert np.array_equal(state, positions.states[index])
    start = time.perf_counter()
    again = solved_positions(TICTACTOE)
    assert time.perf_counter() - start < 0.5
    assert np.array_equal(again.keeps, positions.keeps)
    assert np.bincount(positions.stages).sum() == 4520
    assert np.all(positions.stages[positions.plies <= 2] == 0)
    assert np.all(positions.stages[positions.plies >= 6] == 2)


def test_perfect_agent_makes_no_mistake():
    result = evaluate_agent(make_agent("perfect", TICTACTOE, seed=0), solved_positions(TICTACTOE))
    assert result.overall.positions == 4520
    assert result.overall.mistakes == 0
    assert result.overall.mistake_rate == 0.0 and result.overall.interval[0] == 0.0


def test_lowest_move_agent_matches_an_independent_minimax():
    positions = solved_positions(TICTACTOE)
    subset = positions.take(np.arange(0, len(positions), 23))  # 197 positions, all stages
    result = evaluate_agent(LowestMoveAgent(TICTACTOE), subset, batch=16)
    expected = [reference_is_mistake(moves, rules.legal_moves(
        rules.from_notation("tictactoe", moves))[0]) for moves in subset.moves]
    assert result.mistakes.tolist() == expected
    assert result.overall.mistakes == sum(expected) > 20


def test_tictactoe_outcomes_match_an_independent_minimax():
    positions = solved_positions(TICTACTOE)
    subset = positions.take(np.arange(0, len(positions), 23))  # 197 positions, all stages
    expected = []
    for moves in subset.moves:
        state = rules.from_notation("tictactoe", moves)
        expected.append(reference_value(rules.board_key(state), state.player))
    assert subset.outcomes.tolist() == expected
    assert set(expected) == {-1, 0, 1}


def test_stages_sum_to_overall_and_intervals_contain_rates():
    result = evaluate_agent(make_agent("random", TICTACTOE, seed=3), solved_positions(TICTACTOE))
    stages = result.stages
    assert list(stages) == list(STAGES)
    for key in ("positions", "mistake_possible", "mistakes"):
        assert sum(getattr(s, key) for s in stages.values()) == getattr(result.overall, key)
    for count in (*stages.values(), result.overall):
        assert count.mistakes <= count.mistake_possible <= count.positions
        low, high = count.interval
        assert low <= count.mistake_rate <= high and high - low > 0
        low, high = count.interval_possible
        assert low <= count.mistake_rate_possible <= high
    assert 0.3 < result.overall.mistake_rate < result.overall.mistake_rate_possible < 0.8


def tiny_tsv(tmp_path: Path, rows: list[str], name: str = "tiny.tsv") -> Path:
    path = tmp_path / name
    path.write_text("moves\tscore\tscores\tbest_outcome\n" + "".join(r + "\n" for r in rows))
    return path


# Hand-written Connect Four labels (the values need not be the true solver scores: only the
# format and the criterion are under test).
TINY_ROWS = [
    "4\t2\t-1,0,2,1,2,0,-3\t345",  # column 1 loses the win: a mistake; 3, 4, 5 keep it
    "111111\t0\tx,0,0,0,0,0,0\t234567",  # every move draws: nothing is a mistake
    "44\t-5\t-5,-6,-9,-7,-9,-6,-5\t1234567",  # lost whatever happens: nothing is a mistake
    "12121\t3\t-2,-1,0,3,1,2,-4\t456",
]


def test_stages_count_stones_on_the_board_not_plies():
    # Three stones after twenty plies (as passes would leave them): still the opening.
    positions = load_positions(CONNECT4)
    state = positions.states[:1].copy()
    state[0, 1], state[0, 2] = 0b111, 20  # OCCUPIED: three stones in column 1; PLY
    few_stones = positions.take(np.array([0]))
    few_stones = dataclasses.replace(few_stones, states=state)
    assert few_stones.stages.tolist() == [0]
    assert CONNECT4.stage(state[0]) == "opening"
    assert CONNECT4.stage(CONNECT4.play_sequence("4" * 6 + "3" * 6 + "5" * 3)[0]) == "middle"


def test_tsv_reader_and_the_mistake_criterion(tmp_path):
    positions = read_positions(CONNECT4, [tiny_tsv(tmp_path, TINY_ROWS)])
    assert positions.moves == ("4", "111111", "44", "12121")
    assert positions.mistake_possible.tolist() == [True, False, False, True]
    assert positions.legal[1].tolist() == [False] + [True] * 6
    assert positions.keeps[0].tolist() == [False, False, True, True, True, False, False]
    assert positions.outcomes.tolist() == [1, 0, -1, 1]  # the sign of each row's score
    assert positions.set_names == ("tiny",)
    assert positions.stages.tolist() == [0, 0, 0, 0]
    result = evaluate_agent(LowestMoveAgent(CONNECT4), positions)
    # lowest legal move: 1 (mistake), 2 (keeps), 1 (lost anyway), 1 (mistake)
    assert result.chosen.tolist() == [0, 1, 0, 0]
    assert result.mistakes.tolist() == [True, False, False, True]
    overall = result.overall
    assert (overall.positions, overall.mistake_possible, overall.mistakes) == (4, 2, 2)
    assert overall.mistake_rate == 0.5 and overall.mistake_rate_possible == 1.0


def test_several_files_and_folders_keep_their_sets(tmp_path):
    folder = tmp_path / "labels"
    folder.mkdir()
    tiny_tsv(folder, TINY_ROWS[:2], "a.tsv")
    tiny_tsv(folder, TINY_ROWS[2:], "b.tsv")
    positions = read_positions(CONNECT4, [folder])
    assert positions.set_names == ("a", "b") and positions.set_index.tolist() == [0, 0, 1, 1]
    assert positions.head(1).moves == ("4", "44")
    result = evaluate_agent(LowestMoveAgent(CONNECT4), positions)
    assert [s.mistakes for s in result.sets.values()] == [1, 1]
    assert result.as_dict()["sets"]["b"]["positions"] == 2


@pytest.mark.parametrize(("rows", "line", "words"), [
    (["4\t2\t-1,0,2,1,2,0,-3"], 2, "4 tab-separated fields"),
    ([TINY_ROWS[0], "48\t0\t0,0,0,0,0,0,0\t1234567"], 3, "not a move"),
    ([TINY_ROWS[0], TINY_ROWS[1], "111111\t0\t0,0,0,0,0,0,0\t1234567"], 4, "illegal moves"),
    (["4\t2\t-1,0,2,1,2,0,-3\t34"], 2, "does not match"),
    (["4\t2\t-1,0,2,1,2,0\t345"], 2, "7 comma-separated"),
    (["4\t2\t-1,0,2,1,2,0,w\t345"], 2, "whole numbers"),
    (["4\t2\t-1,0,2,1,2,0,-3\t389"], 2, "not a legal move"),
    ([TINY_ROWS[0], "44\t0\t-5,-6,-9,-7,-9,-6,-5\t1234567"], 3, "score '0' does not match"),
    (["4\tw\t-1,0,2,1,2,0,-3\t345"], 2, "score 'w': expected a whole number"),
])
def test_bad_rows_name_their_line(tmp_path, rows, line, words):
    path = tiny_tsv(tmp_path, rows)
    with pytest.raises(PositionFileError, match=f"line {line}: .*{words}"):
        read_positions(CONNECT4, [path])


def test_bad_header_missing_file_and_missing_shipped_set(tmp_path, monkeypatch):
    path = tmp_path / "noheader.tsv"
    path.write_text(TINY_ROWS[0] + "\n")
    with pytest.raises(PositionFileError, match="line 1: expected the header"):
        read_positions(CONNECT4, [path])
    with pytest.raises(PositionFileError, match="no such file"):
        read_positions(CONNECT4, [tmp_path / "absent.tsv"])
    monkeypatch.setattr(evaluation, "SHIPPED_POSITIONS", tmp_path / "absent")
    with pytest.raises(PositionFileError) as error:
        load_positions(CONNECT4)
    assert str(error.value) == "no shipped Connect Four position set; pass --positions FILE"
    tiny_tsv(tmp_path, TINY_ROWS, CONNECT4.default_positions)
    monkeypatch.setattr(evaluation, "SHIPPED_POSITIONS", tmp_path)
    assert len(load_positions(CONNECT4)) == 4


class OneByOne(Agent):
    """The raw network through ``analyze``, one position at a time (the slow path)."""

    def __init__(self, policy_agent: PolicyAgent):
        super().__init__(policy_agent.game)
        self.inner = policy_agent

    def analyze(self, state):
        return self.inner.analyze(state)


def test_raw_network_fast_path_matches_move_by_move():
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)
    net = PolicyValueNet(TICTACTOE, NetworkConfig(blocks=1, channels=8, value_hidden=8))
    evaluator = NetworkEvaluator(net.eval(), precision="float32")
    agent = PolicyAgent(TICTACTOE, evaluator, "tiny")
    positions = solved_positions(TICTACTOE)
    fast = evaluate_agent(agent, positions)
    slow = evaluate_agent(OneByOne(agent), positions.take(np.arange(0, len(positions), 60)))
    assert np.array_equal(fast.chosen[::60], slow.chosen)
    summary = raw_network_mistake_rate(evaluator, TICTACTOE, positions)
    assert summary["mistakes"] == fast.overall.mistakes > 0
    assert summary["positions"] == 4520
    assert set(summary["stages"]) == set(STAGES)


def test_shipped_tictactoe_policy_is_nearly_perfect():
    agent = make_agent(str(ROOT / "checkpoints" / "tictactoe.pt"), TICTACTOE, simulations=0)
    result = evaluate_agent(agent, solved_positions(TICTACTOE))
    assert result.overall.mistakes < 45  # the README: optimal in 4,511 of 4,520 (9 mistakes)


def test_search_agent_in_chunks_with_a_partial_last_chunk():
    positions = solved_positions(TICTACTOE)
    subset = positions.take(np.arange(0, len(positions), 450))  # 11 positions
    result = evaluate_agent(make_agent("mcts:200", TICTACTOE, seed=0), subset, batch=4)
    assert np.all(subset.legal[np.arange(len(subset)), result.chosen])
    assert result.overall.mistakes <= 2


def test_eval_json_and_errors_on_the_command_line(tmp_path):
    result = zeroplay("eval", "perfect", "--game", "tictactoe", "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["game"] == "tictactoe" and report["agent"] == "perfect"
    assert report["overall"]["positions"] == 4520 and report["overall"]["mistakes"] == 0
    assert report["overall"]["mistake_rate_high"] > 0
    assert sum(s["positions"] for s in report["stages"].values()) == 4520

    path = tiny_tsv(tmp_path, TINY_ROWS)
    result = zeroplay("eval", "random", "--game", "connect4", "--positions", str(path),
                      "--limit", "3", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["overall"]["positions"] == 3

    table = zeroplay("eval", "random", "--game", "connect4", "--positions", str(path))
    assert table.returncode == 0
    assert "overall" in table.stdout and "mistake-possible" in table.stdout

    bad = tiny_tsv(tmp_path, [TINY_ROWS[0], "4\t1\t1,1\t1"], "bad.tsv")
    for args in (["--positions", str(bad)], ["--positions", str(tmp_path / "absent.tsv")]):
        result = zeroplay("eval", "random", "--game", "connect4", *args)
        assert result.returncode == 2
        assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
    assert "line 3" in zeroplay("eval", "random", "--game", "connect4", "--positions",
                                str(bad)).stderr


def test_eval_help_explains_the_denominators():
    result = zeroplay("eval", "--help")
    assert result.returncode == 0
    text = " ".join(result.stdout.split())
    assert "'of all positions' counts every position" in text
    assert "'of mistake-possible' counts only positions" in text


class RecordingLowestMoveAgent(LowestMoveAgent):
    """The lowest legal move, remembering each position it was asked about."""

    def __init__(self, game):
        super().__init__(game)
        self.asked: list[np.ndarray] = []

    def analyze(self, state: np.ndarray, progress=None) -> Analysis:
        self.asked.append(state.copy())
        return super().analyze(state)


def opening_and_end_positions(count: int = 4):
    """The ``count`` earliest and ``count`` latest positions of the shipped Connect Four set:
    the solver cannot prove an opening within its first chunk of nodes, but proves an end."""
    positions = load_positions(CONNECT4)
    order = np.argsort(positions.plies, kind="stable")
    return positions.take(np.concatenate([order[:count], order[-count:]]))


def test_perfect_agents_fallback_moves_are_counted_apart():
    from zeroplay.play.agents import PerfectAgent

    positions = opening_and_end_positions()
    fallback = RecordingLowestMoveAgent(CONNECT4)
    # A time limit far below one chunk of the solver: it stops after its first chunk.
    agent = PerfectAgent(CONNECT4, seed=0, seconds=1e-9, fallback=fallback)
    result = evaluate_agent(agent, positions)
    asked = {tuple(s) for s in fallback.asked}
    expected = np.array([tuple(s) in asked for s in positions.states])
    assert result.fallback.tolist() == expected.tolist()
    assert 0 < expected.sum() < len(positions)  # both kinds occur
    lowest = np.argmax(positions.legal, axis=1)
    lowest_mistakes = ~positions.keeps[np.arange(len(positions)), lowest]
    assert lowest_mistakes[expected].any()  # the fallback erred: it must not count as perfect
    counted = result.fallback_count
    assert counted.positions == expected.sum()
    assert counted.mistakes == lowest_mistakes[expected].sum()
    assert counted.mistake_possible == positions.mistake_possible[expected].sum()
    # The solver's own moves alone make the headline rows, and they are perfect.
    assert result.overall.positions == (~expected).sum() and result.overall.mistakes == 0
    assert sum(s.positions for s in result.stages.values()) == (~expected).sum()
    report = result.as_dict()
    assert report["fallback"]["positions"] == expected.sum()
    assert report["fallback"]["mistakes"] == lowest_mistakes[expected].sum()


def test_an_agent_without_fallback_reports_none():
    result = evaluate_agent(make_agent("perfect", TICTACTOE, seed=0),
                            solved_positions(TICTACTOE).take(np.arange(50)))
    assert result.fallback is None and result.fallback_count is None
    assert "fallback" not in result.as_dict()


def test_eval_reports_the_perfect_agents_fallback_on_the_command_line(tmp_path):
    positions = opening_and_end_positions(2)
    path = tmp_path / "openings_and_ends.tsv"
    shipped = evaluation.shipped_positions(CONNECT4).read_text().splitlines()
    path.write_text("\n".join([shipped[0], *(line for line in shipped[1:]
                                             if line.split("\t")[0] in positions.moves)]) + "\n")
    args = ("eval", "perfect", "--game", "connect4", "--positions", str(path), "--time", "1e-9",
            "--sims", "1")
    result = zeroplay(*args, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["fallback"]["positions"] >= 2  # the two openings, as in the test above
    assert report["fallback"]["positions"] + report["overall"]["positions"] == 4
    assert report["overall"]["mistakes"] == 0
    table = zeroplay(*args)
    assert table.returncode == 0, table.stderr
    row = next(line for line in table.stdout.splitlines() if line.startswith("fallback"))
    assert row.split()[1] == str(report["fallback"]["positions"])
    assert "solver ran out of time" in " ".join(table.stdout.split())


def test_skip_and_limit_select_a_window_of_each_file(tmp_path):
    path = tiny_tsv(tmp_path, TINY_ROWS)
    positions = read_positions(CONNECT4, [path])
    assert positions.window(1, 2).moves == tuple(r.split("\t")[0] for r in TINY_ROWS[1:3])
    # Counting mistake-possible positions only: rows 1 and 4 of the four.
    assert positions.window(1, None, mistake_possible_only=True).moves == ("12121",)
    result = zeroplay("eval", "random", "--game", "connect4", "--positions", str(path),
                      "--skip", "1", "--limit", "2", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["overall"]["positions"] == 2
