"""Orthonormal families, multi-index sets and the multivariate basis (eqs. 7, 9)."""

from __future__ import annotations

from math import comb, factorial

import numpy as np
import pytest
from scipy import special
from tests_support import rounding_tolerance

from motionuq.uq import (
    JointDistribution,
    OrthonormalBasis,
    hyperbolic_indices,
    make_distribution,
    tensor_gauss,
    total_degree_indices,
)
from motionuq.uq.basis import Hermite, Jacobi, Laguerre, Legendre

DISTRIBUTIONS = {
    "uniform": ("uniform", {"low": 0.5, "high": 1.5}),
    "normal": ("normal", {"mean": 1.0, "std": 0.02}),
    "beta(2,5)": ("beta", {"alpha": 2.0, "beta": 5.0, "low": 0.8, "high": 1.2}),
    "beta(0.5,0.5)": ("beta", {"alpha": 0.5, "beta": 0.5, "low": -1.0, "high": 1.0}),
    "beta(5,1.5)": ("beta", {"alpha": 5.0, "beta": 1.5, "low": 0.0, "high": 3.0}),
    "gamma(1)": ("gamma", {"shape": 1.0, "scale": 2.0}),
    "gamma(3.5)": ("gamma", {"shape": 3.5, "scale": 0.5, "loc": 1.0}),
    "gamma(400)": ("gamma", {"shape": 400.0, "scale": 0.0025}),
}

ORDER = 8


@pytest.mark.parametrize("key", DISTRIBUTIONS)
def test_family_is_orthonormal_up_to_order_8(key: str) -> None:
    family = make_distribution(*DISTRIBUTIONS[key]).family
    # psi_i psi_j has degree <= 16; a 9-point Gauss rule is exact to degree 17, so the
    # quadrature Gram matrix is the exact one and only rounding remains. Each entry is a
    # sum of ORDER + 1 terms w psi_i psi_j whose factors carry the rounding of the nodes
    # and weights (scipy's Gauss rule, a few ulps each) and of ORDER three-term
    # recurrence steps (4 operations each): 4 (ORDER + 1) operations on
    # operands of the size of sum |w psi_i psi_j| (1 here: the floor, 1e-13).
    nodes, weights = family.gauss(ORDER + 1)
    psi = family.evaluate(nodes, ORDER)
    gram = psi.T @ (weights[:, None] * psi)
    size = float(np.max(np.abs(psi).T @ (weights[:, None] * np.abs(psi))))
    bound = rounding_tolerance(size, 4 * (ORDER + 1))
    np.testing.assert_allclose(gram, np.eye(ORDER + 1), rtol=0, atol=bound)
    # exact: psi_0 is the literal 1.0 the recurrence starts from.
    np.testing.assert_allclose(psi[:, 0], 1.0, rtol=0, atol=0)


@pytest.mark.parametrize("key", DISTRIBUTIONS)
def test_gauss_weights_sum_to_one_and_match_the_density(key: str) -> None:
    dist = make_distribution(*DISTRIBUTIONS[key])
    nodes, weights = dist.family.gauss(6)
    assert np.all(weights > 0.0)
    # rounding: 6 positive weights normalised by their sum (a division each) and summed.
    np.testing.assert_allclose(weights.sum(), 1.0, rtol=rounding_tolerance(1.0, 2 * 6))
    # The rule's mean and variance of xi are exact (degree 2 <= 11); compare with scipy's
    # moments of the standard variable, accurate to rounding.
    std_dist = dist.standard_scipy()
    np.testing.assert_allclose(weights @ nodes, std_dist.mean(), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(
        weights @ (nodes - std_dist.mean()) ** 2, std_dist.var(), rtol=1e-11, atol=0
    )


def test_recurrence_matches_scipy_special() -> None:
    x = np.linspace(-0.95, 0.95, 9)
    t = np.linspace(0.1, 12.0, 9)
    n = 7
    # Classical polynomials divided by their norm under the probability density; the
    # recurrence and scipy's evaluation agree to rounding of O(10) values.
    np.testing.assert_allclose(
        Legendre().evaluate(x, n)[:, n], special.eval_legendre(n, x) * np.sqrt(2 * n + 1),
        rtol=1e-12, atol=1e-12,
    )
    np.testing.assert_allclose(
        Hermite().evaluate(3 * x, n)[:, n],
        special.eval_hermitenorm(n, 3 * x) / np.sqrt(factorial(n)),
        rtol=1e-12, atol=1e-12,
    )
    a = 2.5
    norm = np.sqrt(special.gamma(n + a + 1) / (factorial(n) * special.gamma(a + 1)))
    np.testing.assert_allclose(
        Laguerre(a).evaluate(t, n)[:, n], (-1) ** n * special.eval_genlaguerre(n, a, t) / norm,
        rtol=1e-11, atol=1e-11,
    )
    # Jacobi: same polynomial up to a positive constant.
    ratio = Jacobi(0.7, -0.4).evaluate(x, n)[:, n] / special.eval_jacobi(n, 0.7, -0.4, x)
    assert ratio[0] > 0
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-10)


def test_evaluate_accepts_complex_points() -> None:
    z = np.array([0.3 + 1e-20j, -0.2 + 0j])
    values = Legendre().evaluate(z, 4)
    assert values.dtype == np.complex128
    # rounding: the complex recurrence's real part carries 1e-40-sized cross terms and
    # complex arithmetic's own rounding: 4 steps of ~5 operations on values <= sqrt(9) = 3
    # (|psi_4| on [-1, 1]).
    np.testing.assert_allclose(
        values.real, Legendre().evaluate(z.real, 4), rtol=0, atol=rounding_tolerance(3.0, 20)
    )


