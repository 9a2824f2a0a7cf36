"""The Connect Four solver against Pascal Pons' labels and an independent exhaustive search."""

from __future__ import annotations

import itertools
import random
import time

import numpy as np
import pytest
from pons_sets import PONS

from zeroplay.games import CONNECT4
from zeroplay.games import reference_rules as rules
from zeroplay.games.base import DRAW, STATUS
from zeroplay.games.connect4_solver import FULL_COLUMN, Connect4Solver


def labels(name: str, count: int) -> list[tuple[str, int, list[int]]]:
    """(moves, score, per-column scores with FULL_COLUMN for 'x') of a set's first rows."""
    path = PONS / "labels" / f"{name}.tsv"
    if not path.exists():
        pytest.skip(f"Pons' labels not found at {path} (the shared benchmarks folder)")
    rows = []
    with open(path) as f:
        next(f)
        for line in itertools.islice(f, count):
            moves, score, scores, _ = line.rstrip("\n").split("\t")
            rows.append((moves, int(score),
                         [FULL_COLUMN if v == "x" else int(v) for v in scores.split(",")]))
    return rows


def position(moves: str) -> np.ndarray:
    return CONNECT4.play_sequence(moves)[0]


@pytest.fixture(scope="module")
def solver() -> Connect4Solver:
    return Connect4Solver()


# ---- Pons' labels ---------------------------------------------------------------------------
@pytest.mark.parametrize("name, count", [("Test_L3_R1", 30), ("Test_L2_R1", 30),
                                         ("Test_L2_R2", 10)])
def test_scores_and_move_scores_match_the_labels(solver, name, count):
    for moves, score, columns in labels(name, count):
        state = position(moves)
        assert solver.score(state) == score, moves
        assert solver.move_scores(state).tolist() == columns, moves


def test_begin_positions_score(solver):
    # Scoring a begin position is cheap; analysing every move of one is not (seconds).
    for moves, score, _ in labels("Test_L1_R1", 3):
        assert solver.score(position(moves)) == score, moves


def test_weak_search_gives_the_outcome_sign(solver):
    for moves, score, columns in labels("Test_L2_R2", 10):
        state = position(moves)
        assert solver.score(state, weak=True) == np.sign(score), moves
        weak = solver.move_scores(state, weak=True)
        legal = np.array(columns) != FULL_COLUMN
        assert weak[legal].tolist() == np.sign(np.array(columns)[legal]).tolist(), moves
        assert (weak[~legal] == FULL_COLUMN).all(), moves


def test_mirrored_position_has_mirrored_scores():
    # The table keys a position and its mirror alike: the second search reads the first's.
    solver = Connect4Solver()
    for moves, _, columns in labels("Test_L2_R2", 5):
        mirrored = "".join(str(8 - int(c)) for c in moves)
        assert solver.move_scores(position(moves)).tolist() == columns, moves
        assert solver.move_scores(position(mirrored)).tolist() == columns[::-1], moves


# ---- limits ---------------------------------------------------------------------------------
def test_a_search_stopped_by_its_budget_leaves_correct_bounds_behind():
    solver = Connect4Solver()
    stopped = 0
    for moves, score, columns in labels("Test_L2_R2", 5):
        state = position(moves)
        # What a stopped search stored lets a later one finish sooner, never wrongly.
        for budget in (10, 300, 3000):
            result = solver.limited_score(state, max_nodes=budget)
            assert result in ((None, False), (score, True)), moves
            assert solver.nodes <= budget
            stopped += result == (None, False)
            scores, exact = solver.solve(state, seconds=None, max_nodes=budget)
            assert not exact or scores.tolist() == columns, moves
            stopped += not exact
        assert solver.limited_score(state, max_nodes=10**9) == (score, True), moves
        scores, exact = solver.solve(state, seconds=None, max_nodes=10**9)
        assert exact and scores.tolist() == columns, moves
    assert stopped >= 10


def test_time_limit_stops_a_hard_analysis_in_time(solver):
    started = time.perf_counter()
    assert solver.solve(position("44"), seconds=0.05) == (None, False)
    assert time.perf_counter() - started < 0.5  # generous: the test machine may be busy


def test_time_limit_long_enough_gives_exact_scores(solver):
    for moves, _, columns in labels("Test_L2_R1", 5):
        scores, exact = solver.solve(position(moves), seconds=10.0)
        assert exact and scores.tolist() == columns, moves


# ---- hand-checked positions -----------------------------------------------------------------
def test_immediate_win_scores_22_minus_the_winners_stones(solver):
    # First player has three stones stacked in column 1 and wins with its 4th: 22 - 4.
    state = position("121212")
    assert solver.score(state) == 18
    assert solver.score(state, weak=True) == 1
    # 34 stones: the first player's 18th wins in column 3, 22 - 18.
    state = position("1476421157755316127415273725522444")
    assert solver.score(state) == 4
    assert solver.move_scores(state)[2] == 4
    assert solver.move_scores(state, weak=True)[2] == 1


def test_forced_loss_is_scored_from_the_losers_view(solver):
    # Second player to move, facing an open three on the bottom row (columns 3-5, with 2 and
    # 6 empty): the first player completes four with its 4th stone, so -(22 - 4).
    state = position("37475")
    assert solver.score(state) == -18
    assert solver.move_scores(state).max() == -18


def test_finished_games_are_refused(solver):
    won = position("1212121")
    with pytest.raises(ValueError):
        solver.score(won)
    with pytest.raises(ValueError):
        solver.move_scores(won)
    drawn = position("44")
    drawn[STATUS] = DRAW
    with pytest.raises(ValueError):
        solver.solve(drawn)


def test_table_bits_out_of_range():
    with pytest.raises(ValueError):
        Connect4Solver(table_bits=10)


# ---- an independent exhaustive search on late positions -------------------------------------
def exhaustive_score(s: rules.RefState, memo: dict) -> int:
    """Plain negamax over the reference rules, scored in Pons' convention."""
    key = rules.board_key(s)
    if key not in memo:
        memo[key] = max(exhaustive_move_score(s, m, memo) for m in rules.legal_moves(s))
    return memo[key]


def exhaustive_move_score(s: rules.RefState, move: int, memo: dict) -> int:
    child = rules.play(s, move)
    if child.result == s.player:  # 22 - the stones the mover has after this one
        return 22 - (len(s.moves) + 2) // 2
    if child.result == 0:
        return 0
    return -exhaustive_score(child, memo)


def random_late_positions(count: int, stones: int, seed: int) -> list[str]:
    rng, found = random.Random(seed), []
    while len(found) < count:
        s = rules.new_connect4()
        while len(s.moves) < stones and not rules.is_over(s):
            s = rules.play(s, rng.choice(rules.legal_moves(s)))
        if not rules.is_over(s):
            found.append("".join(str(m + 1) for m in s.moves))
    return found


def test_late_positions_agree_with_exhaustive_search(solver):
    memo: dict = {}
    for moves in random_late_positions(12, stones=33, seed=1):
        ref = rules.from_notation("connect4", moves)
        expected = [exhaustive_move_score(ref, m, memo) if m in rules.legal_moves(ref)
                    else FULL_COLUMN for m in range(7)]
        state = position(moves)
        assert solver.move_scores(state).tolist() == expected, moves
        assert solver.score(state) == max(expected), moves
