"""Collocation rules and tensor Gauss quadrature."""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.uq import (
    COLLOCATION_RULES,
    JointDistribution,
    LSCMFit,
    OrthonormalBasis,
    collocation,
    collocation_nodes,
    make_distribution,
    tensor_gauss,
)
from motionuq.uq.collocation import UNBOUNDED_CDF_CLIP

UNIFORM = make_distribution("uniform", {"low": 0.5, "high": 1.5})
NORMAL = make_distribution("normal", {"mean": 0.0, "std": 1.0})
GAMMA = make_distribution("gamma", {"shape": 3.0, "scale": 1.0})


def _basis(marginals: list, order: int) -> OrthonormalBasis:
    return OrthonormalBasis.total_degree(JointDistribution(marginals), order)


def test_tensor_gauss_is_exact_for_polynomials_of_degree_2n_minus_1() -> None:
    joint = JointDistribution([UNIFORM, NORMAL])
    nodes, weights = tensor_gauss(joint, [2, 3])
    assert nodes.shape == (6, 2)
    # E[xi1^2] = 1/3, E[xi2^4] = 3; a 2-point rule is exact to degree 3 in xi1, a 3-point
    # one to degree 5 in xi2: rounding only.
    np.testing.assert_allclose(weights @ (nodes[:, 0] ** 2 * nodes[:, 1] ** 4), 1.0, rtol=1e-13)
    # rounding: an odd moment that cancels to 0 over 6 terms; each term carries its nodes'
    # few-ulp errors amplified by the powers (3 + 5), 2 powers, 2 products and the sum:
    # ~20 operations on terms of total size sum_j w_j |f_j|.
    odd = nodes[:, 0] ** 3 * nodes[:, 1] ** 5
    np.testing.assert_allclose(
        weights @ odd, 0.0, rtol=0, atol=rounding_tolerance(weights @ np.abs(odd), 20)
    )
    # rounding: 6 weights normalised by their sum (1 division each) and summed again.
    np.testing.assert_allclose(weights.sum(), 1.0, rtol=rounding_tolerance(1.0, 2 * 6))


@pytest.mark.parametrize("rule", ["auto", "gauss", "qr-gauss", "sobol"])
def test_rules_return_points_in_the_support(rule: str) -> None:
    basis = _basis([GAMMA], 4)
    nodes, weights = collocation_nodes(basis, 15, rule, rng=np.random.default_rng(0))
    assert nodes.shape == (15, 1)
    assert np.all(nodes > 0.0) and np.unique(nodes).size == 15
    if weights is not None:
        assert weights.shape == (15,) and np.all(weights > 0)
        # rounding: 15 weights normalised by their sum (1 division each) and summed again.
        np.testing.assert_allclose(weights.sum(), 1.0, rtol=rounding_tolerance(1.0, 2 * 15))


def test_gauss_rule_is_the_gauss_rule_and_1d_only() -> None:
    basis = _basis([NORMAL], 3)
    nodes, weights = collocation_nodes(basis, 12, "gauss")
    expected_nodes, expected_weights = NORMAL.family.gauss(12)
    # identity: the rule hands back the family's own 12-point Gauss rule (the same call on
    # the same inputs), not a recomputation of it.
    np.testing.assert_array_equal(nodes[:, 0], expected_nodes)  # identity, above
    np.testing.assert_array_equal(weights, expected_weights)  # identity, above
    with pytest.raises(ValueError, match="1-D only"):
        collocation_nodes(_basis([NORMAL, UNIFORM], 2), 18, "gauss")


def test_qr_gauss_is_deterministic_and_from_the_tensor_grid() -> None:
    basis = _basis([UNIFORM, NORMAL, GAMMA], 3)
    first = collocation_nodes(basis, 3 * basis.n_b, "qr-gauss")
    second = collocation_nodes(basis, 3 * basis.n_b, "qr-gauss")
    # identity: a rerun of the same selection on the same inputs (the rule is deterministic).
    np.testing.assert_array_equal(first[0], second[0])  # identity, above
    np.testing.assert_array_equal(first[1], second[1])  # identity, above
    assert np.unique(first[0], axis=0).shape[0] == 3 * basis.n_b
    # Every coordinate is a node of that variable's Gauss rule (a grid point).
    # identity: the candidates are this same tensor_gauss(distribution, 4) call, so isin
    # compares copies of the same values.
    # m = max(order + 1, ceil(n_cp^(1/3))) = max(4, ceil(60^(1/3))) = 4 points per variable.
    grid, _ = tensor_gauss(basis.distribution, 4)
    for i in range(3):
        assert np.all(np.isin(first[0][:, i], grid[:, i]))


