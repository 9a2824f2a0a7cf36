"""McNemar's exact test against values worked by hand and one published with a run."""

from __future__ import annotations

import pytest

from zeroplay.util.stats import mcnemar_exact


def test_mcnemar_exact_matches_hand_worked_values():
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)  # all five pairs one way: 2 x 0.5^5
    assert mcnemar_exact(5, 0) == mcnemar_exact(0, 5)  # symmetric
    assert mcnemar_exact(1, 3) == pytest.approx(2 * (1 + 4) / 16)
    assert mcnemar_exact(4, 4) == 1.0 and mcnemar_exact(0, 0) == 1.0
    # The play-out pairs of docs/RESULTS.md (24 lost at 800 simulations only, 9 at 1,600
    # only), whose p = 0.014 was worked out before this function existed.
    assert mcnemar_exact(24, 9) == pytest.approx(0.0135, abs=5e-4)


def test_mcnemar_exact_refuses_negative_counts():
    with pytest.raises(ValueError):
        mcnemar_exact(-1, 3)
