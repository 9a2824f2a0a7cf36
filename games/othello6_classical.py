"""A fixed classical opponent for 6x6 Othello: alpha-beta to a fixed depth over a standard
positional evaluation, compiled.

The evaluation, from the side to move's view, adds up
* square values: corners high; the squares next to a corner (C: along the edge, X: on the
  diagonal) negative while that corner is empty, since they hand it to the opponent, and
  plain once it is taken; the other edges good; the ring round the centre slightly bad;
* mobility: the difference in legal moves;
* disc parity, late (``LATE_EMPTIES`` or fewer empty cells): the difference in stones;
and scores a finished game as a win or loss of ``WIN`` plus the disc difference, so the
search prefers any win to any evaluation and, among wins, the larger one.

``classical_move(state, depth, seed)`` searches ``depth`` plies (a pass is a ply) and plays
the first best move in an order shuffled by ``seed``: ties go to a seeded random one, and a
given seed always plays the same game.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from zeroplay.games import compiled_cache
from zeroplay.games.base import OCCUPIED, ONGOING, STATUS, STONES
from zeroplay.games.othello6_board import (
    BOARD_MASK,
    NUM_CELLS,
    PASS,
    SIZE,
    flip_bits,
    move_bits,
    popcount,
)

compiled_cache.follow_sources(__file__)  # its kernels inline the board's

WIN = 10_000
INFINITY = 1_000_000
MOBILITY_WEIGHT = 8
DISC_WEIGHT = 10
LATE_EMPTIES = 8
BOARD = BOARD_MASK[SIZE]


def _mask(names: str) -> np.uint64:
    cells = [(int(n[1]) - 1) * SIZE + "abcdef".index(n[0]) for n in names.split()]
    return np.uint64(sum(1 << cell for cell in cells))


CORNER_CELLS = ("a1", "f1", "a6", "f6")
CORNERS = np.array([_mask(c) for c in CORNER_CELLS], dtype=np.uint64)
X_SQUARES = np.array([_mask(x) for x in ("b2", "e2", "b5", "e5")], dtype=np.uint64)
C_SQUARES = np.array([_mask(c) for c in ("b1 a2", "e1 f2", "a5 b6", "f5 e6")], dtype=np.uint64)
OTHER_EDGES = _mask("c1 d1 a3 a4 f3 f4 c6 d6")
INNER_RING = _mask("c2 d2 b3 b4 e3 e4 c5 d5")
CORNER_VALUE, X_VALUE, C_VALUE, EDGE_VALUE, RING_VALUE = 100, -40, -20, 10, -5


@njit(cache=True, inline="always")
def stone_balance(own, opp, mask):
    return popcount(own & mask) - popcount(opp & mask)


@njit(cache=True)
def evaluate(own, opp):
    """The position's value for ``own``, the side to move."""
    own_moves = popcount(move_bits(own, opp, SIZE))
    opp_moves = popcount(move_bits(opp, own, SIZE))
    discs = popcount(own) - popcount(opp)
    if own_moves == 0 and opp_moves == 0:
        return (WIN if discs > 0 else -WIN if discs < 0 else 0) + discs
    value = (EDGE_VALUE * stone_balance(own, opp, OTHER_EDGES)
             + RING_VALUE * stone_balance(own, opp, INNER_RING)
             + MOBILITY_WEIGHT * (own_moves - opp_moves))
    occupied = own | opp
    for corner in range(4):
        value += CORNER_VALUE * stone_balance(own, opp, CORNERS[corner])
        if occupied & CORNERS[corner]:  # taken: its neighbours are plain edge and inner cells
            value += EDGE_VALUE * stone_balance(own, opp, C_SQUARES[corner])
        else:
            value += (X_VALUE * stone_balance(own, opp, X_SQUARES[corner])
                      + C_VALUE * stone_balance(own, opp, C_SQUARES[corner]))
    if popcount(~occupied & BOARD) <= LATE_EMPTIES:
        value += DISC_WEIGHT * discs
    return value