@pytest.mark.parametrize(("n_p", "order"), [(1, 0), (1, 7), (2, 5), (3, 5), (4, 3), (6, 2)])
def test_total_degree_count_and_grading(n_p: int, order: int) -> None:
    alpha = total_degree_indices(n_p, order)
    assert alpha.shape == (comb(n_p + order, order), n_p)  # n_b = (n_p+p_o)!/(n_p! p_o!)
    assert np.unique(alpha, axis=0).shape[0] == alpha.shape[0]
    degree = alpha.sum(axis=1)
    assert degree.max() == order
    assert np.all(np.diff(degree) >= 0)  # graded
    assert np.all(alpha[0] == 0)
    if order >= 1:
        # exact: integer multi-indices.
        np.testing.assert_array_equal(alpha[1 : n_p + 1], np.eye(n_p, dtype=int))  # exact, above


def test_total_degree_order_within_a_degree_is_descending_lexicographic() -> None:
    expected = [[0, 0], [1, 0], [0, 1], [2, 0], [1, 1], [0, 2]]
    # exact: integer multi-indices.
    np.testing.assert_array_equal(total_degree_indices(2, 2), expected)  # exact, above


def test_hyperbolic_truncation() -> None:
    full = total_degree_indices(3, 6)
    # exact: integer multi-indices.
    np.testing.assert_array_equal(hyperbolic_indices(3, 6, 1.0), full)  # exact, above
    hyper = hyperbolic_indices(3, 6, 0.5)
    assert hyper.shape[0] < full.shape[0]
    rows = {tuple(r) for r in hyper}
    assert rows <= {tuple(r) for r in full}
    assert all(tuple(r) in rows for r in full[full.sum(axis=1) <= 1])
    # No interaction: 1 + n_p * order univariate terms.
    additive = hyperbolic_indices(3, 6, 1.0, max_interaction=1)
    assert additive.shape[0] == 1 + 3 * 6
    assert np.all((additive > 0).sum(axis=1) <= 1)
    # q > 1 grows the set towards the tensor set (max degree still <= order).
    assert hyperbolic_indices(2, 3, 2.0).shape[0] > total_degree_indices(2, 3).shape[0]
    # q = 100: every alpha of the 4 x 4 tensor set but (3, 3), whose norm is 3 * 2**0.01.
    near_tensor = hyperbolic_indices(2, 3, 100.0)
    assert near_tensor.shape[0] == 15 and near_tensor.max() == 3


def _mixed_joint() -> JointDistribution:
    return JointDistribution(
        [
            make_distribution("uniform", {"low": 0.5, "high": 1.5}),
            make_distribution("normal", {"mean": 0.0, "std": 2.0}),
            make_distribution("beta", {"alpha": 2.0, "beta": 3.0, "low": 0.0, "high": 1.0}),
        ]
    )


def test_multivariate_basis_is_orthonormal() -> None:
    basis = OrthonormalBasis.total_degree(_mixed_joint(), 4)
    # Psi_i Psi_j has degree <= 8 per variable; 5 points per variable are exact to 9.
    nodes, weights = tensor_gauss(basis.distribution, 5)
    psi = basis.evaluate(nodes)
    # exact: Psi_0 is a product of literal 1.0s.
    np.testing.assert_allclose(psi[:, 0], 1.0, rtol=0, atol=0)
    gram = psi.T @ (weights[:, None] * psi)
    # Exact quadrature: rounding of a 125-term sum of O(10) products only.
    np.testing.assert_allclose(gram, np.eye(basis.n_b), rtol=0, atol=1e-12)


def test_basis_terms_are_products_of_univariate_values() -> None:
    basis = OrthonormalBasis.total_degree(_mixed_joint(), 3)
    xi = np.array([[0.3, -1.2, 0.5], [-0.9, 0.4, -0.1]])
    psi = basis.evaluate(xi)
    j = int(np.flatnonzero((basis.multi_indices == [1, 0, 2]).all(axis=1))[0])
    psi_1 = basis.families[0].evaluate(xi[:, 0], 1)[:, 1]
    psi_3 = basis.families[2].evaluate(xi[:, 2], 2)[:, 2]
    expected = psi_1 * psi_3
    # rounding: the same univariate recurrences; the basis multiplies 3 factors (one is
    # psi_0 = 1) in its own order: 3 products.
    np.testing.assert_allclose(psi[:, j], expected, rtol=rounding_tolerance(1.0, 3))
    assert (basis.n_b, basis.n_p, basis.order) == (20, 3, 3)


def test_basis_rejects_bad_multi_indices() -> None:
    joint = _mixed_joint()
    with pytest.raises(ValueError, match="zero index"):
        OrthonormalBasis(joint, [[1, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="duplicate"):
        OrthonormalBasis(joint, [[0, 0, 0], [1, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match="shape"):
        OrthonormalBasis(joint, [[0, 0]])


def test_deterministic_basis_has_one_term() -> None:
    basis = OrthonormalBasis.total_degree(JointDistribution([]), 5)
    assert basis.n_b == 1
    # exact: the one term Psi_0 is the literal 1.0.
    np.testing.assert_array_equal(basis.evaluate(np.zeros((3, 0))), np.ones((3, 1)))  # exact, above
