"""Exact (Clopper-Pearson) confidence intervals of a share estimated from random systems.

k of n independent systems break a constraint; the interval [low, high] covers the true
share with probability at least `confidence` whatever it is (the beta-quantile form of
the binomial tail inversion): low = Beta^-1((1 - c) / 2; k, n - k + 1) (0 when k = 0),
high = Beta^-1((1 + c) / 2; k + 1, n - k) (1 when k = n).
"""

from __future__ import annotations

from scipy.stats import beta

CONFIDENCE = 0.95


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The two-sided interval (low, high) of the share k / n at `confidence`."""
    if n <= 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n > 0, got k = {k}, n = {n}")
    tail = (1.0 - confidence) / 2.0
    low = 0.0 if k == 0 else float(beta.ppf(tail, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1.0 - tail, k + 1, n - k))
    return low, high