@njit(cache=True, inline="always")
def static_key(move):
    """Ordering key of a single-bit move (lower first): corners, edges, inner, X last."""
    if move & (CORNERS[0] | CORNERS[1] | CORNERS[2] | CORNERS[3]):
        return 0
    if move & (X_SQUARES[0] | X_SQUARES[1] | X_SQUARES[2] | X_SQUARES[3]):
        return 3
    if move & OTHER_EDGES:
        return 1
    return 2


# One explicit signature: a recursive kernel cached with several crashed when loaded (exit
# 139; see perft_bits in zeroplay.games.othello6).
@njit("int64(uint64, uint64, int64, int64, int64, int64, int64[:, ::1])", cache=True)
def alphabeta(own, opp, depth, alpha, beta, ply, scratch):
    """Fail-soft negamax value of the position to ``depth`` plies (``scratch[ply]`` holds the
    ply's ordered moves)."""
    moves = move_bits(own, opp, SIZE)
    if depth == 0:
        return evaluate(own, opp)
    if moves == 0:
        if move_bits(opp, own, SIZE) == 0:
            return evaluate(own, opp)  # finished: the result
        return -alphabeta(opp, own, depth - 1, -beta, -alpha, ply + 1, scratch)
    count = 0
    for key in range(4):  # moves grouped by static_key, in board order within a group
        rest = moves
        while rest:
            move = rest & (~rest + np.uint64(1))
            rest ^= move
            if static_key(move) == key:
                scratch[ply, count] = popcount(move - np.uint64(1))
                count += 1
    best = -INFINITY
    for i in range(count):
        move = np.uint64(1) << np.uint64(scratch[ply, i])
        flips = flip_bits(own, opp, move, SIZE)
        value = -alphabeta(opp & ~flips, own | move | flips, depth - 1, -beta, -max(alpha, best),
                           ply + 1, scratch)
        if value > best:
            best = value
            if best >= beta:
                break
    return best


@njit(cache=True, inline="always")
def next_random(x):
    """splitmix64: the next state and a well-mixed output."""
    x = x + np.uint64(0x9E3779B97F4A7C15)
    z = x
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x, z ^ (z >> np.uint64(31))


@njit(cache=True)
def classical_move(state, depth, seed):
    """The classical opponent's action at ``state`` (an unfinished 6x6 Othello state):
    alpha-beta to ``depth`` >= 1 plies, ties broken by ``seed``."""
    if depth < 1:
        raise ValueError("the classical opponent searches at least 1 ply")
    if state[STATUS] != ONGOING:
        raise ValueError("the game is over: there is no move to choose")
    own = np.uint64(state[STONES])
    opp = own ^ np.uint64(state[OCCUPIED])
    moves = move_bits(own, opp, SIZE)
    if moves == 0:
        return PASS
    cells = np.empty(NUM_CELLS, dtype=np.int64)
    count = 0
    while moves:
        move = moves & (~moves + np.uint64(1))
        moves ^= move
        cells[count] = popcount(move - np.uint64(1))
        count += 1
    rng = np.uint64(seed)
    for i in range(count - 1, 0, -1):  # Fisher-Yates
        rng, draw = next_random(rng)
        j = np.int64(draw % np.uint64(i + 1))
        cells[i], cells[j] = cells[j], cells[i]
    scratch = np.empty((depth + 1, NUM_CELLS), dtype=np.int64)
    best, best_cell = -INFINITY, cells[0]
    for i in range(count):
        move = np.uint64(1) << np.uint64(cells[i])
        flips = flip_bits(own, opp, move, SIZE)
        # A window above the best so far: an equal move fails low and the first one stays.
        value = -alphabeta(opp & ~flips, own | move | flips, depth - 1, -INFINITY, -best, 1,
                           scratch)
        if value > best:
            best, best_cell = value, cells[i]
    return best_cell
