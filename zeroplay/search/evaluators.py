"""Evaluators: the narrow boundary between the search and whatever judges positions.

An evaluator takes a batch of leaves (input planes, legal masks, raw states) and returns
priors ``(n, actions)`` and values ``(n,)`` from each leaf's side to move's view. The search
calls it once per batch. Evaluators that are compiled themselves (``compiled_kind`` set) let
the search run its whole loop in compiled code.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from zeroplay.games import Game
from zeroplay.search import loop


class Evaluator(Protocol):
    compiled_kind: int | None
    needs_planes: bool

    def evaluate(
        self, game: Game, planes: np.ndarray, legal: np.ndarray, states: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]: ...


class UniformEvaluator:
    """Uniform priors over the legal moves, value 0: measures the tree alone."""

    compiled_kind = loop.UNIFORM
    needs_planes = False

    def evaluate(self, game, planes, legal, states):
        priors = legal / legal.sum(axis=1, keepdims=True)
        return priors.astype(np.float32), np.zeros(len(legal), dtype=np.float32)


class RolloutEvaluator:
    """Uniform priors; value = result of one random playout from the leaf (compiled)."""

    compiled_kind = loop.ROLLOUT
    needs_planes = False

    def __init__(self, seed: int = 0):
        self.rng = np.array([seed], dtype=np.uint64)

    def evaluate(self, game, planes, legal, states):
        from zeroplay.search.rollout import mean_playouts

        priors = (legal / legal.sum(axis=1, keepdims=True)).astype(np.float32)
        values = mean_playouts(game.game_id, game.num_actions, np.ascontiguousarray(states),
                               self.rng, 1)
        return priors, values


class MixedEvaluator:
    """A network's priors; value = (1 - w) x the network's value + w x the mean of a few
    random playouts from the leaf (AlphaGo's mixed leaf evaluation).

    Playouts see short tactics the network can misjudge, and cost little next to a forward
    pass: 4 Connect Four playouts took 1.9 microseconds a leaf here, the shipped network's
    evaluation 38 (bfloat16) or 103-111 (float32) microseconds a leaf at batch 128.
    """

    compiled_kind = None
    needs_planes = True

    def __init__(self, network, rollout_weight: float, rollouts: int = 4, seed: int = 0):
        self.network = network
        self.rollout_weight = float(rollout_weight)
        self.rollouts = int(rollouts)
        self.rng = np.array([np.uint64(seed) ^ np.uint64(0x5EED)], dtype=np.uint64)

    @property
    def seconds(self) -> float:
        return self.network.seconds

    def evaluate(self, game, planes, legal, states):
        from zeroplay.search.rollout import mean_playouts

        priors, values = self.network.evaluate(game, planes, legal, states)
        rollout = mean_playouts(game.game_id, game.num_actions, np.ascontiguousarray(states),
                                self.rng, self.rollouts)
        w = self.rollout_weight
        return priors, ((1.0 - w) * values + w * rollout).astype(np.float32)

    def policy_value(self, game: Game, state: np.ndarray) -> tuple[np.ndarray, float]:
        """The raw network's policy and value (no playouts): what ``analyze`` reports."""
        return self.network.policy_value(game, state)
