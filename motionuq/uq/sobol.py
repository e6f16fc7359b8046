"""Sobol' sensitivity indices from gPC coefficients (Sudret 2008).

With an orthonormal basis, the variance splits over the basis terms: term j carries
c_j^2. The first-order index of variable i sums the terms that depend on xi_i alone,
the total index the terms that depend on xi_i at all, both over the variance
sum_{j>=1} c_j^2.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["sobol_indices"]


def sobol_indices(multi_indices: ArrayLike, c: ArrayLike) -> tuple[NDArray[Any], NDArray[Any]]:
    """First-order and total Sobol' indices, each (n_p, ...), of coefficients c (n_b, ...).

    ``multi_indices`` (n_b, n_p) is the basis index set. An output of zero variance gets
    indices 0. Uses c**2 (complex-step safe).
    """
    alpha = np.asarray(multi_indices)
    coefficients = np.asarray(c)
    if alpha.ndim != 2 or coefficients.shape[:1] != alpha.shape[:1]:
        raise ValueError(
            f"multi_indices (n_b, n_p) {alpha.shape} and c (n_b, ...) {coefficients.shape} "
            "disagree"
        )
    active = alpha > 0  # (n_b, n_p): term j depends on xi_i
    only = active & (active.sum(axis=1, keepdims=True) == 1)
    c2 = coefficients**2
    flat = c2.reshape(c2.shape[0], -1)
    total_variance = flat[1:].sum(axis=0) if flat.shape[0] > 1 else np.zeros(flat.shape[1])
    first = only.T.astype(np.float64) @ flat
    total = active.T.astype(np.float64) @ flat
    zero = np.real(total_variance) <= 0.0
    scale = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, total_variance))
    shape = (alpha.shape[1], *coefficients.shape[1:])
    return (first * scale).reshape(shape), (total * scale).reshape(shape)
