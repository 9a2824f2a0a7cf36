"""Othello (Reversi) on a 6x6 board, as bitboards; the same kernels build 8x8.

Bit ``row * size + col`` is one cell, row 0 at the top (rank ``1`` in the notation, as OpenSpiel
prints its board) and column 0 on the left (file ``a``). Action ``cell`` places a stone there;
action ``size * size`` (36 here) is ``pass``, legal only when no placement flips a stone. The
state's ``STONES`` field holds the side to move's stones and ``OCCUPIED`` every stone; the game
starts from the four centre stones (White on c3 and d4, Black on d3 and c4), Black first.

The game ends after a move when neither side can move; the one with more stones wins, equal is
a draw. So a game never ends on a pass, and it can end with the side to move the winner
(``TO_MOVE_WON``).

Every kernel takes the board's ``size`` (6 or 8) and reads that size's shift amounts and
masks from module-level tables; the 6x6 rule functions below pass the constant ``SIZE``, so
after inlining the compiled code is specialised to it. The 8x8 build (``board_*`` with
``size=8``) exists for the differential test against OpenSpiel. Bitboards are ``uint64``
inside (8x8 uses bit 63) and stored in the state as the same 64 bits read as ``int64``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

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
    AgentDefaults,
    Game,
    IllegalMoveError,
    PerfectPlayer,
    Reference,
    Rules,
    Symmetry,
    cell_of_player,
    read_run_defaults,
    spaced_row,
    styled,
)

GAME_ID = 2  # the next free id after tictactoe (0) and connect4 (1)
SIZE = 6
NUM_CELLS = SIZE * SIZE
PASS = NUM_CELLS
NUM_ACTIONS = NUM_CELLS + 1
NUM_PLANES = 4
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


# ---- the 6x6 game's rule functions --------------------------------------------------------
@njit(cache=True, inline="always")
def legal_mask(state, out) -> int:
    return board_legal_mask(state, out, SIZE)


@njit(cache=True, inline="always")
def is_legal(state, action) -> bool:
    return board_is_legal(state, action, SIZE)


@njit(cache=True, inline="always")
def apply_action(state, action) -> None:
    board_apply_action(state, action, SIZE)


@njit(cache=True, inline="always")
def encode(state, planes) -> None:
    board_encode(state, planes, SIZE)


# ---- the Python side: symmetries, notation, rendering ---------------------------------------
def _symmetries() -> tuple[Symmetry, ...]:
    """The 8 symmetries of the square. The first four keep the start position (its diagonals
    carry one colour each); the other four swap its colours, but the rules do not care, so
    every one maps a position and its legal moves and value onto an equally valid one."""
    grid = np.arange(NUM_CELLS).reshape(SIZE, SIZE)
    images = {
        "identity": grid, "rotate180": np.rot90(grid, 2), "transpose": grid.T,
        "anti_transpose": np.rot90(grid, 2).T, "rotate90": np.rot90(grid, 1),
        "rotate270": np.rot90(grid, 3), "mirror_columns": grid[:, ::-1],
        "mirror_rows": grid[::-1, :],
    }
    return tuple(Symmetry(name, image.ravel().copy(), np.append(image.ravel(), PASS))
                 for name, image in images.items())


class Othello6(Game):
    """Othello on 6x6: moves ``a1``..``f6`` (file, then rank from the top) and ``pass``."""

    size = SIZE

    def initial_state(self) -> np.ndarray:
        return board_initial_state(self.size)

    def format_move(self, action: int) -> str:
        if action == PASS:
            return "pass"
        return self.format_cell(action)

    def parse_move(self, text: str) -> int:
        """``a1``..``f6`` or ``pass`` (any case); does not check legality."""
        word = text.strip().lower()
        if word == "pass":
            return PASS
        if (len(word) >= 2 and word[0] in FILES[:self.size] and word[1:].isascii()
                and word[1:].isdigit() and 1 <= int(word[1:]) <= self.size):
            return (int(word[1:]) - 1) * self.size + FILES.index(word[0])
        last = FILES[self.size - 1]
        raise IllegalMoveError(
            f"{text!r} is not a move: expected a cell a1..{last}{self.size} or pass", move=text)

    @property
    def illegal_reason(self) -> str:
        return "a move must turn over a stone (pass only when none can)"

    def landing_cell(self, state: np.ndarray, action: int) -> int | None:
        """The cell a placement fills; None for ``pass``, which places nothing."""
        return None if action == PASS else action

    def transform_state(self, state: np.ndarray, symmetry: Symmetry) -> np.ndarray:
        """The position ``symmetry`` maps ``state`` to (bit ``cell`` is cell ``cell``): the
        same side to move, its stones moved."""
        image = state.copy()
        for field in (STONES, OCCUPIED):
            bits = unsigned(state[field])
            moved = sum(1 << cell for cell, source in enumerate(symmetry.cell_source)
                        if (bits >> int(source)) & 1)
            image[field] = np.uint64(moved).astype(np.int64)
        return image

    def format_cell(self, cell: int) -> str:
        return f"{FILES[cell % self.size]}{cell // self.size + 1}"

    def stone_counts(self, state: np.ndarray) -> tuple[int, int]:
        """(Black's stones, White's stones)."""
        occupied, to_move = unsigned(state[OCCUPIED]), unsigned(state[STONES])
        mover, other = to_move.bit_count(), (occupied ^ to_move).bit_count()
        return (mover, other) if self.to_move(state) == 1 else (other, mover)

    def render(self, state: np.ndarray, color: bool = False, last: int | None = None,
               line: Sequence[int] = ()) -> str:
        marks = {0: ".", 1: "X", 2: "O"}
        if color:
            marks = {0: "\033[2m.\033[0m", 1: "\033[1;31mX\033[0m", 2: "\033[1;33mO\033[0m"}
        files = "  " + " ".join(FILES[:self.size])
        rows = [files]
        for row in range(self.size):
            cells = []
            for col in range(self.size):
                cell = row * self.size + col
                mark = marks[cell_of_player(state, cell)]
                cells.append(styled(mark, cell == last, cell in line) if color else mark)
            marked = (None if color or last is None or last // self.size != row
                      else last % self.size)
            rows.append(f"{row + 1}" + spaced_row(cells, marked) + f"{row + 1}")
        black, white = self.stone_counts(state)
        rows.append(files + f"    X {black}  O {white}")
        return "\n".join(rows)


def _perfect_player() -> PerfectPlayer:
    from zeroplay.games.othello6_solver import PerfectOthello

    return PerfectOthello()


def _reference() -> Reference:
    from zeroplay.games.othello6_reference import PlainOthello

    # Distinct positions (board and side to move) after n plies from the start, counted by
    # zeroplay.games.testing.count_positions on these rules and by a breadth-first walk of
    # the plain-Python reference alike (tests/test_othello_game.py repeats the latter).
    return Reference(positions_by_ply=POSITIONS_BY_PLY, rules=PlainOthello(SIZE))


POSITIONS_BY_PLY = (1, 4, 12, 54, 236, 1256, 6528)


def _classical(depth: int) -> Callable[[np.ndarray, int], int]:
    """The classical opponent searching ``depth`` plies, as a move function (state, seed)."""
    from zeroplay.games.othello6_classical import classical_move

    if depth < 1:
        raise ValueError("the classical opponent searches at least 1 ply")
    return lambda state, seed: int(classical_move(state, depth, seed))


def make_game(game_id: int = GAME_ID) -> Othello6:
    """The 6x6 game's description for the registry."""
    return Othello6(
        name="othello6",
        game_id=game_id,
        num_actions=NUM_ACTIONS,
        board_shape=(SIZE, SIZE),
        num_planes=NUM_PLANES,
        max_game_length=MAX_GAME_LENGTH,
        # Legal moves (a forced pass counts 1) averaged over every position of 2,000 seeded
        # uniformly random games: 5.20 (32.5 plies and 0.55 passes a game, 39 plies at most).
        typical_legal_moves=5.2,
        symmetries=_symmetries(),
        rules=Rules(legal_mask, is_legal, apply_action, encode),
        run_defaults=read_run_defaults(Path(__file__).with_suffix(".toml")),
        agent_defaults=AgentDefaults(simulations=200, opening_moves=2),
        title="Othello 6x6",
        move_help="a cell a1-f6, or pass when you have no move",
        example_moves="c2 b2",
        pass_action=PASS,
        has_winning_line=False,
        # Opening up to 12 stones, end from 20 (16 empties or fewer: the solver is exact there).
        stage_bounds=(12, 19),
        perfect_player=_perfect_player,
        reference=_reference,
        # Late-game positions labelled by the solver (benchmarks/make_othello6_positions.py).
        default_positions="othello6_positions.tsv",
        opponents={"classical": _classical},
        openspiel_name=None,
    )


GAME = make_game(GAME_ID)
