"""The 6x6 Othello endgame solver against exhaustive minimax over the game's rules."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from zeroplay.games import othello6 as othello
from zeroplay.games.othello6_solver import ILLEGAL, OthelloSolver

GAME = othello.GAME


def disc_difference(state: np.ndarray) -> int:
    own = othello.unsigned(state[0])
    return own.bit_count() - (own ^ othello.unsigned(state[1])).bit_count()


class Minimax:
    """Every line played out (no pruning, no table) through ``Game.apply``."""

    def __init__(self):
        self.passes = 0

    def score(self, state: np.ndarray) -> int:
        if GAME.is_terminal(state):
            return disc_difference(state)
        actions = GAME.legal_actions(state)
        self.passes += actions == [othello.PASS]
        return max(-self.score(GAME.apply(state, a)) for a in actions)


def random_position(rng: np.random.Generator, empties: int) -> np.ndarray:
    """A position of a uniformly random game with ``empties`` empty cells, not finished."""
    while True:
        state = GAME.initial_state()
        while not GAME.is_terminal(state) and othello.NUM_CELLS - int(
                othello.unsigned(state[1])).bit_count() > empties:
            state = GAME.apply(state, int(rng.choice(GAME.legal_actions(state))))
        if not GAME.is_terminal(state):
            return state


def test_scores_match_exhaustive_minimax():
    """50 random positions with 2 to 7 empty cells, solved one after another by one solver
    (so later ones read bounds the earlier ones stored): every move's exact score."""
    rng = np.random.default_rng(16)
    solver, minimax = OthelloSolver(table_bits=12), Minimax()
    for index in range(50):
        state = random_position(rng, 2 + index % 6)
        expected = np.full(GAME.num_actions, ILLEGAL)
        for action in GAME.legal_actions(state):
            expected[action] = -minimax.score(GAME.apply(state, action))
        assert solver.move_scores(state).tolist() == expected.tolist(), GAME.render(state)
        assert solver.score(state) == expected.max()
        assert solver.score(state, weak=True) == np.sign(expected.max())
        weak = solver.move_scores(state, weak=True)
        legal = expected != ILLEGAL
        assert weak[legal].tolist() == np.sign(expected[legal]).tolist()
        assert (weak[~legal] == ILLEGAL).all()
    assert minimax.passes > 0  # the sample's lines include passes


@njit
def plain_minimax(own, opp):
    """Exhaustive minimax over the compiled kernels: no window, no table, no ordering."""
    moves = othello.move_bits(own, opp, othello.SIZE)
    if moves == 0:
        if othello.move_bits(opp, own, othello.SIZE) == 0:
            return othello.popcount(own) - othello.popcount(opp)
        return -plain_minimax(opp, own)
    best = -100
    while moves:
        move = moves & (~moves + np.uint64(1))
        moves ^= move
        flips = othello.flip_bits(own, opp, move, othello.SIZE)
        best = max(best, -plain_minimax(opp & ~flips, own | move | flips))
    return best


def test_scores_at_ten_and_eleven_empties_match_plain_minimax():
    # Deep enough for the table and the ordering by replies (from 6 and 7 empties) to matter.
    rng = np.random.default_rng(10)
    solver = OthelloSolver(table_bits=10)  # a small table: slots are shared and overwritten
    for index in range(16):
        state = random_position(rng, 10 + index % 2)
        own = np.uint64(othello.unsigned(state[0]))
        opp = np.uint64(othello.unsigned(state[0]) ^ othello.unsigned(state[1]))
        assert solver.score(state) == plain_minimax(own, opp), GAME.render(state)


def test_a_position_that_must_pass_scores_its_pass():
    state = GAME.initial_state()
    black, white = (1 << 0) | (1 << 2), 1 << 1  # a1 c1 Black, b1 White: Black cannot flip b1
    state[0], state[1] = black, black | white
    assert GAME.legal_actions(state) == [othello.PASS]
    scores = OthelloSolver().move_scores(state)
    assert np.flatnonzero(scores != ILLEGAL).tolist() == [othello.PASS]
    # White's only move d1 takes c1; Black's only reply e1 takes the row: 5 to 0.
    assert scores[othello.PASS] == 5 == Minimax().score(state)


def test_a_search_out_of_nodes_says_so_and_a_later_one_agrees():
    rng = np.random.default_rng(12)
    state = random_position(rng, 12)
    solver = OthelloSolver()
    assert solver.solve(state, seconds=None, max_nodes=50) == (None, False)
    assert solver.limited_score(state, seconds=None, max_nodes=50) == (None, False)
    assert solver.nodes == 50
    resumed, done = solver.solve(state, seconds=None)
    assert done and resumed.tolist() == OthelloSolver().move_scores(state).tolist()
    timed, done = OthelloSolver().solve(state, seconds=10.0)
    assert done and timed.tolist() == resumed.tolist()
    assert solver.limited_score(state, seconds=10.0) == (resumed.max(), True)


def test_a_finished_game_is_refused():
    state = GAME.initial_state()
    state[0], state[1] = 1 << 0, (1 << 0) | (1 << 1)  # a1 Black, b1 White, Black to move
    finished = GAME.apply(state, GAME.parse_move("c1"))  # takes White's last stone
    assert GAME.is_terminal(finished)
    with pytest.raises(ValueError, match="game is over"):
        OthelloSolver().score(finished)
    with pytest.raises(ValueError, match="game is over"):
        OthelloSolver().move_scores(finished)


CACHED_RUN = """
import numpy as np
from zeroplay.games import othello6
from zeroplay.games.othello6_classical import classical_move
from zeroplay.games.othello6_solver import OthelloSolver, random_position
state = random_position(np.random.default_rng(5), 12)
print(othello6.perft(othello6.GAME.initial_state(), 6), OthelloSolver(12).score(state),
      classical_move(state, 3, 7))
"""


def test_a_new_process_runs_the_cached_kernels():
    """The recursive kernels (perft, the solver's negamax, the opponent's alphabeta) as
    numba's cache gives them to a second process. Compiled with two signatures each, they
    were cached so and the second process crashed (exit 139) on its first search."""
    import subprocess
    import sys

    from zeroplay.games.othello6_classical import classical_move
    from zeroplay.games.othello6_solver import random_position

    state = random_position(np.random.default_rng(5), 12)
    expected = (f"{othello.perft(GAME.initial_state(), 6)} {OthelloSolver(12).score(state)} "
                f"{classical_move(state, 3, 7)}")  # compiled (or loaded) and cached here
    for _ in range(2):  # the first may compile what this process did not; the second loads
        run = subprocess.run([sys.executable, "-c", CACHED_RUN], capture_output=True,
                             text=True, timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
        assert run.stdout.split() == expected.split()
