"""LSCM fit (eqs. 15-16): exact recovery, spectral convergence of moments, complex step, LOO."""

from __future__ import annotations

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
    # the (weighted) design's condition: cond x rounding_tolerance(max |c|, n_cp) (a
    # backward-stable QR solve, n_cp-term sums for the samples and for A^# Q).
    def recovery_bound(fit: LSCMFit) -> float:
        return fit.condition_number * rounding_tolerance(np.max(np.abs(c_true)), fit.n_cp)

    bound = recovery_bound(fit)
    np.testing.assert_allclose(c, c_true, rtol=0, atol=bound)
    np.testing.assert_allclose(mean(c), c_true[0], rtol=0, atol=bound)
    # variance = sum c_j^2: first order in the coefficients' errors, 2 sum |c_j| bound,
    # plus the rounding of an n_b-term sum of squares.
    exact_variance = np.sum(c_true[1:] ** 2, axis=0)
    variance_bound = 2 * np.sum(np.abs(c_true[1:]), axis=0) * bound + exact_variance * (
        rounding_tolerance(1.0, fit.n_b)
    )
    assert np.all(np.abs(variance(c) - exact_variance) <= variance_bound)
    # The unweighted fit on the same nodes recovers the polynomial too.
    unweighted = LSCMFit(fit.basis, fit.nodes)
    np.testing.assert_allclose(
        unweighted.coefficients(values), c_true, rtol=0, atol=recovery_bound(unweighted)
    )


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


# The reference expansions of the test functions: orthonormal polynomials of each
# standard variable from scipy.special (not the basis under test), their coefficients by
# scipy's REFERENCE_POINTS-point Gauss rule of that density (exact to degree 199; the
# functions' coefficients fall faster than geometrically, so the rule's error is far below
# rounding), up to degree REFERENCE_DEGREE (the tail beyond it < 1e-30 in all cases).
REFERENCE_POINTS = 100
REFERENCE_DEGREE = 40
TAIL_SAFETY = 2.0  # the bound's own leading-order terms, see _tail_bound


def _reference_family(dist) -> tuple:
    """(nodes, weights, psi(x, n) -> values of the orthonormal degree-0..n polynomials)."""
    if dist is UNIFORM:
        x, w = special.roots_legendre(REFERENCE_POINTS)

        def psi(t, n):
            return np.stack(
                [special.eval_legendre(k, t) * np.sqrt(2 * k + 1) for k in range(n + 1)], -1
            )
    elif dist is NORMAL:  # the standard variable of any normal: N(0, 1)
        x, w = special.roots_hermitenorm(REFERENCE_POINTS)

        def psi(t, n):
            scale = np.sqrt(special.factorial(np.arange(n + 1)))
            return np.stack([special.eval_hermitenorm(k, t) for k in range(n + 1)], -1) / scale
    elif dist is BETA:  # density of xi proportional to (1 - xi)^4 (1 + xi)^1
        x, w = special.roots_jacobi(REFERENCE_POINTS, 4.0, 1.0)
        norms = np.sqrt(
            [np.sum(w * special.eval_jacobi(k, 4.0, 1.0, x) ** 2) / w.sum() for k in
             range(REFERENCE_DEGREE + 1)]
        )  # fmt: skip

        def psi(t, n):
            return np.stack(
                [special.eval_jacobi(k, 4.0, 1.0, t) / norms[k] for k in range(n + 1)], -1
            )
    elif dist is GAMMA:  # Gamma(2, 1): generalized Laguerre alpha = 1, norm^2 = k + 1
        x, w = special.roots_genlaguerre(REFERENCE_POINTS, 1.0)

        def psi(t, n):
            return np.stack(
                [special.eval_genlaguerre(k, 1.0, t) / np.sqrt(k + 1) for k in range(n + 1)],
                -1,
            )
    else:
        raise AssertionError(dist)
    return x, w / w.sum(), psi


def _reference_coefficients(dist, f) -> tuple[np.ndarray, object]:
    """Coefficients c_0..c_REFERENCE_DEGREE of f in the reference family, and psi."""
    x, w, psi = _reference_family(dist)
    return psi(x, REFERENCE_DEGREE).T @ (w * f(x)), psi


