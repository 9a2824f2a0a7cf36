"""The ``zeroplay play`` board (issue 33 item 6): another game from the ``--position`` given,
undo and redo, the move list, game records, hints with the top candidates, ``--device``.

Each test pipes a game into the command's entry (``zeroplay.cli.main.main``, standard input
patched) and reads what it printed; tic-tac-toe and few simulations keep them fast.
"""

from __future__ import annotations

import io
import json
import re
import sys

from zeroplay.cli.main import main


class TerminalInput(io.StringIO):
    """Typed input, as from a person at a terminal (so another game is offered)."""

    def isatty(self) -> bool:
        return True


def play(monkeypatch, capsys, stdin: str, *options: str, terminal: bool = False,
         agent: str = "perfect") -> tuple[int, str, str]:
    monkeypatch.setattr(sys, "stdin", (TerminalInput if terminal else io.StringIO)(stdin))
    status = main(["play", "--game", "tictactoe", "--agent", agent, "--seed", "0",
                   "--no-color", *options])
    out, err = capsys.readouterr()
    return status, out, err


def test_another_game_starts_again_from_the_position(monkeypatch, capsys):
    # X (you) on 1 and 2, O on 4 and 5: 3 wins; in the second game the engine is X and wins.
    status, out, _ = play(monkeypatch, capsys, "3\ny\nn\n", "--position", "1425",
                          terminal=True)
    assert status == 0
    assert out.count("Another game from the position 1425, colours swapped? [y/N]") == 2
    first, second = out.split("Another game", 1)
    assert "Game over: you win (player 1)." in first
    assert "you are player 2 (O)" in second
    assert "engine plays 3" in second and "Game over: the engine wins (player 1)." in second


def test_undo_says_which_moves_it_took_back(monkeypatch, capsys):
    _, out, _ = play(monkeypatch, capsys, "1\nundo\nundo\n")
    reply = re.search(r"engine plays (\d)", out).group(1)
    assert f"took back your last move 1 and the engine's reply {reply}" in out
    assert "nothing to undo: no move of yours has been played" in out


def test_redo_plays_again_what_undo_took_back(monkeypatch, capsys):
    _, out, _ = play(monkeypatch, capsys, "redo\n1\nundo\nredo\nmoves\nredo\n")
    reply = re.search(r"engine plays (\d)", out).group(1)
    assert "nothing to redo" in out.split("engine plays")[0]
    assert f"redid your move 1 and the engine's reply {reply}" in out
    assert f"moves: 1 {reply}" in out
    assert out.count("nothing to redo") == 2


def test_moves_lists_the_game_in_notation(monkeypatch, capsys):
    # X on 5 from --position; you are O, to move.
    _, out, _ = play(monkeypatch, capsys, "moves\n1\nmoves\n", "--position", "5",
                     "--human-second")
    reply = re.search(r"engine plays (\d)", out).group(1)
    lines = [line for line in out.splitlines() if line.startswith("moves:")]
    assert lines == ["moves: 5 (the first from the start position)",
                     f"moves: 5 1 {reply} (the first from the start position)"]


def test_a_saved_game_loads_again(monkeypatch, capsys, tmp_path):
    record = tmp_path / "game.json"
    _, out, _ = play(monkeypatch, capsys, f"1\nsave {record}\nquit\n")
    reply = re.search(r"engine plays (\d)", out).group(1)
    assert f"saved the game to {record}" in out
    assert json.loads(record.read_text()) == {
        "game": "tictactoe", "position": "", "moves": ["1", reply], "result": "unfinished"}
    _, out, _ = play(monkeypatch, capsys, f"load {record}\nmoves\n")
    assert f"loaded {record}: 2 moves, your turn" in out
    assert f"moves: 1 {reply}" in out


def test_a_bad_game_record_is_one_line_and_the_game_goes_on(monkeypatch, capsys, tmp_path):
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"game": "connect4", "position": "", "moves": ["4"],
                                 "result": "unfinished"}))
    illegal = tmp_path / "illegal.json"
    illegal.write_text(json.dumps({"game": "tictactoe", "position": "", "moves": ["1", "1"],
                                   "result": "unfinished"}))
    _, out, _ = play(monkeypatch, capsys, f"load {wrong}\nload {illegal}\nload "
                     f"{tmp_path / 'none.json'}\nload\n5\n")
    assert f"cannot load {wrong}: a connect4 game, not tictactoe" in out
    assert re.search(rf"cannot load {illegal}: move 2 \(1\): .*", out)
    assert f"cannot load {tmp_path / 'none.json'}: no such file" in out
    assert "load needs a file name: load FILE" in out
    assert "engine plays" in out  # the game went on with move 5


def test_hint_shows_the_top_candidates_with_the_solver_scores(monkeypatch, capsys):
    _, out, _ = play(monkeypatch, capsys, "hint\n", agent="mcts:200")
    rows = [line for line in out.splitlines() if re.match(r"\s+\d\s+\d+% of visits", line)]
    assert 1 <= len(rows) <= 5, out
    for row in rows:  # the visit share, the engine's value for you and the solver's score
        assert re.fullmatch(r"\s+\d\s+\d+% of visits  value ([+-]\d\.\d\d|0\.00)  solver: a draw",
                            row), row
    shares = [int(re.search(r"(\d+)% of visits", row).group(1)) for row in rows]
    assert shares == sorted(shares, reverse=True)


def test_a_bad_device_is_one_line(monkeypatch, capsys):
    try:
        status, _, err = play(monkeypatch, capsys, "", "--device", "foo")
    except SystemExit as exit_status:  # argparse's exit
        status, err = exit_status.code, capsys.readouterr().err
    assert status == 2
    assert err.splitlines() == ["zeroplay play: error: --device foo: not a torch device; use "
                                "cpu, cuda or cuda:N"]


def test_help_lists_every_board_command(monkeypatch, capsys):
    _, out, _ = play(monkeypatch, capsys, "help\n")
    for command in ("undo", "redo", "moves", "hint", "save FILE", "load FILE", "help", "quit"):
        assert re.search(rf"^  {command}\s", out, re.MULTILINE), command


def test_play_waits_for_its_background_compile_before_it_ends():
    # A process that exits while numba compiles in a thread aborts ("terminate called
    # without an active exception", exit -6: seen once in CI at f9174e2 when the input ended
    # during the first compile), so play waits for the warm-up thread first.
    import threading
    import time

    from zeroplay.cli.play import finish_warm_up

    warming = threading.Thread(target=time.sleep, args=(0.3,), daemon=True)
    warming.start()
    finish_warm_up(warming, 0)
    assert not warming.is_alive()
    finish_warm_up(None, 0)  # an engine that does not search has nothing to wait for
