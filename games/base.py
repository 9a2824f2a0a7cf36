"""The game interface every algorithm in zeroplay uses.

A game state is a small ``int64`` array of ``STATE_SIZE`` fields with one layout for every
game, so compiled code (search, playouts, self-play) can store and copy states without knowing
the game:

* ``STONES``: bitboard of the side to move's stones
* ``OCCUPIED``: bitboard of every stone on the board
* ``PLY``: moves played so far (player 1 moves when it is even)
* ``STATUS``: ``ONGOING``, ``LAST_MOVER_WON``, ``TO_MOVE_WON`` or ``DRAW`` (a game that ends
  on a pass or by counting, like Othello, can be won by the side that would move next)

The hot rule functions live in compiled form in each game's module (``Rules``) and are
reached from compiled code through ``zeroplay.games.dispatch`` (integer dispatch keeps numba's cache
working). ``Game`` below is the Python-side description: shapes, symmetries, notation,
rendering, and the defaults that training and agents start from. A game is one module that
defines both; ``games/registry.py`` lists the modules.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

STATE_SIZE = 4
STONES, OCCUPIED, PLY, STATUS = 0, 1, 2, 3
ONGOING, LAST_MOVER_WON, DRAW, TO_MOVE_WON = 0, 1, 2, 3


@njit(cache=True, inline="always")
def last_mover_result(status: int) -> int:
    """A finished game's result for the player who made the last move: 1, 0 or -1."""
    if status == LAST_MOVER_WON:
        return 1
    if status == TO_MOVE_WON:
        return -1
    return 0


class IllegalMoveError(ValueError):
    """A move or move sequence that the rules do not allow (or cannot parse)."""

    def __init__(self, message: str, index: int | None = None, move: str | None = None):
        super().__init__(message)
        self.index = index
        self.move = move


@dataclass(frozen=True)
class Symmetry:
    """A board symmetry as index permutations.

    ``cell_source[i]`` is the flat board cell whose content lands on cell ``i``;
    ``action_source[a]`` likewise for policy entries.
    """

    name: str
    cell_source: np.ndarray
    action_source: np.ndarray


@dataclass(frozen=True)
class Rules:
    """A game's compiled rule functions (``@njit(cache=True, inline="always")``), callable
    from Python as well as from the compiled dispatch."""

    legal_mask: Callable  # (state, out bool[num_actions]) -> number of legal moves
    is_legal: Callable  # (state, action) -> bool
    apply_action: Callable  # (state, action) -> None, in place
    encode: Callable  # (state, planes float32[num_planes, rows, cols]) -> None


@dataclass(frozen=True)
class AgentDefaults:
    """How agents play the game unless told otherwise."""

    simulations: int = 200  # a checkpoint agent's simulations a move
    rollout_weight: float = 0.0  # share of random playouts in a checkpoint agent's values
    opening_moves: int = 0  # random moves that open each pair of arena games


