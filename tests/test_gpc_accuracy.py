"""Acceptance of the gPC/LSCM engine: tip statistics against the true dynamics.

The paper's arm (configs/paper/uncertain-effort.yaml: payload U[0.5, 1.5] kg, order 5,
n_cp = 3 n_b = 18) with a fixed plan, the file's default initial plan
(`planning.starts.initial_plan`: clipped inverse-dynamics torque, saturating at +-10 N m). The
gPC mean and std of the tip position on the 101-point grid (what `motionuq simulate`
reports, `plan_stats.plan_record`) are checked against

1. reference statistics of the true dynamics (`montecarlo.true_trajectories`: scipy
   DOP853 at rtol 1e-10, restarted at knots) by tensor Gauss quadrature over the inputs,
   the rules built here from numpy (Gauss-Legendre, Gauss-Hermite), independent of
   `motionuq.uq`. Error: the largest over the grid and both tip coordinates, relative to
   the largest reference tip std. Order 5 must be below 5e-3, order 9 below 2e-4;
2. a Monte Carlo of the true dynamics (`montecarlo.monte_carlo`): |gPC - MC| <= 4 MC
   standard errors at every grid point, for the mean and the std of both tip
   coordinates (where the standard error is > 0).

The same with two uncertain parameters (the payload and links.1.length ~ N(1, 0.02) m)
and with three (and q0.0 ~ U[0.50, 0.55] rad).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from integration_bounds import (
    RICHARDSON_SAFETY,
    TIGHTER_RUN_FACTOR,
    richardson_error,
    stepping_rounding,
    tighter_run_error,
)
from numpy.polynomial.hermite_e import hermegauss
from numpy.polynomial.legendre import leggauss

from motionuq.checks import replay
from motionuq.checks.montecarlo import monte_carlo, sample_parameters, true_trajectories
from motionuq.commands.convergence import convergence
from motionuq.models.reference import REFERENCE_ATOL, REFERENCE_RTOL, reference_trajectory
from motionuq.nlp.assemble import build, planning_problem
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import Problem, UncertainParameter, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"

LENGTH = UncertainParameter("links.1.length", "normal", {"mean": 1.0, "std": 0.02})
START_ANGLE = UncertainParameter("q0.0", "uniform", {"low": 0.50, "high": 0.55})

# Reference rules, points per parameter. 40 Gauss-Legendre points for the payload (a
# smooth response over a 3:1 mass range), 12 Gauss-Hermite points for the length (a 2 %
# std) and 4 Gauss-Legendre points for the start angle (a 0.05 rad range: the response is
# nearly polynomial of low degree in it). Isotropic rules of 12-15 points, by contrast,
# are off by 1e-4 .. 6e-4 in the payload direction. The rule's own error is bounded in
# the test from the rule of half the points in every direction (COARSER_POINTS;
# integration_bounds: a Gauss rule of twice the points has at most 1/1.5 of the error, so
# E(rule) <= 2 |rule - half rule|).
REFERENCE_POINTS = {1: (40,), 2: (40, 12), 3: (40, 12, 4)}
COARSER_POINTS = {1: (20,), 2: (20, 6), 3: (20, 6, 2)}
# Monte Carlo sizes: 20,000 true-dynamics samples for one parameter (~10-20 s on one
# core); 5,000 for two and three, whose samples cost the same but whose tests would
# otherwise take a minute more for nothing the 1-parameter run does not show already.
MONTE_CARLO_SAMPLES = {1: 20_000, 2: 5_000, 3: 5_000}
MONTE_CARLO_SEED = 0
SE_FACTOR = 4.0

# Largest tip-std error relative to the largest reference std: the acceptance, a
# requirement on the method (order 5 and order 9 of the paper), not a measured tolerance.
STD_LIMITS = {5: 5e-3, 9: 2e-4}
# The expansion's truncation at order p is estimated from order p + HIGHER (see
# error_bounds).
HIGHER = 2


def with_order(problem: Problem, order: int) -> Problem:
    """The problem at another gPC order (as `--set uncertainty.order=N` would give)."""
    uncertainty = dataclasses.replace(problem.uncertainty, order=order)
    return dataclasses.replace(problem, uncertainty=uncertainty)


def _with_parameters(problem: Problem, *extra: UncertainParameter) -> Problem:
    uncertainty = problem.uncertainty
    uncertainty = dataclasses.replace(uncertainty, parameters=uncertainty.parameters + extra)
    return dataclasses.replace(problem, uncertainty=uncertainty)


@functools.cache
def case(n_p: int) -> Problem:
    problem = load_problem(PAPER)
    return _with_parameters(problem, *(LENGTH, START_ANGLE)[: n_p - 1])


@functools.cache
def fixed_plan() -> np.ndarray:
    return initial_plan(build(load_problem(PAPER)))


def _gauss_rule(parameter: UncertainParameter, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Physical nodes and probability weights of an n-point Gauss rule of one input."""
    p = parameter.params
    if parameter.distribution == "uniform":
        x, w = leggauss(n)
        nodes = 0.5 * (p["low"] + p["high"]) + 0.5 * (p["high"] - p["low"]) * x
    elif parameter.distribution == "normal":
        x, w = hermegauss(n)  # weight exp(-x^2 / 2): the standard normal
        nodes = p["mean"] + p["std"] * x
    else:  # pragma: no cover - only the two above are used here
        raise AssertionError(parameter.distribution)
    return nodes, w / np.sum(w)


