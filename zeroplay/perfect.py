"""Exact minimax for small games (tic-tac-toe): the ``perfect`` agent and test oracle."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from games import Game
from games.base import OCCUPIED, STONES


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
