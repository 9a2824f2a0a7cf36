"""The Python interface a notebook uses (``import zeroplay``)."""

from __future__ import annotations

import subprocess
import sys

import torch

import zeroplay
from zeroplay.learn.config import to_toml
from zeroplay.learn.run import Run


def test_import_zeroplay_stays_light():
    code = "import sys, zeroplay; print('torch' in sys.modules, 'numba' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.split() == ["False", "False"]


def test_load_analyse_and_play():
    game = zeroplay.load_game("connect4")
    engine = zeroplay.load_agent("mcts:300", "connect4", seed=0)
    record = zeroplay.analyse(engine, "445566")
    assert record["best"] in ("3", "7") and record["value"] == 1.0  # a proven win
    assert "error" in zeroplay.analyse(engine, "1111111")
    result = zeroplay.play_match(engine, zeroplay.load_agent("random", game, seed=1), games=4)
    assert result.games == 4 and result.wins >= 3


def test_open_run_reads_a_run_folder(tmp_path):
    from test_learning import TINY

    folder = tmp_path / "run"
    Run.open(folder, "tictactoe", TINY, torch.device("cpu"), quiet=True).run(1)
    run = zeroplay.open_run(folder)
    assert run.config == TINY and run.iteration == 1
    assert [m["iteration"] for m in run.metrics] == [1]
    assert run.best == folder / "best.pt"
    assert (folder / "config.toml").read_text() == to_toml(TINY)
    agent = zeroplay.load_agent(str(run.best), "tictactoe", simulations=0)
    assert zeroplay.analyse(agent, "15")["best"] in list("2346789")


def test_both_spellings_of_analyse_are_the_api():
    # The command is `zeroplay analyze`; a user who types zeroplay.analyze gets the same.
    assert zeroplay.analyze is zeroplay.analyse
    assert "analyze" in zeroplay.__all__ and "analyse" in zeroplay.__all__
