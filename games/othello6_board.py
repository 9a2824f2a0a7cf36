"""Othello's board as bitboards, for any size <= 8: the kernels the rules
(``zeroplay.games.othello6``), its endgame solver and its classical opponent share (a module of
its own, so the solver and the opponent need not import the game, nor the game them).

Bit ``row * size + col`` is one cell, row 0 at the top and column 0 on the left. Every kernel
takes the board's ``size`` (6 or 8) and reads that size's shift amounts and masks from
module-level tables. Bitboards are ``uint64`` inside (8x8 uses bit 63) and stored in the state
as the same 64 bits read as ``int64``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from zeroplay.games.base import (
    DRAW,
    LAST_MOVER_WON,
    OCCUPIED,
    PLY,
    STATE_SIZE,
    STATUS,
    STONES,
    TO_MOVE_WON,
)

SIZE = 6
NUM_CELLS = SIZE * SIZE
PASS = NUM_CELLS
NUM_ACTIONS = NUM_CELLS + 1
# Every pass is followed by a placement (a pass is legal only while the opponent can move),
# and there are at most NUM_CELLS - 4 placements.
MAX_GAME_LENGTH = 2 * (NUM_CELLS - 4)
FILES = "abcdefgh"

DIRECTIONS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))
MAX_SIZE = 8


def _direction_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each size and direction (d_row, d_col): how far to shift a bitboard left or right
    to move every stone one step that way, and the mask of cells a step can land on (so no
    stone wraps round to the next row or leaves the board)."""
    left = np.zeros((MAX_SIZE + 1, len(DIRECTIONS)), dtype=np.uint64)
    right = np.zeros_like(left)
    mask = np.zeros_like(left)
    board = np.zeros(MAX_SIZE + 1, dtype=np.uint64)
    for size in range(2, MAX_SIZE + 1):
        board[size] = (1 << (size * size)) - 1
        for d, (d_row, d_col) in enumerate(DIRECTIONS):
            shift = d_row * size + d_col
            left[size, d], right[size, d] = max(shift, 0), max(-shift, 0)
            mask[size, d] = sum(1 << (row * size + col)
                                for row in range(size) for col in range(size)
                                if 0 <= row - d_row < size and 0 <= col - d_col < size)
    return left, right, mask, board


SHIFT_LEFT, SHIFT_RIGHT, STEP_MASK, BOARD_MASK = _direction_tables()
M1, M2, M4 = (np.uint64(0x5555555555555555), np.uint64(0x3333333333333333),
              np.uint64(0x0F0F0F0F0F0F0F0F))
H01 = np.uint64(0x0101010101010101)


# ---- bitboard kernels (any size) ----------------------------------------------------------
@njit(cache=True, inline="always")
def popcount(x):
    """Number of set bits of a uint64 (SWAR: numba has no popcount)."""
    x = x - ((x >> np.uint64(1)) & M1)
    x = (x & M2) + ((x >> np.uint64(2)) & M2)
    x = (x + (x >> np.uint64(4))) & M4
    return np.int64((x * H01) >> np.uint64(56))


@njit(cache=True, inline="always")
def step(x, d, size):
    """Every stone of bitboard ``x`` moved one cell in direction ``d`` (off-board ones drop)."""
    return ((x << SHIFT_LEFT[size, d]) >> SHIFT_RIGHT[size, d]) & STEP_MASK[size, d]


@njit(cache=True, inline="always")
def move_bits(own, opp, size):
    """Bitboard of the empty cells where ``own`` may play: each closes a line of ``opp``."""
    empty = ~(own | opp) & BOARD_MASK[size]
    moves = np.uint64(0)
    for d in range(8):
        run = step(own, d, size) & opp
        for _ in range(size - 3):  # a line holds at most size - 2 opponent stones
            run |= step(run, d, size) & opp
        moves |= step(run, d, size) & empty
    return moves


@njit(cache=True, inline="always")
def flip_bits(own, opp, move, size):
    """The ``opp`` stones that ``own`` turns over by playing the single-bit ``move``."""
    flips = np.uint64(0)
    for d in range(8):
        line = np.uint64(0)
        x = step(move, d, size)
        while x & opp:
            line |= x
            x = step(x, d, size)
        if x & own:
            flips |= line
    return flips


