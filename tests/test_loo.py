"""Leave-one-out errors of the LSCM fit against brute-force refits, and their warning.

`LSCMFit.loo_error` and `planning.record.pooled_loo_error` use the hat-matrix closed form
e_k = r_k / (1 - h_kk). Here every collocation point is left out in turn, the (weighted)
least-squares problem is solved again on the others with numpy's `lstsq` (not LSCMFit),
and the left-out sample is predicted: the residual of that prediction is e_k.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from tests_support import rounding_tolerance, small_paper_problem

from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import report
from motionuq.planning.record import max_output_loo_error, plan_record, pooled_loo_error
from motionuq.planning.starts import initial_plan
from motionuq.uq import (
    JointDistribution,
    LSCMFit,
    OrthonormalBasis,
    collocation_nodes,
    make_distribution,
)

UNIFORM = make_distribution("uniform", {"low": 0.5, "high": 1.5})
NORMAL = make_distribution("normal", {"mean": 1.0, "std": 0.1})
BETA = make_distribution("beta", {"alpha": 2.0, "beta": 5.0, "low": 0.8, "high": 1.2})


def _fit(marginals, order: int, rule: str) -> LSCMFit:
    basis = OrthonormalBasis.total_degree(JointDistribution(marginals), order)
    nodes, weights = collocation_nodes(basis, 3 * basis.n_b, rule, rng=np.random.default_rng(7))
    return LSCMFit(basis, nodes, weights)


def _brute_force_residuals(fit: LSCMFit, values: np.ndarray) -> np.ndarray:
    """e_k (n_cp, ...): sample k minus its prediction by the weighted LS fit without it."""
    flat = values.reshape(fit.n_cp, -1)
    weights = np.ones(fit.n_cp) if fit.weights is None else fit.weights
    design = fit.basis.evaluate(fit.nodes)
    e = np.empty_like(flat)
    for k in range(fit.n_cp):
        keep = np.arange(fit.n_cp) != k
        root = np.sqrt(weights[keep])[:, None]
        c, *_ = np.linalg.lstsq(root * design[keep], root * flat[keep], rcond=None)
        e[k] = flat[k] - design[k] @ c
    return e.reshape(values.shape)


def _ratio(fit: LSCMFit, values: np.ndarray, e: np.ndarray, axes) -> np.ndarray:
    """sum w e^2 / sum w (v - mean_w v)^2 over `axes` (0: the samples; (0, 1): and time)."""
    w = np.ones(fit.n_cp) if fit.weights is None else fit.weights
    w = (w / w.sum()).reshape((-1,) + (1,) * (values.ndim - 1))
    centred = values - np.sum(w * values, axis=0)
    return np.sum(w * e**2, axis=axes) / np.sum(w * centred**2, axis=axes)


def _agreement(fit: LSCMFit, values: np.ndarray, e: np.ndarray, axes) -> np.ndarray:
    """Relative rounding bound on the difference of two computations of `_ratio`.

    rounding: a residual is a sample minus its fitted value, n_cp + n_b operations on
    operands of size max|v|, amplified by the fit's condition number; leaving row k out
    leaves cond <= cond(A) / sqrt(1 - h_k), and e_k = r_k / (1 - h_k), so the absolute
    error of e_k is at most rounding_tolerance(max|v| cond / (1 - h)^1.5, n_cp + n_b).
    The centred values carry a weighted mean of n_cp terms. A sum of squares w x^2 with
    errors dx moves by 2 sum w |x| dx, so the ratio's relative error is at most
    2 de sum w|e| / sum w e^2 + 2 dc sum w|c| / sum w c^2, for each of the two
    computations (hence a factor 2)."""
    w = np.ones(fit.n_cp) if fit.weights is None else fit.weights
    w = (w / w.sum()).reshape((-1,) + (1,) * (values.ndim - 1))
    centred = values - np.sum(w * values, axis=0)
    size = np.max(np.abs(values), axis=axes)
    amplification = fit.condition_number / (1.0 - np.max(fit.leverage)) ** 1.5
    de = rounding_tolerance(1.0, fit.n_cp + fit.n_b) * amplification * size
    dc = rounding_tolerance(1.0, fit.n_cp + 1) * size
    relative_e = np.sum(w * np.abs(e), axis=axes) / np.sum(w * e**2, axis=axes)
    relative_c = np.sum(w * np.abs(centred), axis=axes) / np.sum(w * centred**2, axis=axes)
    return 2.0 * (2.0 * de * relative_e + 2.0 * dc * relative_c)


def _assert_relative(actual, desired, bound) -> None:
    """|actual - desired| < bound |desired| elementwise (bound an array, unlike rtol)."""
    np.testing.assert_array_less(np.abs(actual - desired), bound * np.abs(desired))


CASES = [
    ([UNIFORM], 4, "gauss"),  # weighted (Gauss-Legendre weights), the product's 1-D fit
    ([NORMAL], 4, "gauss"),  # weighted, very unequal weights (Gauss-Hermite)
    ([UNIFORM, NORMAL], 3, "qr-gauss"),  # weighted, several dimensions
    ([UNIFORM, NORMAL, BETA], 2, "sobol"),  # unweighted
]


@pytest.mark.parametrize(("marginals", "order", "rule"), CASES,
                         ids=["gauss-uniform", "gauss-normal", "qr-gauss", "sobol"])  # fmt: skip
def test_loo_error_equals_brute_force_refits(marginals, order, rule):
    fit = _fit(marginals, order, rule)
    assert (fit.weights is None) == (rule == "sobol")
    xi = fit.nodes
    values = np.stack([np.exp(xi.sum(axis=1)), np.sin(3 * xi[:, 0]), np.cos(xi[:, -1]) ** 3], 1)
    e = _brute_force_residuals(fit, values)
    brute = _ratio(fit, values, e, 0)
    assert np.all(brute > 1e-8)  # not representable: the errors are not rounding
    # One quantity two ways, through well conditioned factorisations (cond <= 2.3 here).
    # rounding: `_agreement` (measured relative differences 1e-16 .. 8e-13, the largest for
    # the gauss-uniform exp, whose LOO error of 5.5e-7 comes from residuals cancelling to
    # 1e-3.5 of the spread; the bound is 1e-12 .. 6e-9).
    _assert_relative(fit.loo_error(values), brute, _agreement(fit, values, e, 0))


@pytest.mark.parametrize(("marginals", "order", "rule"), CASES,
                         ids=["gauss-uniform", "gauss-normal", "qr-gauss", "sobol"])  # fmt: skip
def test_pooled_loo_error_equals_brute_force_refits(marginals, order, rule):
    """Pooled over time: sum_t sum_k w_k e_kt^2 / sum_t sum_k w_k (v_kt - mean_w v_t)^2,
    one number per state, broadcast along time. Both outputs are constant at t = 0 on
    purpose (a start pose every sample shares)."""
    fit = _fit(marginals, order, rule)
    xi = fit.nodes
    t = np.linspace(0.0, 1.0, 7)
    values = np.stack(
        [np.exp(t[None, :] * xi[:, :1]), 1.0 + t[None, :] ** 2 * np.sin(2 * xi[:, -1:])], axis=2
    )  # (n_cp, n_t, 2)
    e = _brute_force_residuals(fit, values)
    brute = _ratio(fit, values, e, (0, 1))
    pooled = pooled_loo_error(fit, values)
    assert pooled.shape == (7, 2)
    # identity: one pooled value per state, copied along time.
    np.testing.assert_array_equal(pooled, np.broadcast_to(pooled[0], (7, 2)))  # identity, above
    # rounding: `_agreement` (measured relative differences <= 6e-13, gauss-uniform with
    # LOO 2.8e-7).
    _assert_relative(pooled[0], brute, _agreement(fit, values, e, (0, 1)))
    # t = 0 has no spread (every sample is 1): per time its ratio is rounding over
    # rounding (inf or ~1e2 measured); pooled it adds nothing, and the result is finite.
    assert np.all(np.isfinite(pooled)) and np.all(pooled > 0)


@functools.cache
def _paper_case():
    built = build(small_paper_problem())
    plan = initial_plan(built)
    problem = planning_problem(built)
    outputs = problem.formulation.outputs(plan)
    record = plan_record(built, plan, "simulated", "test", problem=problem)
    return built, outputs, record


def test_pooled_loo_of_the_paper_states_equals_brute_force():
    """On what a result file stores: the small paper problem's states (order 2, 9
    collocation points, Gauss-Legendre weights) under its default plan."""
    built, outputs, record = _paper_case()
    fit = built.gpc.fit
    states = np.asarray(outputs.states)
    e = _brute_force_residuals(fit, states)
    brute = _ratio(fit, states, e, (0, 1))
    # rounding: `_agreement` (measured relative difference <= 4e-15, LOO errors
    # 0.0045 .. 0.32; the bound is 1e-11 .. 6e-11).
    agreement = _agreement(fit, states, e, (0, 1))
    _assert_relative(pooled_loo_error(fit, states)[0], brute, agreement)
    _assert_relative(record.gpc.loo_error[0], brute, agreement)
    top = int(np.argmax(brute))
    assert record.attrs["max_loo_error"] == pytest.approx(brute[top], rel=agreement[top])
    # The outputs' maximum covers the tip and the distances too, so it is at least that.
    # identity: the record's attribute is this same max_output_loo_error on the same
    # outputs, and its states' pooled errors are the same pooled_loo_error of the same
    # states, so the maximum over the superset is >= exactly.
    worst = max_output_loo_error(fit, outputs)
    assert worst == record.attrs["max_loo_error_outputs"] >= record.attrs["max_loo_error"]
    tip = np.asarray(outputs.tip)
    tip_e = _brute_force_residuals(fit, tip)
    tip_brute = _ratio(fit, tip, tip_e, (0, 1))
    # An exact bound (a maximum over a superset) against the brute force: rounding of
    # both computations, `_agreement`.
    tip_top = int(np.argmax(tip_brute))
    assert worst >= tip_brute[tip_top] * (1 - _agreement(fit, tip, tip_e, (0, 1))[tip_top])


# ---------------------------------------------------------------------------- the warning


def _with_loo(record, value: float, **attrs):
    return dataclasses.replace(
        record, attrs={**record.attrs, "max_loo_error": value, "loo_reliable": True, **attrs}
    )


def test_loo_warning_shows_above_the_threshold_only():
    _, _, record = _paper_case()
    limit = report.LOO_WARNING
    above = report.loo_warnings(_with_loo(record, limit * 1.01))
    assert len(above) == 1
    assert f"{limit * 1.01:.3g}" in above[0] and "raise uncertainty.order" in above[0]
    assert report.loo_warnings(_with_loo(record, limit * 0.99)) == []
    assert report.loo_warnings(_with_loo(record, limit)) == []  # "above", not "at"
    # The summary text carries it.
    assert "warning: the largest leave-one-out error" in report.plan_summary(
        _with_loo(record, limit * 2)
    )
    # A deterministic record never warns.
    assert report.loo_warnings(_with_loo(record, 10.0, deterministic=True)) == []