def _tail_bound(
    fit: LSCMFit, design: np.ndarray, kept: np.ndarray, tail_sq: float, values: np.ndarray,
    s_exact: float,
) -> float:
    """Bound on max(|mean error|, |std error|) of the fit of order p from the truncated
    expansion `kept` (the reference coefficients up to the fit's order) and the tail's
    squared norm T^2. In exact arithmetic the fit returns kept + delta, delta the weighted
    LS fit of the residual r = f - Psi kept at the fit's nodes (the tail's aliasing; Psi
    from scipy, `design`, delta by numpy's lstsq: both independent of the code under test).
    The mean is off by |delta_0|; the std by at most T^2 / s (the dropped variance: s -
    sqrt(s^2 - T^2) <= T^2 / s) plus ||delta_1..p||. TAIL_SAFETY covers the reference's
    rounding in r."""
    w = np.ones(fit.n_cp) if fit.weights is None else fit.weights
    sqrt_w = np.sqrt(w)
    residual = values - design @ kept
    delta = np.linalg.lstsq(sqrt_w[:, None] * design, sqrt_w * residual, rcond=None)[0]
    return TAIL_SAFETY * max(abs(delta[0]), tail_sq / s_exact + np.linalg.norm(delta[1:]))


@pytest.mark.parametrize("key", KNOWN)
def test_moments_converge_spectrally(key: str) -> None:
    dist, f, m_exact, s_exact = KNOWN[key]
    reference, psi = _reference_coefficients(dist, f)
    # rounding: a moment at order 10 is a 33-term weighted sum of 4-ulp exp/cos values of
    # mean size <= 1.2 through a pseudo-inverse of condition 1 (plus the closed form's few
    # operations).
    rounding = rounding_tolerance(1.2, 33 + 4 + 4)
    bounds = []
    for order in (2, 4, 6, 8, 10):
        fit = _fit([dist], order)
        x = fit.nodes[:, 0]
        c = fit.coefficients(f(x))
        error = max(abs(mean(c) - m_exact), abs(std(c) - s_exact))
        # Spectral convergence: the error stays within the expansion's own tail, which
        # falls faster than geometrically with the order.
        tail_sq = float(np.sum(reference[order + 1 :] ** 2))
        bound = _tail_bound(fit, psi(x, order), reference[: order + 1], tail_sq, f(x), s_exact)
        assert error <= bound + rounding, (order, error, bound)
        bounds.append(bound)
    assert bounds[-1] < 1e-3 * bounds[0]  # the bound itself falls (a spectral expansion)


def test_moments_of_a_two_variable_function_converge() -> None:
    a1, a2 = 0.8, 0.4
    m = np.sinh(a1) / a1 * np.exp(a2**2 / 2)
    s = np.sqrt(np.sinh(2 * a1) / (2 * a1) * np.exp(2 * a2**2) - m**2)
    standard_normal = make_distribution("normal", {"mean": 0.0, "std": 1.0})
    # exp(a1 xi1 + a2 xi2) = exp(a1 xi1) exp(a2 xi2): coefficients c1_i c2_j.
    c1, psi1 = _reference_coefficients(UNIFORM, lambda x: np.exp(a1 * x))
    c2, psi2 = _reference_coefficients(NORMAL, lambda x: np.exp(a2 * x))
    product = np.outer(c1, c2)
    degree = np.add.outer(np.arange(REFERENCE_DEGREE + 1), np.arange(REFERENCE_DEGREE + 1))
    bounds = []
    for order in (2, 6, 10):
        fit = _fit([UNIFORM, standard_normal], order)
        x1, x2 = fit.nodes[:, 0], fit.nodes[:, 1]
        values = np.exp(a1 * x1 + a2 * x2)
        c = fit.coefficients(values)
        error = max(abs(mean(c) - m), abs(std(c) - s))
        # rounding: an n_cp-term weighted sum of 4-ulp exp values of size <= e^1.2 through
        # the pseudo-inverse (its condition), and the closed form's few operations.
        rounding = fit.condition_number * rounding_tolerance(np.exp(1.2), fit.n_cp + 8)
        alpha = fit.basis.multi_indices  # (n_b, 2) integer degrees
        design = psi1(x1, order)[:, alpha[:, 0]] * psi2(x2, order)[:, alpha[:, 1]]
        kept = product[alpha[:, 0], alpha[:, 1]]
        tail_sq = float(np.sum(product[degree > order] ** 2))
        bound = _tail_bound(fit, design, kept, tail_sq, values, s)
        assert error <= bound + rounding, (order, error, bound)
        bounds.append(bound)
    # qr-gauss converges spectrally: the tail bound falls by > 1e3 per step.
    assert bounds[1] < 1e-3 * bounds[0] and bounds[2] < 1e-3 * bounds[1]


