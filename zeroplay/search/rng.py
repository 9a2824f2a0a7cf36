"""A tiny counter-based random generator for compiled code (splitmix64).

Every search tree owns one ``uint64`` slot in an array, so batched trees draw independent,
reproducible streams: B trees searched together give the same results as B searched apart.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


def make_seeds(seed: int, count: int) -> np.ndarray:
    """``count`` generator states derived from one integer seed."""
    return np.random.SeedSequence(seed).generate_state(count, dtype=np.uint64)


@njit(cache=True, inline="always")
def next_u64(rng, slot):
    z = rng[slot] + _GOLDEN
    rng[slot] = z
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def uniform(rng, slot) -> float:
    """A float in [0, 1)."""
    return float(next_u64(rng, slot) >> np.uint64(11)) * _TO_UNIT


@njit(cache=True, inline="always")
def below(rng, slot, n) -> int:
    """An integer in [0, n)."""
    return int((next_u64(rng, slot) >> np.uint64(11)) % np.uint64(n))


@njit(cache=True)
def normal(rng, slot) -> float:
    # Box-Muller; 1 - u keeps the log argument in (0, 1].
    u = 1.0 - uniform(rng, slot)
    v = uniform(rng, slot)
    return math.sqrt(-2.0 * math.log(u)) * math.cos(2.0 * math.pi * v)


@njit(cache=True)
def gamma(rng, slot, shape) -> float:
    """Gamma(shape, 1) by Marsaglia and Tsang; shapes below 1 use the boost u**(1/shape)."""
    boost = 1.0
    if shape < 1.0:
        boost = (1.0 - uniform(rng, slot)) ** (1.0 / shape)
        shape += 1.0
    d = shape - 1.0 / 3.0
    c = 1.0 / math.sqrt(9.0 * d)
    while True:
        x = normal(rng, slot)
        v = 1.0 + c * x
        if v <= 0.0:
            continue
        v = v * v * v
        u = 1.0 - uniform(rng, slot)
        if math.log(u) < 0.5 * x * x + d - d * v + d * math.log(v):
            return d * v * boost


@njit(cache=True)
def dirichlet(rng, slot, alpha, out) -> None:
    """Fill ``out`` with a symmetric Dirichlet(alpha) sample."""
    total = 0.0
    for i in range(out.shape[0]):
        out[i] = gamma(rng, slot, alpha)
        total += out[i]
    if total <= 0.0:  # every draw underflowed (tiny alpha): fall back to one-hot
        out[:] = 0.0
        out[below(rng, slot, out.shape[0])] = 1.0
        return
    for i in range(out.shape[0]):
        out[i] /= total