@functools.cache
def _reference_tips(
    n_p: int, counts: tuple[int, ...], tighter: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Probability weights (n_quad,) and true tips (n_quad, n_t, 2) at the nodes of the
    tensor Gauss rule; tighter: the reference integrator at 10x tighter tolerances."""
    problem = case(n_p)
    rules = [_gauss_rule(p, n) for p, n in zip(problem.uncertainty.parameters, counts, strict=True)]
    theta = np.stack([g.ravel() for g in np.meshgrid(*[r[0] for r in rules], indexing="ij")], 1)
    weights = np.prod(
        np.stack([g.ravel() for g in np.meshgrid(*[r[1] for r in rules], indexing="ij")], 1), 1
    )
    # scipy's reference (numerics.reference), so that the tighter run below takes effect.
    numerics = dataclasses.replace(problem.numerics, reference="scipy")
    built = build(dataclasses.replace(problem, numerics=numerics))
    integrate = functools.partial(
        reference_trajectory, rtol=REFERENCE_RTOL / 10, atol=REFERENCE_ATOL / 10
    )
    with mock.patch.object(replay, "reference_trajectory", integrate if tighter else
                           reference_trajectory):  # fmt: skip
        tip = true_trajectories(built, fixed_plan(), theta, built.grid).tip
    return weights, tip


@functools.cache
def reference(n_p: int, counts: tuple[int, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Tip mean and std (n_t, 2) of the true dynamics by tensor Gauss quadrature."""
    weights, tip = _reference_tips(n_p, counts or REFERENCE_POINTS[n_p])
    mean = np.tensordot(weights, tip, axes=(0, 0))
    variance = np.tensordot(weights, (tip - mean) ** 2, axes=(0, 0))
    return mean, np.sqrt(variance)


@functools.cache
def reference_error(n_p: int) -> tuple[float, float]:
    """Bounds [m] on the reference's mean and std errors: the rule's (2 |rule - half
    rule|, see COARSER_POINTS) plus the integration's. The reference integrator (DOP853 at
    REFERENCE_RTOL) is off at every node by at most 3 |tip - tip at 10x tighter
    tolerances| (E(tight) <= 2 |loose - tight|, integration_bounds.tighter_run_error, and
    E(loose) <= |loose - tight| + E(tight)); a weighted mean, and a weighted std (the
    triangle inequality in the weighted norm, after centring), move by at most the largest
    change of a node."""
    mean, std = reference(n_p)
    coarse_mean, coarse_std = reference(n_p, COARSER_POINTS[n_p])
    _, loose = _reference_tips(n_p, REFERENCE_POINTS[n_p])
    _, tight = _reference_tips(n_p, REFERENCE_POINTS[n_p], tighter=True)
    integration = (1 + TIGHTER_RUN_FACTOR) * float(np.max(np.abs(loose - tight)))
    return (
        tighter_run_error(coarse_mean, mean) + integration,
        tighter_run_error(coarse_std, std) + integration,
    )


@functools.cache
def gpc(n_p: int, order: int | None = None, max_step: float | None = None):
    """The gPC record (what `motionuq simulate` reports) at the problem's or a given order
    (and integration step)."""
    problem = case(n_p) if order is None else with_order(case(n_p), order)
    if max_step is not None:
        numerics = dataclasses.replace(problem.numerics, max_step=max_step)
        problem = dataclasses.replace(problem, numerics=numerics)
    built = build(problem)
    return built, plan_record(built, fixed_plan(), "simulated", "test")


def _integrator(built):
    return planning_problem(built).formulation.integrator


@functools.cache
def error_bounds(n_p: int, order: int) -> tuple[float, float]:
    """Bounds on the gPC record's mean and std errors against the reference, relative to
    the largest reference std (as relative_errors):
    - the expansion's truncation (and aliasing) from order p + HIGHER: if that order has at
      most 1/1.5 of order p's error (spectral convergence, integration_bounds' assumption),
      E(p) <= |stat_p - stat_p+2| + E(p + 2) gives E(p) <= 3 |stat_p - stat_p+2|;
    - the fixed-step propagation's error (the same at both orders, so not in the above)
      by halving its step (order 8, safety 2; integration_bounds.richardson_error), plus
      its rounding over the steps;
    - the reference's own error (reference_error)."""
    built, record = gpc(n_p, order)
    _, higher = gpc(n_p, order + HIGHER)
    steps = _integrator(built).steps
    half_built, halved = gpc(n_p, order, float(np.max(steps)) / 2)
    # The longest step about halved (the integrator also stops at the grid and the knots):
    # the finer run's order-8 error is <= 0.55^8 < 1 % of the coarser's.
    assert np.max(_integrator(half_built).steps) <= 0.55 * np.max(steps)
    tableau = _integrator(built).tableau
    rounding = stepping_rounding(float(np.max(np.abs(record.tip_mean))), len(steps),
                                 tableau.n_stages)  # fmt: skip
    scale = float(np.max(reference(n_p)[1]))
    bounds = []
    for statistic, reference_part in zip(("tip_mean", "tip_std"), reference_error(n_p),
                                         strict=True):  # fmt: skip
        value = getattr(record, statistic)
        truncation = (1 + TIGHTER_RUN_FACTOR) * float(
            np.max(np.abs(value - getattr(higher, statistic)))
        )
        propagation = RICHARDSON_SAFETY * richardson_error(
            value, getattr(halved, statistic), 8
        ) + rounding
        bounds.append((truncation + propagation + reference_part) / scale)
    return bounds[0], bounds[1]


@functools.cache
def monte_carlo_stats(n_p: int):
    built, _ = gpc(n_p)
    return monte_carlo(built, fixed_plan(), MONTE_CARLO_SAMPLES[n_p], seed=MONTE_CARLO_SEED)


def relative_errors(record, ref_mean, ref_std) -> tuple[float, float]:
    scale = float(np.max(ref_std))
    return (
        float(np.max(np.abs(record.tip_mean - ref_mean)) / scale),
        float(np.max(np.abs(record.tip_std - ref_std)) / scale),
    )


# ---------------------------------------------------------------------------- setup


def test_the_paper_case_is_the_acceptance_setting():
    built, record = gpc(1)
    assert built.problem.uncertainty.paths == ("payload_mass",)
    assert built.problem.uncertainty.order == 5
    assert built.gpc.basis.n_b == 6 and built.gpc.fit.n_cp == 18
    np.testing.assert_allclose(built.gpc.theta.min(), 0.5, atol=0.05)  # spans the support
    np.testing.assert_allclose(built.gpc.theta.max(), 1.5, atol=0.05)
    assert record.tip_mean.shape == record.tip_std.shape == (101, 2)
    # The plan moves the tip and spreads it: std up to several cm (non-trivial check).
    assert float(np.max(reference(1)[1])) > 0.05


@pytest.mark.parametrize("n_p", [2, 3])
def test_the_extra_parameters_are_the_ones_asked_for(n_p):
    built, _ = gpc(n_p)
    paths = built.problem.uncertainty.paths
    assert paths == ("payload_mass", "links.1.length", "q0.0")[:n_p]
    assert [p.distribution for p in built.problem.uncertainty.parameters] == [
        "uniform", "normal", "uniform"][:n_p]  # fmt: skip


@pytest.mark.parametrize("n_p", [1, 2, 3], ids=["1p", "2p", "3p"])
def test_reference_quadrature_is_converged(n_p):
    """The reference's error bound (its rule's, from the rule of half the points, and its
    integration's) lies an order below the strictest acceptance (2e-4), so the reference
    can hold the gPC to it."""
    scale = float(np.max(reference(n_p)[1]))
    mean_error, std_error = reference_error(n_p)
    assert max(mean_error, std_error) / scale < STD_LIMITS[9] / 10


# ---------------------------------------------------------------------------- quadrature


@pytest.mark.parametrize("n_p", [1, 2, 3], ids=["1p", "2p", "3p"])
@pytest.mark.parametrize("order", sorted(STD_LIMITS))
def test_gpc_statistics_converge_to_quadrature_reference(n_p, order):
    built, record = gpc(n_p, order)
    assert built.gpc.fit.n_cp == 3 * built.gpc.basis.n_b
    mean_error, std_error = relative_errors(record, *reference(n_p))
    limit = STD_LIMITS[order]
    assert std_error < limit, f"order {order}, {n_p} parameters: tip std error {std_error:.2e}"
    # Within the error bound of the gPC and the reference (error_bounds).
    mean_bound, std_bound = error_bounds(n_p, order)
    assert std_error <= std_bound, f"tip std error {std_error:.2e} > {std_bound:.2e}"
    assert mean_error <= mean_bound, f"tip mean error {mean_error:.2e} > {mean_bound:.2e}"


def test_convergence_study_rows_meet_the_acceptance():
    """The product's own study (`motionuq.commands.convergence`, its 40-point reference)
    reports the same: order 5 under 5e-3 and order 9 under 2e-4, errors falling."""
    rows = convergence(case(1), [3, 5, 7, 9], n_quad=40, control_points=fixed_plan())
    by_order = {row["order"]: row for row in rows}
    assert [row["n_cp"] for row in rows] == [12, 18, 24, 30]
    # Its reference is a 40-point Gauss rule of the same true dynamics: the same error
    # bound as this file's (reference_error) holds for it.
    scale = float(np.max(reference(1)[1]))
    reference_std = reference_error(1)[1] / scale
    for order, limit in STD_LIMITS.items():
        mean_bound, std_bound = error_bounds(1, order)
        assert by_order[order]["std_error"] < limit, by_order[order]
        assert by_order[order]["std_error"] <= std_bound, (by_order[order], std_bound)
        assert by_order[order]["mean_error"] <= mean_bound, (by_order[order], mean_bound)
    std_errors = [row["std_error"] for row in rows]
    assert all(b < a for a, b in itertools.pairwise(std_errors)), std_errors
    # It agrees with the independent reference of this file: the two errors differ by at
    # most the two references' distance (<= both their errors; the scales differ by as
    # much, a relative change far below 1e-2 of the error itself).
    _, std_error = relative_errors(gpc(1, 9)[1], *reference(1))
    assert abs(by_order[9]["std_error"] - std_error) <= 2 * reference_std + 1e-2 * std_error


# ---------------------------------------------------------------------------- Monte Carlo


@pytest.mark.parametrize("n_p", [1, 2, 3], ids=["1p", "2p", "3p"])
@pytest.mark.parametrize("statistic", ["mean", "std"])
def test_gpc_within_four_standard_errors_of_monte_carlo(n_p, statistic):
    _, record = gpc(n_p)
    mc = monte_carlo_stats(n_p)
    assert mc.n_samples == MONTE_CARLO_SAMPLES[n_p]
    gpc_value = getattr(record, f"tip_{statistic}")
    mc_value = getattr(mc, f"tip_{statistic}")
    se = getattr(mc, f"tip_{statistic}_se")
    assert gpc_value.shape == mc_value.shape == se.shape == (101, 2)
    checked = se > 0
    # Zero standard errors only where every sample agrees (t = 0 and its neighbours,
    # where the spread is at rounding level); the check covers the rest of the grid.
    assert np.sum(checked) >= 0.9 * se.size
    ratio = np.zeros_like(se)
    ratio[checked] = np.abs(gpc_value - mc_value)[checked] / se[checked]
    worst = np.unravel_index(np.argmax(ratio), ratio.shape)
    assert ratio[worst] <= SE_FACTOR, (
        f"{n_p} parameters, tip {statistic} {'xy'[worst[1]]} at t = {record.time[worst[0]]:.3g} "
        f"s: |gPC - MC| = {abs(gpc_value - mc_value)[worst]:.3g} = {ratio[worst]:.2f} SE"
    )


def _two_pass_std_standard_error(tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sample std and its large-N standard error from centred samples (n, n_t, 2)."""
    n = tip.shape[0]
    centred = tip - tip.mean(axis=0)
    variance = np.sum(centred**2, axis=0) / (n - 1)
    m4 = np.mean(centred**4, axis=0)
    var_s = (m4 - variance**2 * (n - 3) / (n - 1)) / (4 * variance * n)
    return np.sqrt(variance), np.sqrt(np.maximum(var_s, 0.0))


def test_monte_carlo_standard_errors_are_sound_at_every_grid_point():
    """The 4-SE comparison above is only as good as the standard errors: they must match
    a two-pass computation from the same samples wherever the spread is not rounding."""
    built, _ = gpc(1)
    n = 500
    mc = monte_carlo(built, fixed_plan(), n, seed=MONTE_CARLO_SEED)
    # monte_carlo draws theta with default_rng(seed) through sample_parameters.
    theta = sample_parameters(built, n, np.random.default_rng(MONTE_CARLO_SEED))
    tip = true_trajectories(built, fixed_plan(), theta, built.grid).tip
    std, std_se = _two_pass_std_standard_error(tip)
    meaningful = std > 1e-9  # [m]; at t = 0 all samples coincide (std ~ 1e-14)
    np.testing.assert_allclose(mc.tip_std[meaningful], std[meaningful], rtol=1e-3)
    np.testing.assert_allclose(mc.tip_std_se[meaningful], std_se[meaningful], rtol=1e-2)
