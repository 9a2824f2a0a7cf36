"""Random playouts in compiled code: the rollout evaluator and the rules benchmark use them."""

from __future__ import annotations

import numpy as np
from numba import njit

from zeroplay.games import dispatch
from zeroplay.games.base import PLY, STATE_SIZE, STATUS, last_mover_result
from zeroplay.search import rng as rng_mod

MAX_ACTIONS = 64  # scratch size for legal masks; every game here has fewer actions


@njit(cache=True)
def random_action(game_id, state, rng, slot, legal) -> int:
    """A legal action chosen uniformly (``legal`` is scratch space)."""
    count = dispatch.legal_mask(game_id, state, legal)
    pick = rng_mod.below(rng, slot, count)
    for action in range(legal.shape[0]):
        if legal[action]:
            if pick == 0:
                return action
            pick -= 1
    return -1


@njit(cache=True)
def playout(game_id, num_actions, state, rng, slot) -> float:
    """Play uniformly random moves from ``state`` (left unchanged) to the end.

    Returns the result from the view of the side to move at ``state``: 1 win, 0 draw, -1 loss.
    """
    work = np.empty_like(state)
    legal = np.zeros(num_actions, dtype=np.bool_)
    return playout_with(game_id, state, rng, slot, work, legal)


@njit(cache=True)
def playout_with(game_id, state, rng, slot, work, legal) -> float:
    """``playout`` with caller-owned scratch arrays (no allocation: the search's hot path)."""
    work[:] = state
    start_ply = work[PLY]
    while work[STATUS] == 0:
        dispatch.apply_action(game_id, work, random_action(game_id, work, rng, slot, legal))
    result = float(last_mover_result(work[STATUS]))
    # We made the last move iff an odd number of plies were played since the start.
    return result if (work[PLY] - start_ply) % 2 == 1 else -result


@njit(cache=True)
def mean_playouts(game_id, num_actions, states, rng, count):
    """The mean result of ``count`` random playouts from each of ``states`` (side to move's
    view), as float32: the rollout half of the mixed leaf evaluation."""
    out = np.zeros(states.shape[0], dtype=np.float32)
    work = np.empty(states.shape[1], dtype=np.int64)
    legal = np.zeros(num_actions, dtype=np.bool_)
    for i in range(states.shape[0]):
        total = 0.0
        for _ in range(count):
            total += playout_with(game_id, states[i], rng, 0, work, legal)
        out[i] = total / count
    return out


@njit(cache=True)
def playout_many(game_id, num_actions, count, seed_state):
    """``count`` random games from the empty board; returns (moves played, results sum).

    Used to benchmark the rules: every move is a legal-mask computation, a random choice and
    an apply, all in compiled code.
    """
    rng = np.empty(1, dtype=np.uint64)
    rng[0] = seed_state
    state = np.zeros(STATE_SIZE, dtype=np.int64)
    legal = np.zeros(num_actions, dtype=np.bool_)
    moves = 0
    result_sum = 0.0
    for _ in range(count):
        state[:] = 0
        while state[STATUS] == 0:
            dispatch.apply_action(game_id, state, random_action(game_id, state, rng, 0, legal))
        moves += state[PLY]
        result_sum += 1.0 if last_mover_result(state[STATUS]) != 0 else 0.0
    return moves, result_sum
