"""Exact minimax for games small enough to solve whole (tic-tac-toe): a ``PerfectPlayer``
(``zeroplay.games.base``) that a game hands out from ``Game.perfect_player``."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from zeroplay.games.base import Game


class Solver:
    """Game-theoretic values (1 win, 0 draw, -1 loss for the side to move), memoised by
    state; the perfect player of a small game (answers every position at once)."""

    exhaustive = True

    def __init__(self, game: Game):
        self.game = game
        self._value = lru_cache(maxsize=None)(self._solve)

    def _solve(self, *fields: int) -> int:
        state = np.array(fields, dtype=np.int64)
        if self.game.is_terminal(state):
            return int(self.game.terminal_value(state))
        return max(-self.value(self.game.apply(state, a)) for a in self.game.legal_actions(state))

    def value(self, state: np.ndarray) -> int:
        return self._value(*(int(v) for v in state))

    def action_values(self, state: np.ndarray) -> dict[int, int]:
        """Value for the side to move of each legal move."""
        return {a: -self.value(self.game.apply(state, a)) for a in self.game.legal_actions(state)}

    def optimal_actions(self, state: np.ndarray) -> list[int]:
        values = self.action_values(state)
        best = max(values.values())
        return [a for a, v in values.items() if v == best]

    def move_scores(self, state: np.ndarray, seconds: float = 0.0) -> np.ndarray:
        """Each legal move's value (1, 0, -1) for the side to move; 0 elsewhere."""
        scores = np.zeros(self.game.num_actions, dtype=np.int64)
        for action, value in self.action_values(state).items():
            scores[action] = value
        return scores

    def describe_score(self, state: np.ndarray, score: int) -> str:
        return "a draw" if score == 0 else ("a win" if score > 0 else "a loss")
