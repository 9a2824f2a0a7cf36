"""The perfect agent for Connect Four (the solver within a time limit, the network beyond)
and where the CLI uses it: analyze's scores, play's hints, eval."""

from __future__ import annotations

import json
import subprocess
import sys
from itertools import islice

import pytest
from pons_sets import PONS


def label_rows(name: str, count: int) -> list[tuple[str, list[str]]]:
    path = PONS / "labels" / f"{name}.tsv"
    if not path.is_file():
        pytest.skip(f"Pons' labels not found at {path} (the shared benchmarks folder)")
    with open(path) as handle:
        rows = [line.rstrip("\n").split("\t") for line in islice(handle, 1, count + 1)]
    return [(moves, scores.split(",")) for moves, _score, scores, _best in rows]


def zeroplay(*args: str, stdin: str = "") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zeroplay.cli.main", *args], input=stdin,
                          capture_output=True, text=True, timeout=300)


def test_analyze_perfect_gives_the_solver_scores_of_every_move():
    rows = label_rows("Test_L2_R2", 8) + label_rows("Test_L3_R1", 8)
    result = zeroplay("analyze", "--game", "connect4", "--agent", "perfect", "--time", "5",
                      stdin="\n".join(moves for moves, _ in rows) + "\n")
    assert result.returncode == 0, result.stderr
    for (moves, labels), line in zip(rows, result.stdout.splitlines(), strict=True):
        record = json.loads(line)
        assert record["exact"] is True
        expected = {str(col + 1): int(v) for col, v in enumerate(labels) if v != "x"}
        assert record["scores"] == expected, moves
        assert record["scores"][record["best"]] == max(expected.values())
        best = max(expected.values())
        assert record["value"] == (best > 0) - (best < 0)


def test_perfect_falls_back_to_the_network_when_out_of_time():
    result = zeroplay("analyze", "--game", "connect4", "--agent", "perfect", "--time", "0.001",
                      "--sims", "50", stdin="\n")  # the empty board: far beyond 1 ms
    record = json.loads(result.stdout)
    assert record["exact"] is False and "scores" not in record
    assert sum(record["visits"].values()) >= 50  # the shipped network's search answered


def test_eval_perfect_makes_no_mistakes_on_solver_labels():
    path = PONS / "labels" / "Test_L2_R1.tsv"
    if not path.is_file():
        pytest.skip("Pons' labels not found")
    result = zeroplay("eval", "perfect", "--game", "connect4", "--positions", str(path),
                      "--limit", "40", "--time", "5", "--json")
    assert result.returncode == 0, result.stderr
    overall = json.loads(result.stdout)["overall"]
    assert overall["positions"] == 40 and overall["mistakes"] == 0
    assert overall["mistake_possible"] > 0  # so 0 mistakes means something


def test_play_hint_uses_the_solver_when_it_is_quick():
    moves, labels = label_rows("Test_L2_R2", 2)[1]  # a lost position: every move loses
    result = zeroplay("play", "--human", "--game", "connect4", "--agent", "mcts:20",
                      "--position", moves, stdin="hint\n")
    hint = next(line for line in result.stdout.splitlines() if line.startswith("hint:"))
    best = max(int(v) for v in labels if v != "x")
    assert "proven" in hint and ("a loss" in hint if best < 0 else "a win" in hint)
    assert int(labels[int(hint.split()[1]) - 1]) == best


def test_bad_time_is_one_line():
    result = zeroplay("analyze", "--game", "connect4", "--agent", "perfect", "--time", "-1")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_the_shipped_position_set_is_stratified_and_solver_labelled():
    import numpy as np

    from zeroplay.evaluate.mistakes import load_positions
    from zeroplay.games import CONNECT4
    from zeroplay.games.connect4_solver import Connect4Solver

    positions = load_positions(CONNECT4)  # zeroplay/data/connect4_positions.tsv
    counts = np.bincount(positions.stages, minlength=3)
    assert counts.sum() == len(positions) and len(set(counts.tolist())) == 1  # equal stages
    assert positions.mistake_possible.all()  # only positions where a move can be wrong
    assert len(set(positions.moves)) == len(positions)  # no duplicates
    solver = Connect4Solver()
    late = np.flatnonzero(positions.stages >= 1)[:12]  # quick to solve again
    for index in late:
        signs = solver.move_scores(positions.states[index], weak=True)
        legal = positions.legal[index]
        keeps = legal & (signs == signs[legal].max())
        assert np.array_equal(keeps, positions.keeps[index]), positions.moves[index]
