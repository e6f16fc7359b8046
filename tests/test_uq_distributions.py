"""Distributions: the standard variable mapped to physical units is the scipy distribution."""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.uq import JointDistribution, make_distribution

CASES = [
    ("uniform", {"low": 0.5, "high": 1.5}),
    ("normal", {"mean": 1.0, "std": 0.02}),
    ("beta", {"alpha": 2.0, "beta": 5.0, "low": 0.8, "high": 1.2}),
    ("beta", {"alpha": 0.5, "beta": 3.0, "low": -1.0, "high": 4.0}),
    ("gamma", {"shape": 3.0, "scale": 2.0, "loc": 1.0}),
    ("gamma", {"shape": 400.0, "scale": 0.0025}),
]
IDS = [f"{n}-{i}" for i, (n, _) in enumerate(CASES)]


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_mapped_standard_variable_has_scipy_moments(name: str, params: dict) -> None:
    dist = make_distribution(name, params)
    frozen = dist.scipy_frozen()
    # Gauss quadrature of degree <= 2 functions is exact: only rounding remains.
    nodes, weights = dist.family.gauss(4)
    theta = dist.to_physical(nodes)
    mean = weights @ theta
    np.testing.assert_allclose(mean, frozen.mean(), rtol=1e-12)
    variance = weights @ (theta - mean) ** 2
    np.testing.assert_allclose(variance, frozen.var(), rtol=1e-10)
    # The properties against the quadrature (they read scipy's moments; comparing them
    # with frozen.mean() would compare a value with itself).
    np.testing.assert_allclose(dist.mean, mean, rtol=1e-12)
    np.testing.assert_allclose(dist.std, np.sqrt(variance), rtol=1e-10)


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_standard_cdf_agrees_with_physical_cdf(name: str, params: dict) -> None:
    dist = make_distribution(name, params)
    u = np.array([0.01, 0.2, 0.5, 0.77, 0.99])
    xi = dist.ppf(u)
    # The affine map preserves probabilities: cdf_physical(theta(xi)) == cdf_standard(xi).
    np.testing.assert_allclose(dist.scipy_frozen().cdf(dist.to_physical(xi)), u, rtol=1e-9)
    np.testing.assert_allclose(dist.cdf(xi), u, rtol=1e-9)
    np.testing.assert_allclose(dist.to_standard(dist.to_physical(xi)), xi, rtol=1e-12, atol=1e-12)


def test_beta_orientation_low_end_is_xi_minus_one() -> None:
    dist = make_distribution("beta", {"alpha": 2.0, "beta": 5.0, "low": 0.8, "high": 1.2})
    # rounding: shift (low + high) / 2 and scale (high - low) / 2 of operands <= 1.2, then
    # shift + scale * xi: 5 operations.
    bound = rounding_tolerance(1.2, 5)
    assert dist.to_physical(np.array(-1.0)) == pytest.approx(0.8, abs=bound)
    assert dist.physical_support == pytest.approx((0.8, 1.2), abs=bound)
    # Beta(2, 5) leans towards low: its standard mean is below 0 (-3/7).
    assert dist.standard_scipy().mean() == pytest.approx(-3.0 / 7.0, rel=1e-13)


def test_supports_and_boxes() -> None:
    uniform = make_distribution("uniform", {"low": 0.5, "high": 1.5})
    normal = make_distribution("normal", {"mean": 1.0, "std": 0.02})
    gamma = make_distribution("gamma", {"shape": 2.0, "scale": 1.0})
    assert uniform.is_bounded and not normal.is_bounded and not gamma.is_bounded
    assert uniform.standard_box(0.9) == (-1.0, 1.0)
    assert normal.physical_support == (-np.inf, np.inf)
    assert gamma.standard_support == (0.0, np.inf)
    lo, hi = normal.standard_box(0.999)
    # The central interval holds the coverage to the accuracy of scipy's cdf/ppf.
    assert normal.cdf(hi) - normal.cdf(lo) == pytest.approx(0.999, abs=1e-12)
    joint = JointDistribution([uniform, normal, gamma])
    lo, hi = joint.standard_box(0.999)
    assert (lo[0], hi[0]) == (-1.0, 1.0)
    pairs = zip(joint.marginals[1:], lo[1:], hi[1:], strict=True)
    held = np.prod([d.cdf(h) - d.cdf(w) for d, w, h in pairs])
    assert held == pytest.approx(0.999, abs=1e-12)


def test_sampling_matches_the_standard_distribution() -> None:
    joint = JointDistribution(
        [
            make_distribution("uniform", {"low": 0.0, "high": 1.0}),
            make_distribution("gamma", {"shape": 3.0, "scale": 1.0}),
        ]
    )
    xi = joint.sample_standard(np.random.default_rng(7), 40000)
    assert xi.shape == (40000, 2)
    assert np.all(np.abs(xi[:, 0]) <= 1.0) and np.all(xi[:, 1] >= 0.0)
    # Sample means within 5 standard errors (std/sqrt(n)) of 0 and 3 (seeded: no flakes).
    se = np.array([np.sqrt(1 / 3), np.sqrt(3.0)]) / np.sqrt(xi.shape[0])
    assert np.all(np.abs(xi.mean(axis=0) - [0.0, 3.0]) < 5 * se)
    theta = joint.to_physical(xi)
    # rounding: a product and a sum on operands <= 1 (near theta = 0 the ulp of the operands
    # sets the error, hence atol).
    np.testing.assert_allclose(
        theta[:, 0], 0.5 + 0.5 * xi[:, 0], rtol=0, atol=rounding_tolerance(1.0, 2)
    )
    # rounding: the map and its inverse, 4 operations on operands <= 1 (uniform column;
    # the gamma column's map loc 0, scale 1 is exact, its values up to ~20 get rtol).
    bound = rounding_tolerance(1.0, 4)
    np.testing.assert_allclose(joint.to_standard(theta), xi, rtol=bound, atol=bound)


def test_gamma_loc_defaults_to_zero() -> None:
    dist = make_distribution("gamma", {"shape": 400, "scale": 0.0025})
    assert dist.param_dict == {"shape": 400.0, "scale": 0.0025, "loc": 0.0}
    # rounding: scipy's loc + shape * scale, 2 operations.
    assert dist.mean == pytest.approx(1.0, rel=rounding_tolerance(1.0, 2))


@pytest.mark.parametrize(
    ("name", "params", "match"),
    [
        ("lognormal", {}, "valid names: beta, gamma, normal, uniform"),
        ("uniform", {"low": 1.0}, "missing parameter.*high"),
        ("uniform", {"low": 0.0, "high": 1.0, "mean": 2.0}, "unknown parameter.*mean"),
        ("uniform", {"low": 1.0, "high": 1.0}, "low < high"),
        ("normal", {"mean": 1.0, "std": 0.0}, "std > 0"),
        ("beta", {"alpha": -1.0, "beta": 1.0, "low": 0.0, "high": 1.0}, "alpha > 0"),
        ("gamma", {"shape": 2.0, "scale": float("nan")}, "finite"),
    ],
)
def test_bad_distributions_are_named(name: str, params: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_distribution(name, params)
