"""The classical 6x6 Othello opponent: legal, seeded, corner-minded, exact where it sees the
end, and far better than random."""

from __future__ import annotations

import numpy as np
import pytest

from zeroplay.games import othello6 as othello
from zeroplay.games.othello6_classical import classical_move
from zeroplay.games.othello6_solver import OthelloSolver

GAME = othello.GAME


def position(black: list[str], white: list[str]) -> np.ndarray:
    """Black to move with these stones."""
    stones = [sum(1 << GAME.parse_move(c) for c in cells) for cells in (black, white)]
    state = GAME.initial_state()
    state[0], state[1] = stones[0], stones[0] | stones[1]
    return state


def test_it_plays_only_legal_moves():
    rng = np.random.default_rng(0)
    for depth in (1, 2, 3):
        for game in range(20):
            state, ply = GAME.initial_state(), 0
            while not GAME.is_terminal(state):
                if ply % 2 == game % 2:
                    action = int(classical_move(state, depth, game * 100 + ply))
                    assert action in GAME.legal_actions(state), (depth, GAME.render(state))
                else:
                    action = int(rng.choice(GAME.legal_actions(state)))
                state, ply = GAME.apply(state, action), ply + 1


def test_the_seed_breaks_ties_and_fixes_the_move():
    # The four opening moves are images of each other: a tie the seed decides.
    start = GAME.initial_state()
    chosen = {int(classical_move(start, 2, seed)) for seed in range(40)}
    assert chosen == set(GAME.legal_actions(start))
    for seed in range(10):
        assert len({int(classical_move(start, 3, seed)) for _ in range(3)}) == 1


def test_it_takes_a_corner_over_an_otherwise_equal_move():
    # Black's two moves each turn over one stone: a1 (b1, against c1) or c2 (c3, against c4).
    state = position(["c1", "c4"], ["b1", "c3"])
    assert sorted(GAME.legal_actions(state)) == [GAME.parse_move("a1"), GAME.parse_move("c2")]
    for depth in (1, 2, 3, 4):
        for seed in range(8):
            assert GAME.format_move(int(classical_move(state, depth, seed))) == "a1"


def test_it_passes_when_it_must_and_refuses_bad_calls():
    must_pass = position(["a1", "c1"], ["b1"])
    assert classical_move(must_pass, 2, 0) == othello.PASS
    with pytest.raises(ValueError, match="at least 1 ply"):
        classical_move(GAME.initial_state(), 0, 0)
    finished = GAME.apply(position(["a1"], ["b1"]), GAME.parse_move("c1"))
    with pytest.raises(ValueError, match="game is over"):
        classical_move(finished, 2, 0)


def test_a_search_that_reaches_the_end_plays_perfectly():
    """With the whole game within its depth, the evaluation is the result: the move it picks
    scores the best final disc difference by the solver."""
    rng = np.random.default_rng(4)
    solver = OthelloSolver(table_bits=12)
    checked = 0
    while checked < 30:
        state = GAME.initial_state()
        while not GAME.is_terminal(state) and GAME.num_actions - 1 - int(
                othello.unsigned(state[1])).bit_count() > 5:
            state = GAME.apply(state, int(rng.choice(GAME.legal_actions(state))))
        if GAME.is_terminal(state):
            continue
        scores = solver.move_scores(state)
        action = int(classical_move(state, 12, checked))  # 5 empties: at most 10 plies
        assert scores[action] == scores.max(), GAME.render(state)
        checked += 1


def test_it_beats_a_random_player():
    """A sanity check, not a strength claim: 100 games at depth 2, 50 with each colour."""
    rng = np.random.default_rng(2)
    wins = 0
    for game in range(100):
        classical_player = 1 + game % 2
        state = GAME.initial_state()
        while not GAME.is_terminal(state):
            if GAME.to_move(state) == classical_player:
                action = int(classical_move(state, 2, game))
            else:
                action = int(rng.choice(GAME.legal_actions(state)))
            state = GAME.apply(state, action)
        wins += GAME.winner(state) == classical_player
    assert wins >= 95, f"won {wins} of 100"
