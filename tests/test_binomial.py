"""The Clopper-Pearson interval of a violating share, against scipy's exact binomial test
(an independent implementation: it inverts the binomial tails by root finding)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import binom, binomtest
from tests_support import UNIT_ROUNDOFF

from motionuq.checks.binomial import clopper_pearson

# scipy's binomtest finds each limit with scipy.optimize.brentq at its default tolerances
# (scipy.stats._binomtest._findp passes none): |x - root| <= xtol + rtol |x|.
BRENTQ = inspect.signature(brentq).parameters
XTOL, RTOL = BRENTQ["xtol"].default, BRENTQ["rtol"].default


def root_bound(root: float, tail: float, slope: float) -> float:
    """How far the two computed limits may lie apart: brentq's stopping rule, plus the
    shift of the root by the rounding of the function it zeroes (binom.sf / cdf - tail,
    4 ulps of the tail's size for the library function plus 1 for the subtraction, over
    the slope |d tail / dp| = n binom.pmf(k - 1 or k; n - 1, p)), plus 4 ulps of the
    closed-form side (beta.ppf, boost's ibeta_inv, relative accuracy a few ulps)."""
    finder = XTOL + RTOL * abs(root)
    function_rounding = 5.0 * UNIT_ROUNDOFF * tail / slope
    quantile = 4.0 * UNIT_ROUNDOFF * abs(root)
    return finder + function_rounding + quantile


@pytest.mark.parametrize("n", [1, 7, 200, 2000, 10_000])
def test_interval_matches_the_exact_binomial_test(n: int) -> None:
    for k in sorted({0, 1, 2, n // 100, n // 2, n - 1, n} & set(range(n + 1))):
        low, high = clopper_pearson(k, n)
        exact = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
        tail = (1.0 - 0.95) / 2.0
        for ours, theirs, slope in (
            (low, exact.low, n * binom.pmf(k - 1, n - 1, exact.low) if k > 0 else np.inf),
            (high, exact.high, n * binom.pmf(k, n - 1, exact.high) if k < n else np.inf),
        ):
            assert abs(ours - theirs) <= root_bound(theirs, tail, slope)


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
