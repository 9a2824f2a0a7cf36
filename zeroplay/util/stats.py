"""Intervals for rates and scores that stay honest at 0%, 100% and with few samples."""

from __future__ import annotations

import math

Z95 = 1.959963984540054  # the two-sided 95% normal quantile


def wilson_interval(successes: float, trials: float, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval for a rate of ``successes`` in ``trials``.

    Unlike the normal approximation it never has zero width and never leaves [0, 1]; at
    0 or ``trials`` successes one bound is the end of the range itself. ``successes`` may be
    fractional (a match score with draws counted as half a win); that is conservative, since
    draws make the score less variable than a coin. ``trials`` may be fractional too (an
    effective number of independent games where some repeat). It always contains
    ``successes / trials``.
    """
    if trials <= 0:
        raise ValueError("an interval needs at least one trial")
    p = successes / trials
    z2 = z * z
    denominator = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z2 / (4 * trials * trials)) / denominator
    low, high = max(0.0, centre - half), min(1.0, centre + half)
    # Rounding can put the bound a hair inside p at the ends of the range.
    return (0.0 if p == 0.0 else min(low, p)), (1.0 if p == 1.0 else max(high, p))


def mcnemar_exact(only_first: int, only_second: int) -> float:
    """McNemar's exact test for paired outcomes: the two-sided p-value that two measures
    (two networks on the same positions) err equally often, given the pairs where only the
    first erred and those where only the second did (the pairs where both or neither erred
    say nothing about the difference). Twice the binomial tail of the smaller count at
    p = 1/2, at most 1; 1 when no pair differs."""
    if only_first < 0 or only_second < 0:
        raise ValueError("counts of pairs cannot be negative")
    trials = only_first + only_second
    if trials == 0:
        return 1.0
    smaller = min(only_first, only_second)
    tail = sum(math.comb(trials, k) for k in range(smaller + 1)) / 2**trials
    return min(1.0, 2.0 * tail)