@njit(cache=True, inline="always")
def final_status(own_after, opp_after):
    """STATUS of a finished game from the stones of the last mover and of the side to move."""
    mover, to_move = popcount(own_after), popcount(opp_after)
    if mover > to_move:
        return LAST_MOVER_WON
    if mover < to_move:
        return TO_MOVE_WON
    return DRAW


# ---- state rules (any size) ---------------------------------------------------------------
@njit(cache=True, inline="always")
def board_legal_mask(state, out, size) -> int:
    own = np.uint64(state[STONES])
    opp = own ^ np.uint64(state[OCCUPIED])
    moves = move_bits(own, opp, size)
    cells = size * size
    count = 0
    for cell in range(cells):
        legal = (moves >> np.uint64(cell)) & np.uint64(1) != 0
        out[cell] = legal
        count += legal
    out[cells] = count == 0
    return max(count, 1)


@njit(cache=True, inline="always")
def board_is_legal(state, action, size) -> bool:
    own = np.uint64(state[STONES])
    moves = move_bits(own, own ^ np.uint64(state[OCCUPIED]), size)
    if action == size * size:
        return moves == 0
    return (moves >> np.uint64(action)) & np.uint64(1) != 0


@njit(cache=True, inline="always")
def board_apply_action(state, action, size) -> None:
    own = np.uint64(state[STONES])
    occupied = np.uint64(state[OCCUPIED])
    opp = own ^ occupied
    state[PLY] += 1
    if action == size * size:  # pass: the opponent moves next (it can, or pass was illegal)
        state[STONES] = np.int64(opp)
        return
    move = np.uint64(1) << np.uint64(action)
    flips = flip_bits(own, opp, move, size)
    own |= move | flips
    opp &= ~flips
    state[STONES] = np.int64(opp)
    state[OCCUPIED] = np.int64(occupied | move)
    if move_bits(opp, own, size) == 0 and move_bits(own, opp, size) == 0:
        state[STATUS] = final_status(own, opp)


@njit(cache=True, inline="always")
def board_encode(state, planes, size) -> None:
    """Planes: side to move's stones, opponent's stones, legal placements, all ones (the
    board's extent, which zero padding would otherwise hide)."""
    own = np.uint64(state[STONES])
    opp = own ^ np.uint64(state[OCCUPIED])
    moves = move_bits(own, opp, size)
    for row in range(size):
        for col in range(size):
            bit = np.uint64(row * size + col)
            planes[0, row, col] = (own >> bit) & np.uint64(1)
            planes[1, row, col] = (opp >> bit) & np.uint64(1)
            planes[2, row, col] = (moves >> bit) & np.uint64(1)
            planes[3, row, col] = 1.0


# Recursive cached kernels carry one explicit signature: with two (inferred from differently
# typed calls) numba's cache loaded a version whose recursive call crashed (exit 139).
@njit("int64(uint64, uint64, int64, int64)", cache=True)
def perft_bits(own, opp, depth, size):
    """Positions reached by exactly ``depth`` plies (a pass is a ply; a game that ends sooner
    counts nothing)."""
    if depth == 0:
        return 1
    moves = move_bits(own, opp, size)
    if moves == 0:
        if move_bits(opp, own, size) == 0:
            return 0
        return perft_bits(opp, own, depth - 1, size)
    total = 0
    while moves:
        move = moves & (~moves + np.uint64(1))
        moves ^= move
        flips = flip_bits(own, opp, move, size)
        total += perft_bits(opp & ~flips, own | move | flips, depth - 1, size)
    return total


def unsigned(field: int) -> int:
    """A bitboard field of the state (64 bits read as int64) as a non-negative int."""
    return int(field) & ((1 << 64) - 1)


def perft(state: np.ndarray, depth: int, size: int = SIZE) -> int:
    """``perft_bits`` from a state."""
    own, occupied = unsigned(state[STONES]), unsigned(state[OCCUPIED])
    return int(perft_bits(np.uint64(own), np.uint64(own ^ occupied), depth, size))


def board_initial_state(size: int) -> np.ndarray:
    """The standard start: White on the centre's main diagonal, Black on the other, Black to
    move."""
    mid = size // 2
    black = (1 << ((mid - 1) * size + mid)) | (1 << (mid * size + mid - 1))
    white = (1 << ((mid - 1) * size + mid - 1)) | (1 << (mid * size + mid))
    state = np.zeros(STATE_SIZE, dtype=np.int64)
    state[STONES] = black
    state[OCCUPIED] = black | white
    return state
