"""Joint limits of a position-controlled path (inverse formulation) on its convex hull.

A clamped B-spline lies in the convex hull of its control points, and its derivative is
the B-spline of degree p - 1 whose control points are p (P_{i+1} - P_i) / (t_{i+p+1} -
t_{i+1}): bounds on both sets bound q(t) and qd(t) at every instant (docs/method.md,
"Joint limits"). Held here to independent references: scipy's BSpline and its
`derivative()` (de Boor's differentiation of the knot vector, not the planner's map),
central differences, the URDF read by Pinocchio (`robots_support.IndependentRobot`), and
the path evaluated by scipy at 10,000 instants.
"""

from __future__ import annotations

import numpy as np
import pytest
from robots_support import IndependentRobot
from scipy.interpolate import BSpline
from tests_support import ROOT, rounding_tolerance

from motionuq.checks import certify as certify_module
from motionuq.checks.certify import RESOLUTION, certify
from motionuq.nlp import inverse
from motionuq.nlp.assemble import build, planning_problem
from motionuq.nlp.joint_path import velocity_map
from motionuq.nlp.splines import ClampedSpline
from motionuq.planning.planner import plan
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
PANDA = ROOT / "configs" / "robots" / "panda-table.yaml"
FAST = ("task.duration=0.8", "task.time_points=11", "uncertainty.order=1",
        "formulation=inverse")  # fmt: skip
# The Panda example (inverse, payload mass U[0.5, 2.5] kg) in sigma mode on a coarse grid
# of 13 times (12 path control points, order 1: the torques are affine in the mass). The
# grid-only rows let its least-effort path run joints past their rate limits between
# grid times (measured 0.55 rad/s over, and 3.4 mrad past a position limit).
COARSE_PANDA = ("constraints.mode=sigma", "uncertainty.order=1", "task.time_points=13")
INSTANTS = 10_000


def _derivative_coefficients(spline: BSpline) -> np.ndarray:
    """scipy's control points of the derivative spline (its c is padded with zeros to the
    length of the parent's: only len(t) - k - 1 of them are coefficients)."""
    rate = spline.derivative()
    return rate.c[: len(rate.t) - rate.k - 1]


# ---------------------------------------------------------------------------- closed form


@pytest.mark.parametrize(("degree", "n_ctrl", "duration"), [(2, 5, 1.0), (3, 12, 2.0),
                                                            (5, 9, 0.7)])  # fmt: skip
def test_velocity_map_is_the_derivative_splines_control_points(degree, n_ctrl, duration):
    """D @ P against scipy's own derivative of the spline, and the derivative spline (on
    its own knots) against the path's rate at 10,000 instants. Rounding: each V_i is a
    difference of two control points of size ~1 times p / (knot spacing) <= 5 / 0.1 = 50
    /s, in a few operations in either code: 4u x 8 ops x 50."""
    spline = ClampedSpline(duration, degree, n_ctrl)
    points = np.random.default_rng(degree).normal(size=(n_ctrl, 3))
    curve = spline.spline(points)
    expected = _derivative_coefficients(curve)
    found = velocity_map(spline) @ points
    assert found.shape == (n_ctrl - 1, 3) == expected.shape
    tolerance = rounding_tolerance(50.0, 8)
    np.testing.assert_allclose(found, expected, rtol=0, atol=tolerance)
    # The rate is the degree p - 1 spline of these control points on the inner knots.
    times = np.linspace(0.0, duration, INSTANTS)
    rate = BSpline(spline.knots[1:-1], found, degree - 1)(times)
    # de Boor sums p terms of size 50 in both: 4u x 16 ops x 50 per value.
    np.testing.assert_allclose(rate, curve.derivative()(times), rtol=0,
                               atol=rounding_tolerance(50.0, 16))  # fmt: skip


def _arm(*overrides: str):
    built = build(load_problem(TEST_ARM, overrides=(*FAST, *overrides)))
    problem = planning_problem(built)
    cp = initial_plan(built)
    # A plan off the symmetric start: its interior control points moved by up to 0.3 rad.
    x = problem.formulation.decision_of(cp)
    x = x + np.random.default_rng(7).uniform(-0.3, 0.3, x.size)
    return built, problem, problem.formulation.plan_of(x)


def test_row_jacobian_is_constant_and_matches_central_differences():
    """The rows are linear in the decision: their Jacobian is the same at two plans and
    equals central differences, whose truncation error is 0 (f''' = 0) and whose
    rounding is u |f| / h with |f| <= 50 (a rate row) and h = 1e-3: 1.1e-11, held at
    4u x 4 ops x 50 / h."""
    built, problem, cp = _arm()
    evaluation = problem.evaluate(cp, with_gradient=True)
    rows = evaluation.joint_rows
    jacobian = evaluation.inequality_jacobian[rows]
    other = problem.evaluate(initial_plan(built), with_gradient=True)
    # identity: the constant Jacobian, the same cached arrays at both plans.
    np.testing.assert_array_equal(  # identity, above
        other.inequality_jacobian[other.joint_rows], jacobian
    )
    h = 1e-3
    x = problem.formulation.decision_of(cp)
    numeric = np.empty_like(jacobian)
    for d in range(problem.n_x):
        step = np.zeros(problem.n_x)
        step[d] = h
        plus = problem.evaluate(problem.formulation.plan_of(x + step)).inequality[rows]
        minus = problem.evaluate(problem.formulation.plan_of(x - step)).inequality[rows]
        numeric[:, d] = (plus - minus) / (2 * h)
    assert np.max(np.abs(jacobian)) > 1.0  # the rate rows: p / (knot spacing) per rad
    np.testing.assert_allclose(jacobian, numeric, rtol=0,
                               atol=4 * 2.2e-16 * 4 * 50.0 / h)  # fmt: skip
    # Every row depends on at most the free control points it names: the position rows
    # of the fixed P_1 and P_{n-2} have a zero gradient.
    n_ctrl, n = built.spline.n_ctrl, problem.n_joints
    lower = jacobian[: (n_ctrl - 2) * n].reshape(n_ctrl - 2, n, -1)
    # exact: structural zeros (no arithmetic reaches these entries).
    np.testing.assert_array_equal(lower[[0, -1]], 0.0)  # exact, above


