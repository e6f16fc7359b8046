"""Sobol' indices from gPC coefficients (Sudret 2008) against closed forms."""

from __future__ import annotations

import numpy as np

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


def test_ishigami_indices_match_the_closed_form() -> None:
    a, b = 7.0, 0.1
    u = make_distribution("uniform", {"low": -np.pi, "high": np.pi})
    joint = JointDistribution([u, u, u])
    fit = _fit(joint, 10)
    x = joint.to_physical(fit.nodes)
    f = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
    first, total = sobol_indices(fit.basis.multi_indices, fit.coefficients(f))
    # Closed form (Ishigami & Homma 1990; Sobol' & Levitan 1999).
    v1 = 0.5 * (1 + b * np.pi**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    # qr-gauss at order 10 (286 terms, 858 points) measures errors of at most 2.8e-5
    # (first: 1.8e-5, 2.8e-5, 6e-10; total: 2.8e-5, 2.8e-5, 9.9e-6; order 12: 3e-7 at 4x
    # the run time, order 8: 2e-3); held to 9e-5, about 3x.
    np.testing.assert_allclose(first, [v1 / v, v2 / v, 0.0], rtol=0, atol=9e-5)
    np.testing.assert_allclose(total, [(v1 + v13) / v, v2 / v, v13 / v], rtol=0, atol=9e-5)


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
    # No interactions: the mixed coefficients are aliasing only (measured T - S < 1e-16).
    np.testing.assert_allclose(total, first, rtol=0, atol=1e-10)
    np.testing.assert_allclose(first.sum(), 1.0, rtol=0, atol=1e-10)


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
    np.testing.assert_array_equal(first[:, 0, 0], [1.0, 0.0])
    np.testing.assert_array_equal(total[:, 1, 0], [1.0, 1.0])
    # exact: as above (0 of 4 and 0 of a constant output).
    np.testing.assert_array_equal(first[:, 1, 0], [0.0, 0.0])
    np.testing.assert_array_equal(total[:, 2, :], 0.0)  # constant outputs
