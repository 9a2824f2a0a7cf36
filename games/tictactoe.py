"""Tic-tac-toe. Cell ``row * 3 + col`` (row 0 at the top) is bit ``row * 3 + col``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numba import njit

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
    Reference,
    Rules,
    Symmetry,
    cell_of_player,
    read_run_defaults,
    styled,
)

GAME_ID = 0
SIZE = 3
NUM_CELLS = SIZE * SIZE
NUM_PLANES = 3
FULL_BOARD = (1 << NUM_CELLS) - 1
LINES = np.array(
    [0b000000111, 0b000111000, 0b111000000,  # rows
     0b001001001, 0b010010010, 0b100100100,  # columns
     0b100010001, 0b001010100],  # diagonals
    dtype=np.int64,
)  # fmt: skip


@njit(cache=True, inline="always")
def has_three(stones: int) -> bool:
    for line in LINES:
        if stones & line == line:
            return True
    return False


@njit(cache=True, inline="always")
def legal_mask(state, out) -> int:
    count = 0
    occupied = state[OCCUPIED]
    for cell in range(NUM_CELLS):
        legal = ((occupied >> cell) & 1) == 0
        out[cell] = legal
        count += legal
    return count


@njit(cache=True, inline="always")
def is_legal(state, action) -> bool:
    return ((state[OCCUPIED] >> action) & 1) == 0


@njit(cache=True, inline="always")
def apply_action(state, action) -> None:
    occupied = state[OCCUPIED]
    state[STONES] = state[STONES] ^ occupied  # the opponent is now to move
    occupied = occupied | (1 << action)
    state[OCCUPIED] = occupied
    state[PLY] += 1
    if has_three(state[STONES] ^ occupied):
        state[STATUS] = LAST_MOVER_WON
    elif occupied == FULL_BOARD:
        state[STATUS] = DRAW


@njit(cache=True, inline="always")
def encode(state, planes) -> None:
    """Planes: side to move's stones, opponent's stones, all ones."""
    own = state[STONES]
    other = state[STONES] ^ state[OCCUPIED]
    for cell in range(NUM_CELLS):
        planes[0, cell // SIZE, cell % SIZE] = (own >> cell) & 1
        planes[1, cell // SIZE, cell % SIZE] = (other >> cell) & 1
        planes[2, cell // SIZE, cell % SIZE] = 1.0


def _symmetries() -> tuple[Symmetry, ...]:
    board = np.arange(NUM_CELLS).reshape(SIZE, SIZE)
    result = []
    for flip in (False, True):
        for turns in range(4):
            image = np.rot90(board.T if flip else board, turns)
            source = image.ravel().copy()
            name = f"{'transpose+' if flip else ''}rot{90 * turns}"
            result.append(Symmetry(name, source, source))  # actions are cells
    return tuple(result)


class TicTacToe(Game):
    @property
    def illegal_reason(self) -> str:
        return "that cell is taken"

    def landing_cell(self, state: np.ndarray, action: int) -> int:
        return action

    def winning_line(self, state: np.ndarray) -> list[int]:
        if state[STATUS] != LAST_MOVER_WON:
            return []
        mover = int(state[STONES]) ^ int(state[OCCUPIED])
        return sorted({cell for line in LINES if mover & int(line) == int(line)
                       for cell in range(NUM_CELLS) if (int(line) >> cell) & 1})

    def render(self, state: np.ndarray, color: bool = False, last: int | None = None,
               line: Sequence[int] = ()) -> str:
        marks = {1: "X", 2: "O"}
        if color:
            marks = {1: "\033[1;31mX\033[0m", 2: "\033[1;33mO\033[0m"}
        rows = []
        for row in range(SIZE):
            cells = []
            for col in range(SIZE):
                cell = row * SIZE + col
                owner = cell_of_player(state, cell)
                mark = marks[owner] if owner else str(cell + 1)
                if color:
                    cells.append(f" {styled(mark, cell == last, cell in line)} ")
                else:
                    cells.append(f"[{mark}]" if cell == last else f" {mark} ")
            rows.append("|".join(cells))
        return "\n---+---+---\n".join(rows)


def _perfect_player() -> PerfectPlayer:
    from zeroplay.games.minimax import Solver

    return Solver(TICTACTOE)


def _reference() -> Reference:
    from zeroplay.games.reference_rules import PlainRules

    # The known counts: distinct positions after n moves (5,478 in all, finished ones
    # included) and 255,168 distinct games.
    return Reference(positions_by_ply=(1, 9, 72, 252, 756, 1260, 1520, 1140, 390, 78),
                     games=255_168, positions=5_478, rules=PlainRules("tictactoe"))


TICTACTOE = GAME = TicTacToe(
    name="tictactoe",
    game_id=GAME_ID,
    num_actions=NUM_CELLS,
    board_shape=(SIZE, SIZE),
    num_planes=NUM_PLANES,
    typical_legal_moves=5.0,
    max_game_length=NUM_CELLS,
    symmetries=_symmetries(),
    rules=Rules(legal_mask, is_legal, apply_action, encode),
    # The configuration ``zeroplay selfplay --game tictactoe`` starts from; it reaches
    # perfect play in about 2 minutes on a 2-core CPU.
    run_defaults=read_run_defaults(Path(__file__).with_suffix(".toml")),
    pg_recipes=Path(__file__).with_suffix(".pg.toml"),
    agent_defaults=AgentDefaults(simulations=200, rollout_weight=0.0, opening_moves=0),
    title="tic-tac-toe",
    move_help="a cell number 1-9 (rows from the top, left to right)",
    example_moves="519",
    has_winning_line=True,
    stage_bounds=(2, 5),  # its 9 plies in three
    perfect_player=_perfect_player,
    reference=_reference,
    openspiel_name="tic_tac_toe",
)