@dataclass(frozen=True)
class Game:
    """Static description of a game plus thin Python wrappers around its compiled rules."""

    name: str
    game_id: int
    num_actions: int
    board_shape: tuple[int, int]
    num_planes: int
    max_game_length: int
    typical_legal_moves: float  # sets the default Dirichlet alpha (10 / this)
    symmetries: tuple[Symmetry, ...] = field(repr=False)
    rules: Rules = field(repr=False)
    # The run configuration a ``zeroplay selfplay`` starts from, as TOML-shaped data
    # (sections and keys of ``zeroplay.learn.config.RunConfig``; the rest keep its defaults).
    run_defaults: Mapping[str, Any] = field(repr=False, default_factory=dict)
    agent_defaults: AgentDefaults = field(repr=False, default_factory=AgentDefaults)

    # ---- state -------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        return np.zeros(STATE_SIZE, dtype=np.int64)

    def to_move(self, state: np.ndarray) -> int:
        """1 or 2: player 1 moves first."""
        return 1 if state[PLY] % 2 == 0 else 2

    def is_terminal(self, state: np.ndarray) -> bool:
        return bool(state[STATUS] != ONGOING)

    def winner(self, state: np.ndarray) -> int | None:
        """1 or 2 for a win, 0 for a draw, None while the game goes on."""
        if state[STATUS] == ONGOING:
            return None
        if state[STATUS] == DRAW:
            return 0
        last_mover = 1 if state[PLY] % 2 == 1 else 2
        return last_mover if state[STATUS] == LAST_MOVER_WON else 3 - last_mover

    def terminal_value(self, state: np.ndarray) -> float:
        """Result of a finished game from the view of the side to move (-1, 0 or 1)."""
        return float(-last_mover_result(int(state[STATUS])))

    def legal_mask(self, state: np.ndarray) -> np.ndarray:
        mask = np.zeros(self.num_actions, dtype=np.bool_)
        if state[STATUS] == ONGOING:  # a finished game has no legal moves
            self.rules.legal_mask(state, mask)
        return mask

    def legal_actions(self, state: np.ndarray) -> list[int]:
        return [int(a) for a in np.flatnonzero(self.legal_mask(state))]

    def apply(self, state: np.ndarray, action: int) -> np.ndarray:
        """A new state with ``action`` played; the caller's state is left unchanged."""
        if state[STATUS] != ONGOING:
            raise IllegalMoveError("the game is already over")
        if not 0 <= action < self.num_actions or not self.rules.is_legal(state, action):
            raise IllegalMoveError(f"illegal move {self.format_move(action)}")
        child = state.copy()
        self.rules.apply_action(child, action)
        return child

    def encode(self, state: np.ndarray) -> np.ndarray:
        """Network input planes ``(num_planes, rows, cols)`` from the side to move's view."""
        planes = np.zeros((self.num_planes, *self.board_shape), dtype=np.float32)
        self.rules.encode(state, planes)
        return planes

    # ---- symmetries ---------------------------------------------------------------------
    def transform_planes(self, planes: np.ndarray, symmetry: Symmetry) -> np.ndarray:
        """Apply ``symmetry`` to planes shaped ``(..., num_planes, rows, cols)``."""
        flat = planes.reshape(*planes.shape[:-2], -1)
        return flat[..., symmetry.cell_source].reshape(planes.shape)

    def transform_policy(self, policy: np.ndarray, symmetry: Symmetry) -> np.ndarray:
        """Apply ``symmetry`` to per-action values shaped ``(..., num_actions)``."""
        return policy[..., symmetry.action_source]

    # ---- notation -----------------------------------------------------------------------
    def format_move(self, action: int) -> str:
        return str(action + 1)

    def parse_move(self, text: str) -> int:
        """Parse one move in the notation (``1``..``num_actions``); does not check legality."""
        text = text.strip()
        if not (text.isascii() and text.isdigit()) or not 1 <= int(text) <= self.num_actions:
            raise IllegalMoveError(
                f"{text!r} is not a move: expected a number from 1 to {self.num_actions}", move=text
            )
        return int(text) - 1

    def play_sequence(self, moves: str) -> tuple[np.ndarray, list[int]]:
        """The state after a move sequence such as ``4453``, and its actions.

        Raises ``IllegalMoveError`` naming the first offending move and its (0-based) index.
        """
        if self.num_actions > 9:
            raise NotImplementedError("single-character notation needs at most 9 actions")
        moves = moves.strip()
        highest = str(self.num_actions)
        state = self.initial_state()
        actions: list[int] = []
        for index, char in enumerate(moves):
            if not "1" <= char <= highest:
                raise IllegalMoveError(
                    f"move {index + 1} ({char!r}): not a move, expected 1-{highest}",
                    index, char)
            action = ord(char) - ord("1")
            if state[STATUS] != ONGOING or not self.rules.is_legal(state, action):
                reason = ("the game is already over" if state[STATUS] != ONGOING
                          else self.illegal_reason)
                raise IllegalMoveError(f"move {index + 1} ({char!r}): {reason}", index, char)
            self.rules.apply_action(state, action)
            actions.append(action)
        return state, actions

    def format_sequence(self, actions: list[int]) -> str:
        return "".join(self.format_move(a) for a in actions)

    @property
    def illegal_reason(self) -> str:
        return "illegal move"

    # ---- display ------------------------------------------------------------------------
    def landing_cell(self, state: np.ndarray, action: int) -> int:
        """The board cell (``row * cols + col``, row 0 at the top, as in the planes) that
        ``action`` fills when played at ``state``."""
        raise NotImplementedError

    def winning_line(self, state: np.ndarray) -> list[int]:
        """The cells of the line that ended the game (the last mover's), or [] if none."""
        raise NotImplementedError

    def format_cell(self, cell: int) -> str:
        """A cell (``landing_cell``'s numbering) in words a player reads."""
        return str(cell + 1)

    def render(self, state: np.ndarray, color: bool = False, last: int | None = None,
               line: Sequence[int] = ()) -> str:  # pragma: no cover
        """The board as text: ``last`` (a cell) marked, the cells of ``line`` highlighted."""
        raise NotImplementedError


# Terminal styles for the boards: the last move underlined, a winning line reversed.
STYLE_LAST = "\033[4m"
STYLE_LINE = "\033[7m"
STYLE_RESET = "\033[0m"


def styled(mark: str, is_last: bool, in_line: bool) -> str:
    """A cell's mark in colour mode: the last move underlined, a winning line reversed."""
    if in_line:
        return f"{STYLE_LINE}{mark}{STYLE_RESET}"
    if is_last:
        return f"{STYLE_LAST}{mark}{STYLE_RESET}"
    return mark


def spaced_row(marks: list[str], last: int | None) -> str:
    """Marks with a space either side of each; the last move's mark in brackets, which take
    the places of the spaces beside it so the board keeps its width."""
    gaps = [" "] * (len(marks) + 1)
    if last is not None:
        gaps[last], gaps[last + 1] = "[", "]"
    return "".join(gap + mark for gap, mark in zip(gaps, marks, strict=False)) + gaps[-1]


def cell_of_player(state: np.ndarray, bit: int) -> int:
    """0 empty, 1 or 2: the player whose stone sits on bitboard bit ``bit``."""
    if not (int(state[OCCUPIED]) >> bit) & 1:
        return 0
    to_move = 1 if state[PLY] % 2 == 0 else 2
    is_to_move = (int(state[STONES]) >> bit) & 1
    return to_move if is_to_move else 3 - to_move