@pytest.mark.parametrize(
    ("marginals", "order"),
    [([UNIFORM, UNIFORM], 4), ([NORMAL, NORMAL, NORMAL], 3), ([UNIFORM, NORMAL, GAMMA], 3),
     ([UNIFORM] * 4, 2)],
    ids=["uniform-2", "normal-3", "mixed-3", "uniform-4"],
)  # fmt: skip
def test_qr_gauss_chooses_the_same_nodes_whatever_the_rounding(marginals, order) -> None:
    """A symmetric tensor grid ties many candidates exactly (mirror images): the choice
    among them must not follow the last bits of the arithmetic, which differ between CPUs
    and BLAS kernels. Perturbing every weighted-design entry by a few ulps, as another
    machine's rounding would, leaves the chosen points unchanged; the selection is still
    greedy, each point of largest residual norm (pivots) or leverage (D-optimal phase) up
    to the 1e-9 tie width."""
    basis = _basis(marginals, order)
    n_cp = 3 * basis.n_b
    candidates, weights = collocation._candidates(basis, n_cp)
    design = np.sqrt(weights)[:, None] * basis.evaluate(candidates)
    chosen = collocation._select(design, basis.n_b, n_cp)
    assert len(set(chosen.tolist())) == n_cp
    rng = np.random.default_rng(7)
    for _ in range(3):
        ulps = rng.integers(-4, 5, size=design.shape)
        rounded = design + ulps * np.spacing(design)
        # exact: integer indices of the chosen candidates, in the order chosen.
        np.testing.assert_array_equal(  # exact, above
            collocation._select(rounded, basis.n_b, n_cp), chosen
        )
    # Greedy: each pivot has the largest residual norm left (within the tie width).
    picked: list[int] = []
    for k in chosen[: basis.n_b]:
        if picked:
            q, _ = np.linalg.qr(design[picked].T)
            residual = design - (design @ q) @ q.T
        else:
            residual = design
        norms = np.sum(residual**2, axis=1)
        norms[picked] = 0.0
        assert norms[k] >= norms.max() * (1.0 - 1e-8)
        picked.append(int(k))


def test_qr_gauss_falls_back_to_sobol_candidates_in_many_dimensions() -> None:
    # 10 parameters at order 2 need 3^10 = 59049 grid points > 20000: Sobol candidates.
    basis = _basis([UNIFORM, NORMAL] * 5, 2)
    nodes, weights = collocation_nodes(basis, 2 * basis.n_b, "qr-gauss")
    assert nodes.shape == (2 * basis.n_b, 10)
    assert weights is not None
    # rounding: equal candidate weights 2^-14 normalised by their sum (n additions and a
    # division).
    np.testing.assert_allclose(
        weights, 1.0 / nodes.shape[0], rtol=rounding_tolerance(1.0, nodes.shape[0] + 1)
    )
    fit = LSCMFit(basis, nodes, weights)
    # A D-optimal subset of 16384 quasi-random candidates: measured cond 20.
    assert fit.condition_number < 50


def test_sobol_rule_needs_rng_is_reproducible_and_clips_unbounded_tails() -> None:
    basis = _basis([NORMAL, UNIFORM], 3)
    with pytest.raises(ValueError, match="rng"):
        collocation_nodes(basis, 30, "sobol")
    a, w = collocation_nodes(basis, 30, "sobol", rng=np.random.default_rng(5))
    b, _ = collocation_nodes(basis, 30, "sobol", rng=np.random.default_rng(5))
    assert w is None
    # identity: a rerun with the same seed draws the same scrambled points.
    np.testing.assert_array_equal(a, b)  # identity, above
    limit = NORMAL.ppf(1.0 - UNBOUNDED_CDF_CLIP)
    assert np.all(np.abs(a[:, 0]) <= limit) and np.all(np.abs(a[:, 1]) <= 1.0)


def test_bad_rule_and_too_few_points() -> None:
    basis = _basis([UNIFORM], 3)
    with pytest.raises(ValueError, match="valid rules: auto, gauss, qr-gauss, sobol"):
        collocation_nodes(basis, 12, "lhs")
    with pytest.raises(ValueError, match="n_cp=3 must be >= n_b=4"):
        collocation_nodes(basis, 3)
    assert set(COLLOCATION_RULES) == {"auto", "gauss", "qr-gauss", "sobol"}
