"""Exact minimax for small games (tic-tac-toe): the ``perfect`` agent and test oracle."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from zeroplay.games import Game
from zeroplay.games.base import OCCUPIED, ONGOING, PLY, STATUS, STONES


class Solver:
    """Game-theoretic values (1 win, 0 draw, -1 loss for the side to move), memoised."""

    def __init__(self, game: Game):
        self.game = game
        self._value = lru_cache(maxsize=None)(self._solve)

    def _solve(self, stones: int, occupied: int, ply: int, status: int) -> int:
        state = np.array([stones, occupied, ply, status], dtype=np.int64)
        if self.game.is_terminal(state):
            return int(self.game.terminal_value(state))
        return max(-self.value(self.game.apply(state, a)) for a in self.game.legal_actions(state))

    def value(self, state: np.ndarray) -> int:
        return self._value(int(state[STONES]), int(state[OCCUPIED]), int(state[2]), int(state[3]))

    def action_values(self, state: np.ndarray) -> dict[int, int]:
        """Value for the side to move of each legal move."""
        return {a: -self.value(self.game.apply(state, a)) for a in self.game.legal_actions(state)}

    def optimal_actions(self, state: np.ndarray) -> list[int]:
        values = self.action_values(state)
        best = max(values.values())
        return [a for a, v in values.items() if v == best]


SMALL_GAMES = ("tictactoe",)  # solve_all enumerates these exhaustively


@dataclass(frozen=True)
class SolvedPosition:
    """A reachable non-terminal position with the exact value of each legal move."""

    moves: str  # one move sequence that reaches it, in the game's notation
    state: np.ndarray
    legal: np.ndarray  # bool per action
    action_values: np.ndarray  # int8 per action: 1 win, 0 draw, -1 loss; -2 where illegal


def solve_all(game: Game) -> tuple[SolvedPosition, ...]:
    """Every reachable non-terminal position of a small game, solved by exact minimax, in
    order of ply (then by board). Computed once per game and process (tic-tac-toe: 4,520
    positions, about 0.4 s); later calls return the same tuple. ``ValueError`` for a game
    too large to enumerate (Connect Four)."""
    if game.name not in SMALL_GAMES:
        raise ValueError(f"{game.name} is too large to solve exhaustively")
    return _solve_all(game.name)


@cache
def _solve_all(name: str) -> tuple[SolvedPosition, ...]:
    from zeroplay.games import dispatch, get_game

    game = get_game(name)
    values: dict[tuple[int, int], int] = {}
    solved: list[SolvedPosition] = []

    def solve(state: np.ndarray, moves: str) -> int:
        key = (int(state[STONES]), int(state[OCCUPIED]))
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
                action_values[action] = -solve(child, moves + game.format_move(int(action)))
            value = int(action_values.max())
            solved.append(SolvedPosition(moves, state, legal, action_values))
        values[key] = value
        return value

    solve(game.initial_state(), "")
    solved.sort(key=lambda p: (int(p.state[PLY]), int(p.state[OCCUPIED]), int(p.state[STONES])))
    return tuple(solved)
