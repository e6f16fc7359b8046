"""Tensor Gauss quadrature in the standard variables, for reference statistics.

The n-point Gauss rule of each marginal's family integrates polynomials of degree
<= 2n - 1 in that variable exactly against its density; the tensor product of the
rules integrates products of such polynomials exactly against the joint density.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from motionuq.uq.distributions import JointDistribution

FloatArray = NDArray[np.float64]

__all__ = ["tensor_gauss"]


def tensor_gauss(
    joint: JointDistribution, n_per_dim: int | Sequence[int]
) -> tuple[FloatArray, FloatArray]:
    """Tensor Gauss rule: nodes (N, n_p), weights (N,) summing to 1, N = prod(n_per_dim).

    Nodes are ordered with the last variable varying fastest.
    """
    counts = (
        [int(n_per_dim)] * joint.n_p if np.ndim(n_per_dim) == 0 else [int(n) for n in n_per_dim]
    )
    if len(counts) != joint.n_p:
        raise ValueError(f"n_per_dim needs {joint.n_p} entries, got {len(counts)}")
    rules = [family.gauss(n) for family, n in zip(joint.families, counts, strict=True)]
    if not rules:
        return np.zeros((1, 0)), np.ones(1)
    grids = np.meshgrid(*(r[0] for r in rules), indexing="ij")
    nodes = np.stack([g.ravel() for g in grids], axis=1)
    weight_grids = np.meshgrid(*(r[1] for r in rules), indexing="ij")
    weights = np.prod(np.stack([g.ravel() for g in weight_grids], axis=1), axis=1)
    return nodes, weights / weights.sum()
