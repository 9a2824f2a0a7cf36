"""Connect Four on the standard 7x6 board, as bitboards.

Bit ``col * 7 + row`` (row 0 at the bottom) is one cell; the 7th bit of each column is an
always-empty sentinel so that shifts never wrap between columns (Pascal Pons' layout).
The state's ``STONES`` field holds the side to move's stones and ``OCCUPIED`` every stone.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numba import njit

from zeroplay.games import compiled_cache
from zeroplay.games.base import (
    DRAW,
    LAST_MOVER_WON,
    OCCUPIED,
    PLY,
    STATUS,
    STONES,
    AgentDefaults,
    Game,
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
from zeroplay.games.connect4_board import COLUMN_BITS, HEIGHT, WIDTH

compiled_cache.follow_sources(__file__)  # its kernels inline the board geometry

GAME_ID = 1
NUM_PLANES = 3


@njit(cache=True, inline="always")
def _top_bit(col: int) -> int:
    return 1 << (col * COLUMN_BITS + HEIGHT - 1)


@njit(cache=True, inline="always")
def _bottom_bit(col: int) -> int:
    return 1 << (col * COLUMN_BITS)


@njit(cache=True, inline="always")
def has_four(stones: int) -> bool:
    """Whether a bitboard of one player's stones holds four in a row."""
    for shift in (1, COLUMN_BITS - 1, COLUMN_BITS, COLUMN_BITS + 1):
        pairs = stones & (stones >> shift)
        if pairs & (pairs >> (2 * shift)):
            return True
    return False


@njit(cache=True, inline="always")
def legal_mask(state, out) -> int:
    count = 0
    occupied = state[OCCUPIED]
    for col in range(WIDTH):
        legal = (occupied & _top_bit(col)) == 0
        out[col] = legal
        count += legal
    return count


@njit(cache=True, inline="always")
def is_legal(state, action) -> bool:
    return (state[OCCUPIED] & _top_bit(action)) == 0


@njit(cache=True, inline="always")
def apply_action(state, action) -> None:
    occupied = state[OCCUPIED]
    # The side to move after this move is the opponent: their stones are occupied ^ ours.
    state[STONES] = state[STONES] ^ occupied
    occupied = occupied | (occupied + _bottom_bit(action))
    state[OCCUPIED] = occupied
    state[PLY] += 1
    if has_four(state[STONES] ^ occupied):
        state[STATUS] = LAST_MOVER_WON
    elif state[PLY] == WIDTH * HEIGHT:
        state[STATUS] = DRAW


@njit(cache=True, inline="always")
def encode(state, planes) -> None:
    """Planes: side to move's stones, opponent's stones, all ones (board extent)."""
    own = state[STONES]
    other = state[STONES] ^ state[OCCUPIED]
    for col in range(WIDTH):
        for row in range(HEIGHT):
            bit = col * COLUMN_BITS + row
            r = HEIGHT - 1 - row  # plane row 0 is the top of the board
            planes[0, r, col] = (own >> bit) & 1
            planes[1, r, col] = (other >> bit) & 1
            planes[2, r, col] = 1.0


def _mirror() -> Symmetry:
    cells = np.arange(HEIGHT * WIDTH).reshape(HEIGHT, WIDTH)[:, ::-1].ravel()
    return Symmetry("mirror", cells, np.arange(WIDTH)[::-1].copy())


class ConnectFour(Game):
    @property
    def illegal_reason(self) -> str:
        return "that column is full"

    def landing_cell(self, state: np.ndarray, action: int) -> int:
        height = bin((int(state[OCCUPIED]) >> (action * COLUMN_BITS)) & 0x7F).count("1")
        return (HEIGHT - 1 - height) * WIDTH + action

    def winning_line(self, state: np.ndarray) -> list[int]:
        if state[STATUS] != LAST_MOVER_WON:
            return []
        mover = int(state[STONES]) ^ int(state[OCCUPIED])  # the last mover's stones
        cells: set[int] = set()
        for col in range(WIDTH):
            for row in range(HEIGHT):
                for d_col, d_row in ((1, 0), (0, 1), (1, 1), (1, -1)):
                    line = [(col + k * d_col, row + k * d_row) for k in range(4)]
                    if all(0 <= c < WIDTH and 0 <= r < HEIGHT
                           and (mover >> (c * COLUMN_BITS + r)) & 1 for c, r in line):
                        cells.update((HEIGHT - 1 - r) * WIDTH + c for c, r in line)
        return sorted(cells)

    def format_cell(self, cell: int) -> str:
        return f"column {cell % WIDTH + 1} row {HEIGHT - cell // WIDTH}"

    def render(self, state: np.ndarray, color: bool = False, last: int | None = None,
               line: Sequence[int] = ()) -> str:
        marks = {0: ".", 1: "X", 2: "O"}
        if color:
            marks = {0: "\033[2m.\033[0m", 1: "\033[1;31mX\033[0m", 2: "\033[1;33mO\033[0m"}
        rows = []
        for row in range(HEIGHT - 1, -1, -1):
            top_row = HEIGHT - 1 - row  # cells count rows from the top
            cells = []
            for col in range(WIDTH):
                mark = marks[cell_of_player(state, col * COLUMN_BITS + row)]
                cell = top_row * WIDTH + col
                cells.append(styled(mark, cell == last, cell in line) if color else mark)
            marked = None if color or last is None or last // WIDTH != top_row else last % WIDTH
            rows.append("|" + spaced_row(cells, marked) + "|")
        rows.append("+" + "-" * (2 * WIDTH + 1) + "+")
        rows.append("  " + " ".join(str(c + 1) for c in range(WIDTH)))
        return "\n".join(rows)


