"""Every position of a small game solved: eval's default position set where the game's
perfect player is exhaustive, and a test oracle. (``Solver``, exact minimax, lives with the
games: ``zeroplay.games.minimax``.)"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from zeroplay.games import Game
from zeroplay.games.base import OCCUPIED, ONGOING, PLY, STATUS, STONES
from zeroplay.games.minimax import Solver

__all__ = ["SolvedPosition", "Solver", "is_exhaustive", "solve_all"]


@dataclass(frozen=True)
class SolvedPosition:
    """A reachable non-terminal position with the exact value of each legal move."""

    moves: str  # one move sequence that reaches it, in the game's notation
    state: np.ndarray
    legal: np.ndarray  # bool per action
    action_values: np.ndarray  # int8 per action: 1 win, 0 draw, -1 loss; -2 where illegal


def is_exhaustive(game: Game) -> bool:
    """Whether the game's perfect player answers every position at once, so that
    ``solve_all`` can enumerate the game."""
    return game.perfect_player is not None and game.perfect_player().exhaustive


def solve_all(game: Game) -> tuple[SolvedPosition, ...]:
    """Every reachable non-terminal position of a small game, solved by exact minimax, in
    order of ply (then by board). Computed once per game and process (tic-tac-toe: 4,520
    positions, about 0.4 s); later calls return the same tuple. ``ValueError`` for a game
    too large to enumerate (one whose perfect player is not exhaustive, or that has none)."""
    if not is_exhaustive(game):
        raise ValueError(f"{game.name} is too large to solve exhaustively")
    return _solve_all(game.name)


@cache
def _solve_all(name: str) -> tuple[SolvedPosition, ...]:
    from zeroplay.games import dispatch, get_game

    game = get_game(name)
    values: dict[tuple[int, ...], int] = {}
    solved: list[SolvedPosition] = []

    def solve(state: np.ndarray, moves: list[int]) -> int:
        key = tuple(int(v) for v in state)  # the whole state: a pass changes only the ply
        value = values.get(key)
        if value is not None:
            return value
        if state[STATUS] != ONGOING:
            value = int(game.terminal_value(state))
        else:
            legal = np.zeros(game.num_actions, dtype=np.bool_)
            dispatch.legal_mask(game.game_id, state, legal)
            action_values = np.full(game.num_actions, -2, dtype=np.int8)
            for action in np.flatnonzero(legal):
                child = state.copy()
                dispatch.apply_action(game.game_id, child, action)
                action_values[action] = -solve(child, [*moves, int(action)])
            value = int(action_values.max())
            solved.append(SolvedPosition(game.format_sequence(moves), state, legal,
                                         action_values))
        values[key] = value
        return value

    solve(game.initial_state(), [])
    solved.sort(key=lambda p: (int(p.state[PLY]), int(p.state[OCCUPIED]), int(p.state[STONES])))
    return tuple(solved)
