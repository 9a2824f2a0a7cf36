"""The Pons position ranges: ``tune`` (what recipes were chosen by) and ``certify`` (what no
tuning ever saw), disjoint and stable, and selected alike by ``zeroplay eval`` and the
strength benchmark."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from benchmark_script import load_benchmark

from zeroplay.evaluation import POSITION_RANGES, read_positions, select_range
from zeroplay.games import CONNECT4

ROOT = Path(__file__).resolve().parents[1]
PONS = ROOT.parent / "shared" / "benchmarks" / "connect4-pons"
needs_pons = pytest.mark.skipif(not (PONS / "labels").is_dir(),
                                reason=f"Pons' labels not found at {PONS}")

# Mistake-possible positions (0-based, per set) that tuning or reported figures have used:
# the first 200 of every set (the README's agent figures; the raw figures' first 200 rows
# lie within them), all of Begin-Medium, Begin-Hard and Middle-Medium after those (the
# search settings tuned in commit 62ad523: --skip 200 --positions 400, 998 positions), and
# all of Middle-Easy (the README's whole-set Test_L2_R1 figures).
SEEN = {"Test_L3_R1": range(0, 200), "Test_L1_R1": range(0, 200),
        "Test_L1_R2": range(0, 1000), "Test_L1_R3": range(0, 1000),
        "Test_L2_R2": range(0, 1000), "Test_L2_R1": range(0, 1000)}


def mistake_possible_rank(positions) -> np.ndarray:
    """Each position's index among its set's mistake-possible positions (-1: not one)."""
    rank = np.full(len(positions), -1)
    for index in range(len(positions.set_names)):
        members = (positions.set_index == index) & positions.mistake_possible
        rank[members] = np.arange(members.sum())
    return rank


@pytest.fixture(scope="module")
def pons():
    return read_positions(CONNECT4, [PONS / "labels"])


def test_the_ranges_are_disjoint_by_definition():
    tune, certify = POSITION_RANGES["tune"], POSITION_RANGES["certify"]
    for name, (skip, count) in certify.sets.items():
        if name in tune.sets:
            tune_skip, tune_count = tune.sets[name]
            assert skip >= tune_skip + tune_count or skip + count <= tune_skip
        assert not set(range(skip, skip + count)) & set(SEEN[name])


@needs_pons
def test_certify_shares_no_position_with_tune_or_what_tuning_saw(pons):
    tune, certify = select_range(pons, "tune"), select_range(pons, "certify")
    assert len(tune) == 1200 and len(certify) == 400
    assert not set(tune.moves) & set(certify.moves)
    assert certify.mistake_possible.all() and tune.mistake_possible.all()
    rank = mistake_possible_rank(pons)
    chosen = set(certify.moves)
    for index, name in enumerate(pons.set_names):
        seen = (pons.set_index == index) & np.isin(rank, list(SEEN[name]))
        assert not chosen & {pons.moves[i] for i in np.flatnonzero(seen)}, name


@needs_pons
def test_the_certification_positions_are_stable(pons):
    # A digest of the move sequences, in order: changing a range (or how it is counted)
    # changes the certification set, which must then be said and re-measured.
    certify = select_range(pons, "certify")
    digest = hashlib.sha256("\n".join(certify.moves).encode()).hexdigest()[:16]
    assert digest == CERTIFY_DIGEST
    assert [certify.set_names[i] for i in np.unique(certify.set_index)] == [
        "Test_L1_R1", "Test_L3_R1"]


CERTIFY_DIGEST = "d53b8c1f2492e819"  # also computed from the TSV text alone


@needs_pons
def test_eval_and_the_benchmark_select_the_same_range(pons, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "zeroplay.cli", "eval", "random", "--game", "connect4",
         "--positions", str(PONS / "labels"), "--range", "certify", "--json"],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["overall"]["positions"] == report["overall"]["mistake_possible"] == 400
    assert sorted(report["sets"]) == ["Test_L1_R1", "Test_L3_R1"]
    bench = load_benchmark("connect4_strength")
    labels = PONS / "labels" / "Test_L3_R1.tsv"
    certify = select_range(pons, "certify")
    end_easy = certify.take(np.flatnonzero(
        certify.set_index == certify.set_names.index("Test_L3_R1")))
    assert bench.range_positions(labels, "certify").moves == end_easy.moves
    assert len(end_easy) == 200
    assert len(bench.range_positions(PONS / "labels" / "Test_L1_R3.tsv", "certify")) == 0


def test_an_unknown_range_or_one_without_pons_files_is_a_one_line_error(tmp_path):
    for args in (["--range", "nosuch"], ["--range", "certify"]):
        result = subprocess.run(
            [sys.executable, "-m", "zeroplay.cli", "eval", "random", "--game", "connect4",
             *args], capture_output=True, text=True, timeout=300, cwd=ROOT)
        assert result.returncode == 2
        assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr
