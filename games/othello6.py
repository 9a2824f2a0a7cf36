"""Othello (Reversi) on a 6x6 board, as bitboards; the same kernels build 8x8.

Bit ``row * size + col`` is one cell, row 0 at the top (rank ``1`` in the notation, as OpenSpiel
prints its board) and column 0 on the left (file ``a``). Action ``cell`` places a stone there;
action ``size * size`` (36 here) is ``pass``, legal only when no placement flips a stone. The
state's ``STONES`` field holds the side to move's stones and ``OCCUPIED`` every stone; the game
starts from the four centre stones (White on c3 and d4, Black on d3 and c4), Black first.

The game ends after a move when neither side can move; the one with more stones wins, equal is
a draw. So a game never ends on a pass, and it can end with the side to move the winner
(``TO_MOVE_WON``).

The bitboard kernels (``zeroplay.games.othello6_board``) take the board's ``size`` (6 or 8)
and read that size's shift amounts and masks from module-level tables; the 6x6 rule
functions below pass the constant ``SIZE``, so
after inlining the compiled code is specialised to it. The 8x8 build (``board_*`` with
``size=8``) exists for the differential test against OpenSpiel. Bitboards are ``uint64``
inside (8x8 uses bit 63) and stored in the state as the same 64 bits read as ``int64``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numba import njit

from zeroplay.games import compiled_cache
from zeroplay.games.base import (
    OCCUPIED,
    STONES,
    AgentDefaults,
    Appearance,
    Game,
    IllegalMoveError,
    PerfectPlayer,
    PositionRange,
    Reference,
    Rules,
    Symmetry,
    cell_of_player,
    read_run_defaults,
    spaced_row,
    styled,
)

# The board's kernels, read here by the rule tests too.
from zeroplay.games.othello6_board import (  # noqa: F401
    BOARD_MASK,
    FILES,
    MAX_GAME_LENGTH,
    NUM_ACTIONS,
    NUM_CELLS,
    PASS,
    SIZE,
    board_apply_action,
    board_encode,
    board_initial_state,
    board_is_legal,
    board_legal_mask,
    flip_bits,
    move_bits,
    perft,
    perft_bits,
    popcount,
    unsigned,
)

compiled_cache.follow_sources(__file__)  # its kernels inline the board's

GAME_ID = 2  # the next free id after tictactoe (0) and connect4 (1)
NUM_PLANES = 4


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


# A second late-game set for certifying: other seeds, openings and depth than the default
# set, and none of its positions (benchmarks/make_othello6_positions.py --exclude).
POSITION_RANGES = {
    "certify": PositionRange("the shipped certification set: 600 mistake-possible positions "
                             "with 10-16 empties from classical:3 games after 8 random moves, "
                             "none in the default set, labelled by the endgame solver",
                             {"othello6_certify": (0, None)}, "othello6_certify"),
}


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
        pg_recipes=Path(__file__).with_suffix(".pg.toml"),
        agent_defaults=AgentDefaults(simulations=200, opening_moves=2),
        title="Othello 6x6",
        appearance=Appearance(("Black", "White"), ("#1d1d1d", "#f7f7f7"), "#2e7d4f"),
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
        position_ranges=POSITION_RANGES,
        opponents={"classical": _classical},
        openspiel_name=None,
    )


GAME = make_game(GAME_ID)
