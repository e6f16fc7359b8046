"""The Clopper-Pearson interval of a violating share, against scipy's exact binomial test
(an independent implementation: it inverts the binomial tails by root finding)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import binomtest

from motionuq.checks.binomial import clopper_pearson


@pytest.mark.parametrize("n", [1, 7, 200, 2000, 10_000])
def test_interval_matches_the_exact_binomial_test(n: int) -> None:
    for k in sorted({0, 1, 2, n // 100, n // 2, n - 1, n} & set(range(n + 1))):
        low, high = clopper_pearson(k, n)
        exact = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        # Both are beta quantiles, one by closed form, one by root finding: 1e-9 holds
        # the root finder's own tolerance (measured differences <= 1e-12).
        np.testing.assert_allclose([low, high], [exact.low, exact.high], rtol=0, atol=1e-9)


def test_interval_brackets_the_share_and_narrows_with_more_systems() -> None:
    widths = []
    for n in (100, 1000, 10_000):
        low, high = clopper_pearson(n // 100, n)
        assert low < 0.01 < high
        widths.append(high - low)
    assert widths[0] > widths[1] > widths[2]
    assert clopper_pearson(0, 2000)[1] == pytest.approx(1 - 0.025 ** (1 / 2000), rel=1e-12)


def test_bad_counts_are_refused() -> None:
    with pytest.raises(ValueError, match="0 <= k <= n"):
        clopper_pearson(3, 2)