def _perfect_player() -> PerfectPlayer:
    from zeroplay.games.connect4_solver import PerfectConnect4

    return PerfectConnect4()


def _reference() -> Reference:
    from zeroplay.games.reference_rules import PlainRules

    # Distinct positions after n plies (OEIS A212693, John Tromp's counts).
    return Reference(positions_by_ply=(1, 7, 49, 238, 1120, 4263, 16422),
                     rules=PlainRules("connect4"))


# Pascal Pons' six test sets (http://blog.gamesolver.org/solving-connect-four/02-test-protocol/),
# which ``eval --positions`` reads from his labels folder.
PONS_SETS = ("Test_L3_R1", "Test_L2_R1", "Test_L2_R2", "Test_L1_R1", "Test_L1_R2", "Test_L1_R3")
# Fresh positions in Pons' six categories, labelled by the project's solver
# (benchmarks/make_certification_positions.py): a folder under zeroplay/data.
CERTIFY_FOLDER = "certify"
# Won and drawn positions with 8-20 stones for playing on against perfect defence (``eval
# --play-out --range playout``), a mistake possible or not, in none of the sets above nor
# the default 300 (benchmarks/make_certification_positions.py --play-out).
PLAY_OUT_FOLDER = "playout"
# The one place these ranges are defined (``zeroplay eval --range``,
# ``benchmarks/connect4_strength.py --range``). What has been seen, in mistake-possible
# positions of Pons' sets: the first 200 of all six (the README's agent figures, by which
# recipes were chosen; the raw figures' first 200 rows lie within them); every later one of
# Begin-Medium, Begin-Hard and Middle-Medium (the search tuning of commit 62ad523, --skip 200
# --positions 400: 302, 315 and 381, all there are); all of Middle-Easy (whole-set figures in
# the README). So only End-Easy and Begin-Easy have Pons positions that nothing has seen, and
# the certification set is made of fresh ones.
POSITION_RANGES = {
    "tune": PositionRange("the first 200 mistake-possible positions of each of Pons' six sets "
                          "(recipes were chosen by them)",
                          {name: (0, 200) for name in PONS_SETS}),
    "certify": PositionRange("the shipped certification set: 200 fresh mistake-possible "
                             "positions in each of Pons' six categories, in none of his sets, "
                             "labelled by the project's solver; no tuning has seen them",
                             {name: (0, None) for name in PONS_SETS}, CERTIFY_FOLDER),
    "unseen-pons": PositionRange("mistake-possible positions 201-400 of End-Easy (Test_L3_R1) "
                                 "and Begin-Easy (Test_L1_R1), the only Pons positions no "
                                 "tuning has seen",
                                 {"Test_L3_R1": (200, 200), "Test_L1_R1": (200, 200)}),
    "playout": PositionRange("the shipped play-out set: 200 won and 200 drawn positions with "
                             "8-20 stones from games steered towards draws, in none of Pons' "
                             "sets, the certification set or the default set, labelled by the "
                             "project's solver",
                             {"playout": (0, None)}, PLAY_OUT_FOLDER,
                             mistake_possible_only=False),
}

CONNECT4 = GAME = ConnectFour(
    name="connect4",
    game_id=GAME_ID,
    num_actions=WIDTH,
    board_shape=(HEIGHT, WIDTH),
    num_planes=NUM_PLANES,
    typical_legal_moves=7.0,
    max_game_length=WIDTH * HEIGHT,
    symmetries=(Symmetry("identity", np.arange(HEIGHT * WIDTH), np.arange(WIDTH)), _mirror()),
    rules=Rules(legal_mask, is_legal, apply_action, encode),
    # The configuration ``zeroplay selfplay --game connect4`` starts from.
    run_defaults=read_run_defaults(Path(__file__).with_suffix(".toml")),
    pg_recipes=Path(__file__).with_suffix(".pg.toml"),
    # 800 simulations and half the leaf value from playouts: docs/results/HISTORY.md, "Mixed
    # leaf evaluation", and docs/RESULTS.md, "The agent's search settings".
    agent_defaults=AgentDefaults(simulations=800, rollout_weight=0.5, opening_moves=2),
    title="Connect Four",
    move_help="a column number 1-7",
    example_moves="4453",
    has_winning_line=True,
    # Pons' test sets: L1 at most 14 stones on the board, L2 15-28, L3 more.
    stage_bounds=(14, 28),
    perfect_player=_perfect_player,
    reference=_reference,
    # Package data (found in a wheel install too); benchmarks/make_connect4_positions.py
    # rebuilds it.
    default_positions="connect4_positions.tsv",
    position_ranges=POSITION_RANGES,
    openspiel_name="connect_four",
)
