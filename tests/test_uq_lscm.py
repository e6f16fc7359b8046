"""LSCM fit (eqs. 15-16): exact recovery, spectral convergence of moments, complex step, LOO."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import special
from tests_support import rounding_tolerance

from motionuq.uq import (
    JointDistribution,
    LSCMFit,
    OrthonormalBasis,
    collocation_nodes,
    make_distribution,
    mean,
    std,
    surrogate,
    variance,
)

UNIFORM = make_distribution("uniform", {"low": 0.5, "high": 1.5})
NORMAL = make_distribution("normal", {"mean": 1.0, "std": 0.1})
BETA = make_distribution("beta", {"alpha": 2.0, "beta": 5.0, "low": 0.8, "high": 1.2})
GAMMA = make_distribution("gamma", {"shape": 2.0, "scale": 1.0})
MIXED = [UNIFORM, NORMAL, BETA]
FACTOR = 3  # n_cp = 3 n_b, the paper's choice


def _fit(marginals: list, order: int, rule: str = "auto", factor: int = FACTOR) -> LSCMFit:
    basis = OrthonormalBasis.total_degree(JointDistribution(marginals), order)
    nodes, weights = collocation_nodes(
        basis, factor * basis.n_b, rule, rng=np.random.default_rng(2024)
    )
    return LSCMFit(basis, nodes, weights)


RECOVERY = [(1, "gauss"), (1, "qr-gauss"), (1, "sobol")] + [
    (n_p, rule) for n_p in (2, 3) for rule in ("qr-gauss", "sobol")
]


@pytest.mark.parametrize(("n_p", "rule"), RECOVERY)
def test_polynomial_of_the_basis_is_recovered_exactly(n_p: int, rule: str) -> None:
    fit = _fit(MIXED[:n_p], 4, rule)
    rng = np.random.default_rng(n_p)
    c_true = rng.normal(size=(fit.n_b, 3, 2))  # trailing shape (n_t, n_states)-like
    values = np.tensordot(fit.design, c_true, axes=(1, 0))
    c = fit.coefficients(values)
    assert c.shape == c_true.shape
    # The samples lie in the span of A, so LS returns c_true up to rounding amplified by
    # cond(A) <= ~100 (measured): errors ~1e-13, hence 1e-10.
    np.testing.assert_allclose(c, c_true, rtol=0, atol=1e-10)
    np.testing.assert_allclose(mean(c), c_true[0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(variance(c), np.sum(c_true[1:] ** 2, axis=0), rtol=1e-10)
    # The unweighted fit on the same nodes recovers the polynomial too.
    unweighted = LSCMFit(fit.basis, fit.nodes)
    np.testing.assert_allclose(unweighted.coefficients(values), c_true, rtol=0, atol=1e-10)


def test_coefficients_are_linear_for_complex_values_and_any_trailing_shape() -> None:
    fit = _fit(MIXED[:2], 3)
    rng = np.random.default_rng(0)
    real = rng.normal(size=(fit.n_cp, 4, 5, 2))  # (n_cp, n_dir, n_t, k)
    imag = rng.normal(size=real.shape)
    c = fit.coefficients(real + 1j * imag)
    assert c.shape == (fit.n_b, 4, 5, 2) and c.dtype == np.complex128
    # Linearity: exact up to rounding, but the complex tensordot is another BLAS kernel
    # (zgemm vs dgemm) that may sum in another order. rounding: each coefficient is an
    # n_cp-term sum of products of size (|A^#| |Q|).
    size = np.abs(fit.pseudo_inverse) @ np.abs(np.stack([real, imag])).max(axis=0).reshape(
        fit.n_cp, -1
    )
    bound = rounding_tolerance(float(size.max()), fit.n_cp)
    np.testing.assert_allclose(c.real, fit.coefficients(real), rtol=0, atol=bound)
    np.testing.assert_allclose(c.imag, fit.coefficients(imag), rtol=0, atol=bound)
    with pytest.raises(ValueError, match="n_cp"):
        fit.coefficients(real[1:])


def test_surrogate_reproduces_the_samples_of_a_basis_polynomial() -> None:
    fit = _fit(MIXED, 2)
    c = np.random.default_rng(1).normal(size=(fit.n_b, 2))
    xi = np.random.default_rng(2).normal(size=(7, 3)) * 0.3
    # surrogate = Psi(xi) c by definition; rounding only: an n_b-term sum of products of
    # size (|Psi| |c|), tensordot and @ possibly summing in another order.
    psi = fit.basis.evaluate(xi)
    bound = rounding_tolerance(float((np.abs(psi) @ np.abs(c)).max()), fit.n_b)
    np.testing.assert_allclose(surrogate(fit.basis, c, xi), psi @ c, rtol=0, atol=bound)


def _exp_uniform(a: float) -> tuple[float, float]:
    """mean, std of exp(a xi), xi ~ U(-1, 1)."""
    m = np.sinh(a) / a
    return m, np.sqrt(np.sinh(2 * a) / (2 * a) - m**2)


def _beta_mgf(t: float) -> float:
    """E exp(t xi), xi = 2U - 1, U ~ Beta(2, 5): exp(-t) 1F1(2; 7; 2t)."""
    return float(np.exp(-t) * special.hyp1f1(2.0, 7.0, 2.0 * t))


# (distribution, f(xi), closed-form mean, closed-form std)
KNOWN: dict[str, tuple] = {
    "exp-uniform": (UNIFORM, np.exp, *_exp_uniform(1.0)),
    "cos-uniform": (
        UNIFORM, np.cos, np.sin(1.0), np.sqrt((1 + np.sin(2.0) / 2) / 2 - np.sin(1.0) ** 2),
    ),
    "exp-normal (lognormal)": (
        NORMAL, lambda x: np.exp(0.5 * x), np.exp(0.125), np.sqrt(np.exp(0.5) - np.exp(0.25)),
    ),
    "exp-beta": (
        BETA, np.exp, _beta_mgf(1.0), np.sqrt(_beta_mgf(2.0) - _beta_mgf(1.0) ** 2),
    ),
    "exp-gamma (Laplace)": (
        GAMMA, lambda x: np.exp(-0.5 * x), 1.5**-2, np.sqrt(2.0**-2 - 1.5**-4),
    ),
}


@pytest.mark.parametrize("key", KNOWN)
def test_moments_converge_spectrally(key: str) -> None:
    dist, f, m_exact, s_exact = KNOWN[key]
    errors = []
    for order in (2, 4, 6, 8, 10):
        fit = _fit([dist], order)
        c = fit.coefficients(f(fit.nodes[:, 0]))
        errors.append(max(abs(mean(c) - m_exact), abs(std(c) - s_exact)))
    # Spectral: each step of 2 in order gains at least a factor 10 until rounding is
    # reached; measured factors are 1e2 to 1e4. rounding: a moment at order 10 is a
    # 33-term weighted sum of 4-ulp exp/cos values of mean size <= 1.2 through a
    # pseudo-inverse of condition 1 (plus the closed form's few operations).
    for coarse, fine in itertools.pairwise(errors):
        assert fine < max(coarse / 10, rounding_tolerance(1.2, 33 + 4 + 4))
    # Order 10 within 1e-9 (measured <= 2e-10, the gamma case being the slowest).
    assert errors[-1] < 1e-9


def test_moments_of_a_two_variable_function_converge() -> None:
    a1, a2 = 0.8, 0.4
    m = np.sinh(a1) / a1 * np.exp(a2**2 / 2)
    s = np.sqrt(np.sinh(2 * a1) / (2 * a1) * np.exp(2 * a2**2) - m**2)
    standard_normal = make_distribution("normal", {"mean": 0.0, "std": 1.0})
    errors = []
    for order in (2, 6, 10):
        fit = _fit([UNIFORM, standard_normal], order)
        c = fit.coefficients(np.exp(a1 * fit.nodes[:, 0] + a2 * fit.nodes[:, 1]))
        errors.append(max(abs(mean(c) - m), abs(std(c) - s)))
    # qr-gauss, measured 2e-2, 1e-6, 7e-12: require a factor 1e3 per step and 1e-9 at 10.
    assert errors[1] < errors[0] * 1e-3 and errors[2] < errors[1] * 1e-3
    assert errors[2] < 1e-9


@pytest.mark.parametrize("key", ["exp-uniform", "exp-normal (lognormal)", "exp-gamma (Laplace)"])
def test_weighted_fit_beats_the_unweighted_fit(key: str) -> None:
    # The design choice of collocation.py: Gauss weights in the fit. Measured at order 6,
    # weighted vs unweighted errors: 3e-12 vs 1e-7 (uniform), 1e-8 vs 3e-2 (normal),
    # 8e-7 vs 4e-2 (gamma); require a factor 100.
    dist, f, m_exact, s_exact = KNOWN[key]
    weighted = _fit([dist], 6)
    unweighted = LSCMFit(weighted.basis, weighted.nodes)
    errors = []
    for fit in (weighted, unweighted):
        c = fit.coefficients(f(fit.nodes[:, 0]))
        errors.append(max(abs(mean(c) - m_exact), abs(std(c) - s_exact)))
    assert errors[0] < errors[1] / 100


@pytest.mark.parametrize("dist", [UNIFORM, NORMAL], ids=["uniform", "normal"])
def test_complex_step_derivative_of_std(dist) -> None:
    fit = _fit([dist], 10)
    xi = fit.nodes[:, 0]
    p, h = 0.7, 1e-30
    s = std(fit.coefficients(np.exp((p + 1j * h) * xi)))
    derivative = s.imag / h
    if dist is UNIFORM:
        v = np.sinh(2 * p) / (2 * p) - (np.sinh(p) / p) ** 2
        dv = (
            np.cosh(2 * p) / p
            - np.sinh(2 * p) / (2 * p**2)
            - 2 * (np.sinh(p) / p) * (np.cosh(p) / p - np.sinh(p) / p**2)
        )
    else:
        v = np.exp(2 * p**2) - np.exp(p**2)
        dv = 4 * p * np.exp(2 * p**2) - 2 * p * np.exp(p**2)
    # Complex step has no cancellation error; what remains is the order-10 truncation of
    # the expansion of xi exp(p xi) (measured 0 for uniform, 1e-10 relative for normal).
    np.testing.assert_allclose(derivative, dv / (2 * np.sqrt(v)), rtol=1e-9, atol=0)


# ----------------------------------------------------------------------------- LOO


def test_loo_is_zero_for_a_representable_function() -> None:
    fit = _fit(MIXED[:2], 4)
    values = np.tensordot(fit.design, np.random.default_rng(3).normal(size=(fit.n_b, 2)), 1)
    assert fit.loo_reliable
    loo = fit.loo_error(values)
    assert loo.shape == (2,)
    # Residuals are rounding (~1e-15), squared and over an O(1) variance: ~1e-30.
    assert np.all(loo < 1e-20)


def test_loo_of_a_constant_output_is_zero() -> None:
    fit = _fit([UNIFORM], 3)
    # exact: for an output constant over the nodes the error is defined as 0 (a literal
    # chosen by np.where), not computed.
    np.testing.assert_array_equal(fit.loo_error(np.full((fit.n_cp, 3), 2.5)), 0.0)


def test_loo_is_positive_and_decreases_with_order() -> None:
    loo = []
    for order in (2, 4, 6):
        fit = _fit([UNIFORM], order)
        loo.append(float(fit.loo_error(np.exp(3.0 * fit.nodes[:, 0]))))
    assert loo[0] > loo[1] > loo[2] > 0.0


@pytest.mark.parametrize("rule", ["qr-gauss", "sobol"])
def test_loo_closed_form_equals_brute_force(rule: str) -> None:
    fit = _fit(MIXED[:2], 3, rule)
    values = np.stack(
        [np.exp(fit.nodes[:, 0] * fit.nodes[:, 1]), np.sin(3 * fit.nodes[:, 0])], axis=1
    )
    weights = np.ones(fit.n_cp) if fit.weights is None else fit.weights
    e = np.empty_like(values)
    for k in range(fit.n_cp):
        keep = np.arange(fit.n_cp) != k
        refit = LSCMFit(fit.basis, fit.nodes[keep], None if fit.weights is None else weights[keep])
        e[k] = values[k] - fit.design[k] @ refit.coefficients(values[keep])
    w = (weights / weights.sum())[:, None]
    brute = np.sum(w * e**2, axis=0) / np.sum(w * (values - np.sum(w * values, 0)) ** 2, axis=0)
    # Same quantity computed two ways; the refits are well conditioned (cond < 20), so
    # they agree to ~1e-13 relative.
    np.testing.assert_allclose(fit.loo_error(values), brute, rtol=1e-10, atol=0)


def test_loo_reliability_flag() -> None:
    basis = OrthonormalBasis.total_degree(JointDistribution([UNIFORM]), 4)
    square = LSCMFit(basis, *collocation_nodes(basis, basis.n_b))
    assert not square.loo_reliable  # interpolation: every leverage is 1
    thin = LSCMFit(basis, *collocation_nodes(basis, basis.n_b + 1))
    assert not thin.loo_reliable  # n_cp < n_b + 2
    assert _fit([UNIFORM], 4).loo_reliable


def test_fit_rejects_too_few_points_and_bad_weights() -> None:
    basis = OrthonormalBasis.total_degree(JointDistribution([UNIFORM]), 4)
    with pytest.raises(ValueError, match="n_cp=3"):
        LSCMFit(basis, np.zeros((3, 1)))
    with pytest.raises(ValueError, match="rank deficient"):
        LSCMFit(basis, np.zeros((9, 1)))
    with pytest.raises(ValueError, match="weights"):
        LSCMFit(basis, np.linspace(-1, 1, 9)[:, None], -np.ones(9))


# ---------------------------------------------------------------------- condition


def test_condition_numbers_stay_modest() -> None:
    # 1-D Gauss, order 9, factor 3: the Gauss-weighted normal matrix is exactly I (the
    # 30-point rule integrates degree 18 exactly), so cond = 1 up to rounding (measured
    # 1 + 1e-13); the brief's bound was 10.
    for dist in (UNIFORM, NORMAL, BETA, GAMMA):
        assert _fit([dist], 9).condition_number < 1.0 + 1e-10
    # qr-gauss, 3 parameters, order 5, factor 3: measured 1.6 (uniform x normal x beta);
    # bound 5 leaves a margin; the brief's bound was 50.
    assert _fit(MIXED, 5, "qr-gauss").condition_number < 5.0
    # Sobol, same basis, unweighted: the scramble matters (over 100 seeds: median 33,
    # max 125, from points far in the normal tail); this seed measures 50; bound 100.
    assert _fit(MIXED, 5, "sobol").condition_number < 100.0


def test_std_is_complex_step_safe_and_sums_j_ge_1_only() -> None:
    c = np.array([5.0, 3.0, 4.0])
    # rounding: two squares, a sum and a sqrt (of integers: exact in practice).
    assert std(c) == pytest.approx(5.0, rel=rounding_tolerance(1.0, 4))  # c_0 is the mean
    cz = c + 1e-30j * np.array([0.0, 1.0, 0.0])
    # rounding: complex squares, a sum, a complex sqrt (4 ulps) and a division.
    d_std = std(cz).imag / 1e-30
    assert d_std == pytest.approx(3.0 / 5.0, rel=rounding_tolerance(1.0, 8))  # d std / d c_1
