"""Acceptance of the gPC/LSCM engine: tip statistics against the true dynamics.

The paper's arm (configs/paper/uncertain-effort.yaml: payload U[0.5, 1.5] kg, order 5,
n_cp = 3 n_b = 18) with a fixed plan, the file's default initial plan
(`pipeline.initial_plan`: clipped inverse-dynamics torque, saturating at +-10 N m). The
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

import numpy as np
import pytest
from numpy.polynomial.hermite_e import hermegauss
from numpy.polynomial.legendre import leggauss

from motionuq.checks.montecarlo import monte_carlo, sample_parameters, true_trajectories
from motionuq.commands.convergence import convergence
from motionuq.nlp.assemble import build, initial_plan
from motionuq.planning.record import plan_record
from motionuq.spec import Problem, UncertainParameter, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"

LENGTH = UncertainParameter("links.1.length", "normal", {"mean": 1.0, "std": 0.02})
START_ANGLE = UncertainParameter("q0.0", "uniform", {"low": 0.50, "high": 0.55})

# Reference rules, points per parameter. 40 Gauss-Legendre points for the payload (a
# smooth response over a 3:1 mass range): 40 vs 60 points agree to 3e-8 of the largest
# std. The other two inputs are narrow (a 2 % length std, a 0.05 rad start-angle range),
# so the response is nearly polynomial of low degree in them and 6 points integrate it:
# (40, 6) vs (60, 10) agree to 1.1e-6, (40, 6, 6) vs (50, 8, 8) to 1.1e-6 (measured when
# this test was written), two orders below the strictest check (2e-4). Isotropic rules of
# 12-15 points, by contrast, are off by 1e-4 .. 6e-4 in the payload direction.
REFERENCE_POINTS = {1: (40,), 2: (40, 6), 3: (40, 6, 6)}
# Monte Carlo sizes: 20,000 true-dynamics samples for one parameter (~10-20 s on one
# core); 5,000 for two and three, whose samples cost the same but whose tests would
# otherwise take a minute more for nothing the 1-parameter run does not show already.
MONTE_CARLO_SAMPLES = {1: 20_000, 2: 5_000, 3: 5_000}
MONTE_CARLO_SEED = 0
SE_FACTOR = 4.0

# Largest tip-std error relative to the largest reference std (the acceptance).
STD_LIMITS = {5: 5e-3, 9: 2e-4}
# Measured relative errors (mean, std) per (n_p, order) when the tolerances were last set;
# each is held to 3x its measurement (the std also to the acceptance above). The mean is
# far more accurate than the std at one parameter (2e-5 against 7e-4 at order 5).
MEASURED_ERRORS = {
    (1, 5): (2.08e-5, 7.31e-4),
    (1, 9): (2.98e-7, 4.75e-5),
    (2, 5): (2.86e-4, 1.21e-3),
    (2, 9): (3.19e-6, 8.85e-5),
    (3, 5): (1.56e-3, 3.37e-3),
    (3, 9): (9.37e-5, 1.47e-4),
}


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
def reference(n_p: int, counts: tuple[int, ...] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Tip mean and std (n_t, 2) of the true dynamics by tensor Gauss quadrature."""
    problem = case(n_p)
    counts = counts or REFERENCE_POINTS[n_p]
    rules = [_gauss_rule(p, n) for p, n in zip(problem.uncertainty.parameters, counts, strict=True)]
    theta = np.stack([g.ravel() for g in np.meshgrid(*[r[0] for r in rules], indexing="ij")], 1)
    weights = np.prod(
        np.stack([g.ravel() for g in np.meshgrid(*[r[1] for r in rules], indexing="ij")], 1), 1
    )
    built = build(problem)
    tip = true_trajectories(built, fixed_plan(), theta, built.grid).tip  # (n_quad, n_t, 2)
    mean = np.tensordot(weights, tip, axes=(0, 0))
    variance = np.tensordot(weights, (tip - mean) ** 2, axes=(0, 0))
    return mean, np.sqrt(variance)


@functools.cache
def gpc(n_p: int, order: int | None = None):
    """The gPC record (what `motionuq simulate` reports) at the problem's or a given order."""
    problem = case(n_p) if order is None else with_order(case(n_p), order)
    built = build(problem)
    return built, plan_record(built, fixed_plan(), "simulated", "test")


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


@pytest.mark.parametrize(
    ("n_p", "coarser"), [(1, (30,)), (2, (30, 4)), (3, (30, 4, 4))], ids=["1p", "2p", "3p"]
)
def test_reference_quadrature_is_converged(n_p, coarser):
    """The reference rule against a coarser one: their difference bounds the reference's
    own error far below the 2e-4 the gPC is held to (a converging Gauss rule's error
    falls geometrically, so the finer one is better still)."""
    mean, std = reference(n_p)
    coarse_mean, coarse_std = reference(n_p, coarser)
    scale = np.max(std)
    assert np.max(np.abs(mean - coarse_mean)) / scale < 2e-5
    assert np.max(np.abs(std - coarse_std)) / scale < 2e-5


# ---------------------------------------------------------------------------- quadrature


@pytest.mark.parametrize("n_p", [1, 2, 3], ids=["1p", "2p", "3p"])
@pytest.mark.parametrize("order", sorted(STD_LIMITS))
def test_gpc_statistics_converge_to_quadrature_reference(n_p, order):
    built, record = gpc(n_p, order)
    assert built.gpc.fit.n_cp == 3 * built.gpc.basis.n_b
    mean_error, std_error = relative_errors(record, *reference(n_p))
    limit = STD_LIMITS[order]
    measured_mean, measured_std = MEASURED_ERRORS[(n_p, order)]
    assert std_error < limit, f"order {order}, {n_p} parameters: tip std error {std_error:.2e}"
    assert std_error <= 3 * measured_std, f"tip std error {std_error:.2e}"
    # The mean converges faster than the std (it needs no squares of coefficients).
    assert mean_error <= 3 * measured_mean, f"tip mean error {mean_error:.2e}"


def test_convergence_study_rows_meet_the_acceptance():
    """The product's own study (`motionuq.commands.convergence`, its 40-point reference)
    reports the same: order 5 under 5e-3 and order 9 under 2e-4, errors falling."""
    rows = convergence(case(1), [3, 5, 7, 9], n_quad=40, control_points=fixed_plan())
    by_order = {row["order"]: row for row in rows}
    assert [row["n_cp"] for row in rows] == [12, 18, 24, 30]
    for order, limit in STD_LIMITS.items():
        measured_mean, measured_std = MEASURED_ERRORS[(1, order)]
        assert by_order[order]["std_error"] < limit, by_order[order]
        assert by_order[order]["std_error"] <= 3 * measured_std, by_order[order]
        assert by_order[order]["mean_error"] <= 3 * measured_mean, by_order[order]
    std_errors = [row["std_error"] for row in rows]
    assert all(b < a for a, b in itertools.pairwise(std_errors)), std_errors
    # It agrees with the independent reference of this file.
    _, std_error = relative_errors(gpc(1, 9)[1], *reference(1))
    np.testing.assert_allclose(by_order[9]["std_error"], std_error, rtol=1e-2)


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
