"""Evaluators: the narrow boundary between the search and whatever judges positions.

An evaluator takes a batch of leaves (input planes, legal masks, raw states) and returns
priors ``(n, actions)`` and values ``(n,)`` from each leaf's side to move's view. The search
calls it once per batch. Evaluators that are compiled themselves (``compiled_kind`` set) let
the search run its whole loop in compiled code.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from games import Game
from zeroplay import search


class Evaluator(Protocol):
    compiled_kind: int | None
    needs_planes: bool

    def evaluate(
        self, game: Game, planes: np.ndarray, legal: np.ndarray, states: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...


class UniformEvaluator:
    """Uniform priors over the legal moves, value 0: measures the tree alone."""

    compiled_kind = search.UNIFORM
    needs_planes = False

    def evaluate(self, game, planes, legal, states):
        priors = legal / legal.sum(axis=1, keepdims=True)
        return priors.astype(np.float32), np.zeros(len(legal), dtype=np.float32)


class RolloutEvaluator:
    """Uniform priors; value = result of one random playout from the leaf (compiled)."""

    compiled_kind = search.ROLLOUT
    needs_planes = False

    def __init__(self, seed: int = 0):
        self.rng = np.array([seed], dtype=np.uint64)

    def evaluate(self, game, planes, legal, states):
        from zeroplay.rollout import playout

        priors = (legal / legal.sum(axis=1, keepdims=True)).astype(np.float32)
        values = np.array(
            [playout(game.game_id, game.num_actions, s, self.rng, 0) for s in states],
            dtype=np.float32,
        )
        return priors, values