def test_a_closed_loop_has_hull_rows_and_keeps_its_grid_rows():
    """The closed loop plans a joint path (its reference): the path's hull rows, as the
    inverse formulation's; its states are the tracked motion, uncertain (its tracking
    deviation), so the statistical rows on the grid stay too, after them (4 blocks x 2
    joints x 10 times after 0). The hull rows equal the inverse formulation's of the same
    plan, and the scale vector has one entry a row."""
    overrides = (*FAST, "controller={kind: pd}")
    built = build(load_problem(TEST_ARM, overrides=overrides))
    assert built.is_closed_loop
    problem = planning_problem(built)
    assert problem.hull_limits and problem.grid_limits
    plan = initial_plan(built)
    evaluation = problem.evaluate(plan)
    rows = evaluation.inequality[evaluation.joint_rows]
    n_ctrl, n = built.spline.n_ctrl, problem.n_joints
    n_hull = 2 * (n_ctrl - 2) * n + 2 * (n_ctrl - 3) * n
    assert rows.size == n_hull + 4 * 2 * 10
    assert problem.joint_row_scale().size == rows.size
    inverse_built = build(load_problem(TEST_ARM, overrides=FAST))
    assert not inverse_built.is_closed_loop
    inverse = planning_problem(inverse_built)
    assert inverse.hull_limits and not inverse.grid_limits
    inverse_evaluation = inverse.evaluate(plan)
    hull = inverse_evaluation.inequality[inverse_evaluation.joint_rows]
    # identity: the same hull rows (one JointPath.hull of the same plan and knots).
    np.testing.assert_array_equal(rows[:n_hull], hull)  # identity, above


# ---------------------------------------------------------------------------- a solve


def _excess(robot: IndependentRobot, built, control_points) -> tuple[float, float]:
    """Largest excess over the position and over the rate limits [rad, rad/s] of the
    stored path, by scipy's BSpline on INSTANTS instants of [0, t_f]."""
    spline = BSpline(built.spline.knots, control_points, built.spline.degree)
    times = np.linspace(0.0, built.duration, INSTANTS)
    q, qd = spline(times), spline.derivative()(times)
    position = np.max(np.maximum(robot.lower - q, q - robot.upper))
    return float(position), float(np.max(np.abs(qd) - robot.velocity))


def test_a_sigma_solve_keeps_the_limits_at_every_instant(monkeypatch):
    """The Panda example in sigma mode on a coarse grid: with the grid-only rows (what the
    inverse formulation had, still the closed loop's) the converged path runs past a rate
    limit between grid times, and certify counts every system broken; with the hull rows
    the path keeps every limit at 10,000 instants to certify's RESOLUTION, and certify's
    share beyond a joint limit is 0. The grid-row plan is `not-certified` (a hard limit),
    the hull-row plan `converged`."""
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 4)
    problem = load_problem(PANDA, overrides=COARSE_PANDA)
    robot = IndependentRobot(problem)
    built = build(problem)
    outcomes = {}
    for hull in (False, True):
        # The grid rows before the hull rows: one or the other.
        monkeypatch.setattr(inverse.InverseFormulation, "joint_limits_on_hull", hull)
        monkeypatch.setattr(inverse.InverseFormulation, "joint_limits_on_grid", not hull)
        result = plan(built).result
        # A path past a hard limit is never converged (SPEC): the grid-row path is checked
        # on certify's check grid and found past a rate limit.
        assert result.status == ("converged" if hull else "not-certified"), result.message
        assert hull or "leaves a joint position or velocity limit" in result.message
        outcomes[hull] = result
    # Grid rows: within the limits at the grid times, past them in between.
    grid = outcomes[False]
    spline = BSpline(built.spline.knots, grid.control_points, built.spline.degree)
    on_grid = np.abs(spline.derivative()(built.grid)) - robot.velocity
    assert np.max(on_grid) <= 1e-6  # SLSQP's feasibility on rows scaled by ~2 rad/s
    position, rate = _excess(robot, built, grid.control_points)
    assert rate > 0.1
    passed = certify(built, grid.control_points, n_samples=4, seed=1)
    assert passed.share_joint_limit_exceeding == 1.0
    # Hull rows: within at every instant, to certify's resolution; certify agrees.
    hull = outcomes[True]
    position, rate = _excess(robot, built, hull.control_points)
    assert position <= RESOLUTION and rate <= RESOLUTION, (position, rate)
    checked = certify(built, hull.control_points, n_samples=4, seed=1)
    assert checked.share_joint_limit_exceeding == 0.0
    assert checked.joint_limit_violation <= RESOLUTION
    # The price of the exact bound: a larger effort than the grid-only plan's.
    assert hull.evaluation.terms["effort"] > grid.evaluation.terms["effort"]
