"""Sobol' indices from gPC coefficients (Sudret 2008) against closed forms."""

from __future__ import annotations

import numpy as np
from integration_bounds import tighter_run_error
from numpy.typing import NDArray
from tests_support import rounding_tolerance

from motionuq.uq import (
    JointDistribution,
    LSCMFit,
    OrthonormalBasis,
    collocation_nodes,
    make_distribution,
    sobol_indices,
)


def _fit(joint: JointDistribution, order: int) -> LSCMFit:
    basis = OrthonormalBasis.total_degree(joint, order)
    return LSCMFit(basis, *collocation_nodes(basis, 3 * basis.n_b))


def _ishigami_indices(joint: JointDistribution, order: int, a: float, b: float) -> NDArray:
    fit = _fit(joint, order)
    x = joint.to_physical(fit.nodes)
    f = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
    return np.array(sobol_indices(fit.basis.multi_indices, fit.coefficients(f)))


def test_ishigami_indices_match_the_closed_form() -> None:
    a, b = 7.0, 0.1
    u = make_distribution("uniform", {"low": -np.pi, "high": np.pi})
    joint = JointDistribution([u, u, u])
    # The expansion's truncation (and its aliasing onto the kept terms) estimated from a
    # higher order: the order-12 indices (455 terms) are held to 2 |order 10 - order 12|,
    # which bounds their error if order 12 has at most 1/1.5 of order 10's error
    # (integration_bounds.tighter_run_error's argument; the Ishigami function is entire,
    # its Legendre coefficients fall faster than geometrically, about 100x per 2 orders).
    coarse = _ishigami_indices(joint, 10, a, b)
    fine = _ishigami_indices(joint, 12, a, b)
    # Closed form (Ishigami & Homma 1990; Sobol' & Levitan 1999).
    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    exact = np.array([[v1 / v, v2 / v, 0.0], [(v1 + v13) / v, v2 / v, v13 / v]])
    # Plus the rounding of indices of size <= 1 (ratios of sums of 455 squares).
    bound = tighter_run_error(coarse, fine) + rounding_tolerance(1.0, 2 * 455)
    np.testing.assert_allclose(fine, exact, rtol=0, atol=bound)


def test_additive_function_has_total_equal_to_first_order() -> None:
    joint = JointDistribution(
        [
            make_distribution("uniform", {"low": -1.0, "high": 1.0}),
            make_distribution("normal", {"mean": 0.0, "std": 1.0}),
            make_distribution("beta", {"alpha": 2.0, "beta": 5.0, "low": -1.0, "high": 1.0}),
        ]
    )
    fit = _fit(joint, 6)
    xi = fit.nodes
    f = np.exp(xi[:, 0]) + np.sin(xi[:, 1]) + xi[:, 2] ** 3
    first, total = sobol_indices(fit.basis.multi_indices, fit.coefficients(f))
    # No interactions: the mixed coefficients vanish but for the solve's rounding, at most
    # cond x rounding_tolerance(max |f|, n_cp) each, so T - S and 1 - sum S (their share
    # of the variance) are at most n_mixed that squared over the variance; plus the
    # rounding of the indices themselves (size <= 1, sums of n_b squares and a quotient).
    c = fit.coefficients(f)
    mixed = np.count_nonzero(fit.basis.multi_indices, axis=1) > 1
    variance = float(np.sum(c[1:] ** 2))
    per_coefficient = fit.condition_number * rounding_tolerance(
        np.max(np.abs(f)), fit.nodes.shape[0]
    )
    bound = np.count_nonzero(mixed) * per_coefficient**2 / variance + rounding_tolerance(
        1.0, 2 * fit.basis.n_b
    )
    np.testing.assert_allclose(total, first, rtol=0, atol=bound)
    np.testing.assert_allclose(first.sum(), 1.0, rtol=0, atol=bound)


def test_indices_keep_trailing_shape_and_vanish_for_constants() -> None:
    alpha = np.array([[0, 0], [1, 0], [0, 1], [1, 1]])
    c = np.zeros((4, 3, 2))
    c[0] = 1.0
    c[1, 0] = 1.0
    c[3, 1] = 2.0  # pure interaction
    first, total = sobol_indices(alpha, c)
    assert first.shape == total.shape == (2, 3, 2)
    # exact: small-integer coefficients, so every square, sum and quotient (1/1, 4/4,
    # 0/1) is exact in any order; a constant output's 0 is a literal.
    np.testing.assert_array_equal(first[:, 0, 0], [1.0, 0.0])  # exact, above
    np.testing.assert_array_equal(total[:, 1, 0], [1.0, 1.0])  # exact, above
    # exact: as above (0 of 4 and 0 of a constant output).
    np.testing.assert_array_equal(first[:, 1, 0], [0.0, 0.0])  # exact, above
    np.testing.assert_array_equal(total[:, 2, :], 0.0)  # constant outputs
