"""An evaluation cache: network outputs (priors, value) keyed by a 64-bit hash of the
position, shared by every tree of a batch and across moves.

It wraps an evaluator and is valid while that evaluator's network does not change (self-play
builds a fresh one with each new network). Mirror-image positions share an entry where
``symmetric`` is set: the game's symmetries are exact symmetries of its rules, so the cached
output of a position's canonical image, mapped back, is as good an evaluation of it as its
own (not the same numbers: networks are not equivariant; off, the search's results are
exactly those without the cache).

The table is direct-mapped with bounded memory: each hash has one slot, a newer entry
replaces an older one, and the full key is stored so that a slot never answers for another
position.
"""

from __future__ import annotations

import numpy as np

from zeroplay.games import Game

_MULTIPLIER = np.uint64(0x9E3779B97F4A7C15)  # odd: multiplication permutes the 64-bit words
_EMPTY = np.uint64(0)


def position_keys(planes: np.ndarray) -> np.ndarray:
    """A 64-bit hash of each position's input planes ``(n, ...)`` (never 0).

    Binary planes (every game's here) are packed to bits first, so a Connect Four position is
    two 64-bit words to mix; other planes are hashed by their bytes.
    """
    flat = planes.reshape(len(planes), int(np.prod(planes.shape[1:])))
    if np.all((flat == 0) | (flat == 1)):
        data = np.packbits(flat.astype(np.bool_), axis=1)
    else:
        data = np.ascontiguousarray(flat, dtype=np.float32).view(np.uint8)
    pad = -data.shape[1] % 8
    if pad:
        data = np.concatenate([data, np.zeros((len(data), pad), np.uint8)], axis=1)
    words = np.ascontiguousarray(data).view(np.uint64)
    keys = np.full(len(planes), np.uint64(0x2545F4914F6CDD1D), dtype=np.uint64)
    with np.errstate(over="ignore"):
        for column in range(words.shape[1]):
            keys = (keys ^ words[:, column]) * _MULTIPLIER
            keys ^= keys >> np.uint64(29)
    return np.where(keys == _EMPTY, np.uint64(1), keys)


class CachedEvaluator:
    """``evaluator`` with a cache of ``entries`` slots in front of it."""

    compiled_kind = None
    needs_planes = True

    def __init__(self, evaluator, game: Game, entries: int, symmetric: bool = True):
        if entries < 1:
            raise ValueError("a cache needs at least one entry")
        self.inner = evaluator
        self.game = game
        self.symmetries = game.symmetries if symmetric else game.symmetries[:1]
        # A symmetry's inverse on actions: the policy of an image, mapped back.
        self._back = [np.argsort(s.action_source) for s in self.symmetries]
        self.keys = np.zeros(entries, dtype=np.uint64)
        self.priors = np.zeros((entries, game.num_actions), dtype=np.float32)
        self.values = np.zeros(entries, dtype=np.float32)
        self.lookups = 0
        self.hits = 0

    @property
    def seconds(self) -> float:
        return getattr(self.inner, "seconds", 0.0)

    @property
    def hit_rate(self) -> float:
        return self.hits / self.lookups if self.lookups else 0.0

    def policy_value(self, game: Game, state: np.ndarray) -> tuple[np.ndarray, float]:
        return self.inner.policy_value(game, state)

    def _canonical(self, planes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each position's key under its canonical symmetry (the smallest key of its images),
        and the index of that symmetry."""
        keys = np.stack([position_keys(self.game.transform_planes(planes, s))
                         for s in self.symmetries])
        which = np.argmin(keys, axis=0)
        return keys[which, np.arange(len(planes))], which

    def evaluate(self, game, planes, legal, states):
        keys, which = self._canonical(planes)
        slots = (keys % np.uint64(len(self.keys))).astype(np.int64)
        hit = self.keys[slots] == keys
        priors = np.empty((len(planes), game.num_actions), dtype=np.float32)
        values = np.empty(len(planes), dtype=np.float32)
        for index in range(len(self.symmetries)):
            rows = hit & (which == index)
            priors[rows] = self.priors[slots[rows]][:, self._back[index]]
        values[hit] = self.values[slots[hit]]
        miss = ~hit
        if miss.any():
            new_priors, new_values = self.inner.evaluate(game, planes[miss], legal[miss],
                                                         states[miss])
            priors[miss], values[miss] = new_priors, new_values
            # Store in the canonical frame: the image's policy is the policy transformed.
            for index, symmetry in enumerate(self.symmetries):
                rows = miss & (which == index)
                self.priors[slots[rows]] = game.transform_policy(priors[rows], symmetry)
            self.keys[slots[miss]] = keys[miss]
            self.values[slots[miss]] = values[miss]
        self.lookups += len(planes)
        self.hits += int(hit.sum())
        return priors, values
