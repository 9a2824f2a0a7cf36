"""The position ranges: ``tune`` (Pons' positions the recipes were chosen by), ``certify``
(the shipped fresh positions in Pons' six categories, which no tuning has seen) and
``unseen-pons`` (the Pons positions no tuning has seen): disjoint, stable, in the categories
they claim, and selected alike by ``zeroplay eval`` and the strength benchmark."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from benchmark_script import load_benchmark
from pons_sets import PONS

from zeroplay.evaluate.mistakes import (
    SHIPPED_POSITIONS,
    range_folder,
    range_positions,
    read_positions,
    select_range,
)
from zeroplay.games import CONNECT4
from zeroplay.games.connect4 import PONS_SETS, POSITION_RANGES

CERTIFY_FOLDER = SHIPPED_POSITIONS / "certify"

ROOT = Path(__file__).resolve().parents[1]
needs_pons = pytest.mark.skipif(not (PONS / "labels").is_dir(),
                                reason=f"Pons' labels not found at {PONS}")
maker = load_benchmark("make_certification_positions")

# Mistake-possible positions (0-based, per set) that tuning or reported figures have used:
# the first 200 of every set (the README's agent figures; the raw figures' first 200 rows
# lie within them), all of Begin-Medium, Begin-Hard and Middle-Medium after those (the
# search settings tuned in commit 62ad523: --skip 200 --positions 400, 998 positions), and
# all of Middle-Easy (the README's whole-set Test_L2_R1 figures).
SEEN = {"Test_L3_R1": range(0, 200), "Test_L1_R1": range(0, 200),
        "Test_L1_R2": range(0, 1000), "Test_L1_R3": range(0, 1000),
        "Test_L2_R2": range(0, 1000), "Test_L2_R1": range(0, 1000)}
PER_SET = 200


def mistake_possible_rank(positions) -> np.ndarray:
    """Each position's index among its set's mistake-possible positions (-1: not one)."""
    rank = np.full(len(positions), -1)
    for index in range(len(positions.set_names)):
        members = (positions.set_index == index) & positions.mistake_possible
        rank[members] = np.arange(members.sum())
    return rank


def shipped_rows(name: str) -> list[tuple[str, int, list[str], str]]:
    lines = (CERTIFY_FOLDER / f"{name}.tsv").read_text().split("\n")
    assert lines[0] == "moves\tscore\tscores\tbest_outcome"
    rows = []
    for line in filter(None, lines[1:]):
        moves, score, scores, best = line.split("\t")
        rows.append((moves, int(score), scores.split(","), best))
    return rows


@pytest.fixture(scope="module")
def pons():
    return read_positions(CONNECT4, [PONS / "labels"])


@pytest.fixture(scope="module")
def certify():
    return range_positions(CONNECT4, "certify")


def test_the_pons_ranges_are_disjoint_from_what_tuning_saw():
    tune, unseen = POSITION_RANGES["tune"], POSITION_RANGES["unseen-pons"]
    for name, (skip, count) in unseen.sets.items():
        tune_skip, tune_count = tune.sets[name]
        assert skip >= tune_skip + tune_count or skip + count <= tune_skip
        assert not set(range(skip, skip + count)) & set(SEEN[name])


def test_the_certification_set_fills_all_six_categories(certify):
    assert range_folder(POSITION_RANGES["certify"]) == CERTIFY_FOLDER
    assert sorted(certify.set_names) == sorted(PONS_SETS)
    assert certify.mistake_possible.all()
    sizes = np.bincount(certify.set_index, minlength=len(certify.set_names))
    assert (sizes == PER_SET).all(), dict(zip(certify.set_names, sizes.tolist(), strict=True))


@needs_pons
def test_the_category_rule_reproduces_every_pons_position():
    # The rule that files a fresh position (stage by moves played, difficulty by moves left
    # under perfect play) must put each of Pons' 6,000 positions where he put it.
    for name in PONS_SETS:
        for line in filter(None, (PONS / name).read_text().split("\n")):
            moves, score = line.split()
            assert maker.pons_category(len(moves), int(score)) == name, (name, moves)


def test_each_shipped_position_is_in_the_category_its_file_claims():
    for name in PONS_SETS:
        for moves, score, scores, best in shipped_rows(name):
            assert maker.pons_category(len(moves), score) == name, (name, moves)
            legal = [s != "x" for s in scores]
            values = [int(s) for s in scores if s != "x"]
            assert score == max(values)
            keeps = "".join(str(i + 1) for i, s in enumerate(scores)
                            if s != "x" and np.sign(int(s)) == np.sign(score))
            assert best == keeps and len(keeps) < sum(legal)  # a mistake is possible
            state, _ = CONNECT4.play_sequence(moves)
            assert not CONNECT4.is_terminal(state) and not maker.wins_at_once(state)


@needs_pons
def test_no_certification_position_is_a_pons_position_by_any_move_order_or_mirror():
    pons_boards = {key for name in PONS_SETS
                   for line in filter(None, (PONS / name).read_text().split("\n"))
                   for key in maker.position_keys(line.split()[0])}
    ours = [maker.position_keys(moves)[0] for name in PONS_SETS
            for moves, *_ in shipped_rows(name)]
    assert not set(ours) & pons_boards
    assert len(set(ours)) == len(ours)


def test_a_sample_of_labels_matches_the_solver_again():
    # The end-game and middle-game rows solve in milliseconds: solving them again with a
    # fresh table must give the same exact scores.
    from zeroplay.games.connect4_solver import FULL_COLUMN, Connect4Solver
    solver = Connect4Solver()
    for name in ("Test_L3_R1", "Test_L2_R1"):
        for moves, _, scores, _ in shipped_rows(name)[:10]:
            state, _ = CONNECT4.play_sequence(moves)
            again = solver.move_scores(state)
            assert [("x" if s == FULL_COLUMN else str(int(s))) for s in again] == scores


def test_the_certification_positions_are_stable(certify):
    # A digest of the move sequences, in order: changing the set (or how it is read)
    # changes what targets are certified on, which must then be said and re-measured.
    digest = hashlib.sha256("\n".join(certify.moves).encode()).hexdigest()[:16]
    assert digest == CERTIFY_DIGEST


CERTIFY_DIGEST = "f0cc1495782c281f"  # the 1,200 shipped positions, in order


@needs_pons
def test_unseen_pons_shares_no_position_with_tune_or_what_tuning_saw(pons):
    tune, unseen = select_range(pons, "tune"), select_range(pons, "unseen-pons")
    assert len(tune) == 1200 and len(unseen) == 400
    assert not set(tune.moves) & set(unseen.moves)
    rank = mistake_possible_rank(pons)
    chosen = set(unseen.moves)
    for index, name in enumerate(pons.set_names):
        seen = (pons.set_index == index) & np.isin(rank, list(SEEN[name]))
        assert not chosen & {pons.moves[i] for i in np.flatnonzero(seen)}, name
    digest = hashlib.sha256("\n".join(unseen.moves).encode()).hexdigest()[:16]
    assert digest == "d53b8c1f2492e819"  # the range's positions as first measured


def test_eval_and_the_benchmark_select_the_same_certification_set(certify):
    result = subprocess.run(
        [sys.executable, "-m", "zeroplay.cli.main", "eval", "random", "--game", "connect4",
         "--range", "certify", "--json"],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["overall"]["positions"] == report["overall"]["mistake_possible"] == 1200
    assert sorted(report["sets"]) == sorted(PONS_SETS)
    bench = load_benchmark("connect4_strength")
    begin_hard = certify.take(np.flatnonzero(
        certify.set_index == certify.set_names.index("Test_L1_R3")))
    assert bench.range_positions(CERTIFY_FOLDER / "Test_L1_R3.tsv", "certify").moves == \
        begin_hard.moves


@pytest.mark.parametrize("args", [
    ["--range", "nosuch"],
    ["--range", "tune"],  # Pons' range without his labels
    ["--range", "certify", "--positions", str(CERTIFY_FOLDER)],  # the shipped set and files
    ["--range", "certify", "--limit", "5"],
])
def test_a_range_used_wrongly_is_a_one_line_error(args):
    result = subprocess.run(
        [sys.executable, "-m", "zeroplay.cli.main", "eval", "random", "--game", "connect4", *args],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