@pytest.mark.parametrize("key", ["exp-uniform", "exp-normal (lognormal)", "exp-gamma (Laplace)"])
def test_weighted_fit_beats_the_unweighted_fit(key: str) -> None:
    # The design choice of collocation.py: Gauss weights in the fit. Each fit is held to
    # its own tail bound (the weighted one's aliasing is far smaller: discrete
    # orthogonality on the Gauss rule), and the weighted fit is the more accurate.
    dist, f, m_exact, s_exact = KNOWN[key]
    reference, psi = _reference_coefficients(dist, f)
    weighted = _fit([dist], 6)
    unweighted = LSCMFit(weighted.basis, weighted.nodes)
    x = weighted.nodes[:, 0]
    tail_sq = float(np.sum(reference[7:] ** 2))
    errors = []
    for fit in (weighted, unweighted):
        c = fit.coefficients(f(x))
        errors.append(max(abs(mean(c) - m_exact), abs(std(c) - s_exact)))
        bound = _tail_bound(fit, psi(x, 6), reference[:7], tail_sq, f(x), s_exact)
        # rounding as in test_moments_converge_spectrally (21 points), times the fit's
        # condition.
        rounding = fit.condition_number * rounding_tolerance(1.2, 21 + 8)
        assert errors[-1] <= bound + rounding, (errors, bound)
    assert errors[0] < errors[1]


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
    exact = dv / (2 * np.sqrt(v))
    # Complex step has no cancellation error; what remains is the order-10 truncation.
    # The truncated fit's derivative from the reference expansions of exp(p xi) and of its
    # derivative xi exp(p xi) (each kept part plus its aliasing delta, see _tail_bound):
    # d std = sum_{k>=1} c_k c'_k / std over the fit's 11 terms.
    def fitted(g):
        reference, psi = _reference_coefficients(dist, g)
        design = psi(xi, 10)
        sqrt_w = np.sqrt(fit.weights)
        residual = g(xi) - design @ reference[:11]
        delta = np.linalg.lstsq(sqrt_w[:, None] * design, sqrt_w * residual, rcond=None)[0]
        return reference[:11] + delta

    c, c_dot = fitted(lambda x: np.exp(p * x)), fitted(lambda x: x * np.exp(p * x))
    truncated = float(c[1:] @ c_dot[1:] / np.sqrt(np.sum(c[1:] ** 2)))
    # rounding: an n_cp-term weighted sum (33 points) of 4-ulp exp values, then squares, a
    # sum and a complex sqrt, relative to the derivative's size (complex step keeps the
    # relative rounding of the real computation).
    bound = TAIL_SAFETY * abs(truncated - exact) + rounding_tolerance(abs(exact), 33 + 8)
    np.testing.assert_allclose(derivative, exact, rtol=0, atol=bound)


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
    np.testing.assert_array_equal(fit.loo_error(np.full((fit.n_cp, 3), 2.5)), 0.0)  # exact, above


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
    np.testing.assert_allclose(fit.loo_error(values), brute, rtol=1e-10)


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
    # 30-point rule integrates degree 18 exactly), so sqrt(W) A has orthonormal columns
    # up to rounding: its Gram matrix is I + E with ||E||_2 <= rounding_tolerance(1,
    # n_cp n_b) (n_b x n_b entries, each an n_cp-term sum of products of size <= 1 in
    # sum), so cond = sqrt((1 + ||E||) / (1 - ||E||)) <= (1 + ||E||) / (1 - ||E||).
    for dist in (UNIFORM, NORMAL, BETA, GAMMA):
        fit = _fit([dist], 9)
        gram_error = rounding_tolerance(1.0, fit.n_cp * fit.n_b)
        assert fit.condition_number <= (1 + gram_error) / (1 - gram_error)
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
