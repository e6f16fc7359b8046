"""SLSQP's scaled problem (`planning.slsqp._Scaled`) and solves under per-joint and
unbounded torque limits.

SLSQP sees x = P / tau_scale_j, the objective over its typical magnitude and distances
over a tenth of the reach; the Jacobians it gets are the physical ones times the chain-rule
factors. Here they are checked against central differences of the scaled values
themselves, so a wrong or missing factor (or a joint order mixed up between the scale
vector and the variables) shows. The problem is the small paper problem (order 2, 41 grid
times, 8 control points per joint: 16 variables, 160 inequality rows, 4 equality rows).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from tests_support import PAPER, SMALL, rounding_tolerance

from motionuq.checks.certify import torque_rounding
from motionuq.nlp.assemble import build, planning_problem, torque_bounds
from motionuq.planning.planner import plan
from motionuq.planning.slsqp import FEASIBILITY_TOLERANCE, _Scaled, natural_objective_scale
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

PER_JOINT = "controls.torque_limits=[[-12, 12], [-8, 8]]"
HALF_OPEN = "controls.torque_limits=[[-.inf, .inf], [-5, 5]]"
STEP = 1e-5  # in the scaled variables, which are of order one


@functools.cache
def _built(limits: str):
    return build(load_problem(PAPER, overrides=(*SMALL, limits)))


def _scaled(limits: str) -> tuple[_Scaled, np.ndarray]:
    """The scaled problem as `slsqp.run_slsqp` sets it up, and a point x (a perturbed default
    plan, inside the limits) in its variables."""
    built = _built(limits)
    problem = planning_problem(built)
    low, high = torque_bounds(built.problem)
    plan0 = initial_plan(built)
    rng = np.random.default_rng(0)
    points = np.clip(plan0 + rng.uniform(-1.0, 1.0, plan0.shape), low, high)
    joint_scale = np.maximum(np.abs(low), np.abs(high))
    fallback = max(1.0, float(np.max(np.abs(points))))
    joint_scale = np.where(np.isfinite(joint_scale) & (joint_scale > 0), joint_scale, fallback)
    reach = problem.formulation.model.reach
    scaled = _Scaled(problem, np.tile(joint_scale, points.shape[0]), 0.1 * reach, points.shape)
    scaled.objective_scale = natural_objective_scale(problem, joint_scale, reach)
    return scaled, points.ravel() / scaled.torque_scale


@pytest.mark.parametrize("limits", [PER_JOINT, HALF_OPEN], ids=["per-joint", "half-open"])
def test_scaled_jacobians_match_central_differences_of_the_scaled_values(limits):
    scaled, x = _scaled(limits)
    assert len(set(scaled.torque_scale[:2])) == 2  # the two joints are scaled differently
    analytic = {"jac": scaled.jac(x), "ineq": scaled.ineq_jac(x), "eq": scaled.eq_jac(x)}
    assert analytic["jac"].shape == (16,)
    assert analytic["ineq"].shape[1] == analytic["eq"].shape[1] == 16
    assert analytic["ineq"].shape[0] > 0 and analytic["eq"].shape[0] == 4
    scaled.eager_gradients = False  # values only from here on
    values = {"jac": scaled.fun, "ineq": scaled.ineq, "eq": scaled.eq}
    # Central differences at STEP and 2 STEP (all three functions at each point: one
    # propagation each). Their error is the truncation h^2 f^(3) / 6 plus the rounding
    # noise of the values, u_f |f| / h. The truncation of the STEP one is (D(2h) - D(h)) / 3
    # to leading order (Richardson: D(h) - f' = c h^2 + O(h^4)), held with safety 2.
    # The values' rounding u_f |f|: the constraints are the end of the propagation,
    # n_steps Runge-Kutta steps of s + 2 rounded operations on the state
    # (the count of integration_bounds.stepping_rounding, on |f|; it dominates the moments
    # and clearances after it); the effort objective is the torque on the n_t grid times
    # (an n_ctrl-term product sum each) squared and summed, 2 n_ctrl + 3 n_t operations.
    # Two values per difference over 2h: u_f |f| / h. A wrong scale factor, or a joint's
    # scale applied to the other, is off by order one.
    central = {}
    for step in (STEP, 2 * STEP):
        columns = {name: [] for name in values}
        for d in range(len(x)):
            shift = np.zeros_like(x)
            shift[d] = step
            plus = {name: np.asarray(function(x + shift)) for name, function in values.items()}
            minus = {name: np.asarray(function(x - shift)) for name, function in values.items()}
            for name in values:
                columns[name].append((plus[name] - minus[name]) / (2 * step))
        central[step] = {name: np.stack(columns[name], axis=-1) for name in values}
    formulation = scaled.problem.formulation
    integrator = formulation.integrator
    operations = {
        "jac": 2 * formulation.spline.n_ctrl + 3 * len(formulation.grid),
        "ineq": integrator.n_steps * (integrator.tableau.n_stages + 2),
        "eq": integrator.n_steps * (integrator.tableau.n_stages + 2),
    }
    for name, function in values.items():
        fine, coarse = central[STEP][name], central[2 * STEP][name]
        scale = float(np.max(np.abs(fine)))
        assert scale > 0.1  # the scaled derivatives are of order one
        truncation = float(np.max(np.abs(coarse - fine))) / 3
        size = float(np.max(np.abs(function(x))))
        noise = rounding_tolerance(size, operations[name]) / STEP
        error = float(np.max(np.abs(analytic[name] - fine)))
        assert error <= 2 * truncation + noise, (name, error, truncation, noise)


def test_the_scaled_values_are_the_physical_ones_rescaled():
    scaled, x = _scaled(PER_JOINT)
    evaluation = scaled.problem.evaluate(scaled.plan(x), with_gradient=True)
    # identity: the plan is x times the joint's scale, one correctly rounded product of
    # the same two doubles on either side, then a reshape.
    np.testing.assert_array_equal(scaled.plan(x)[0], x[:2] * [12.0, 8.0])  # identity, above
    # identity: with eager_gradients on, fun / ineq / eq evaluate the same plan with
    # gradients, the same path as `evaluation` above, then divide by the same scales (the
    # forward problem has no torque or joint rows: every row's scale is length_scale).
    assert scaled.fun(x) == evaluation.total / scaled.objective_scale
    # identity: as for fun.
    np.testing.assert_array_equal(scaled.ineq(x), evaluation.inequality / scaled.length_scale)
    np.testing.assert_array_equal(scaled.eq(x), evaluation.equality)  # identity: as for fun


def _check_solve(limits: str, low: np.ndarray, high: np.ndarray):
    built = _built(limits)
    # exact: the limits are the override's literals, parsed with no arithmetic.
    np.testing.assert_array_equal(built.torque_limits[0], low)  # exact, above
    np.testing.assert_array_equal(built.torque_limits[1], high)  # exact, above
    result = plan(built).result
    assert result.status == "converged", result.message
    assert result.max_violation <= FEASIBILITY_TOLERANCE
    points = result.control_points
    # exact: run_slsqp clips the solution to the limits (np.clip), no rounding after it.
    assert np.all(points >= low) and np.all(points <= high)
    # The spline between the control points (convex hull) on a fine grid: within the
    # limits up to rounding.
    torque = built.spline.spline(points)(np.linspace(0.0, built.duration, 2001))
    slack = torque_rounding(low, high)
    assert np.all(torque >= low - slack) and np.all(torque <= high + slack)
    return points


def test_solve_with_per_joint_torque_limits():
    """Shoulder +-12, elbow +-8 N m: converges with both limits active (the unbounded
    optimum needs -13 .. 12 and -6.4 .. 14.9 N m; measured 0.5 s)."""
    points = _check_solve(PER_JOINT, np.array([-12.0, -8.0]), np.array([12.0, 8.0]))
    _assert_at_limit(points[:, 0], 12.0)
    _assert_at_limit(points[:, 1], 8.0)


def _assert_at_limit(points: np.ndarray, limit: float) -> None:
    """An active limit is reached. SLSQP stops when the objective changes by less than
    ftol = 1e-8 (of the scaled objective, O(1)); on a quadratic of unit curvature in scaled
    units (|x| <= 1 at the bound) a variable held delta inside the bound leaves f higher by
    ~delta^2, so delta <~ sqrt(ftol) = 1e-4 of the limit, whether or not its last line search
    took a full step. The unbounded optimum lies >= 1 N m beyond every limit here, far
    beyond that: the test tells an active limit from an inactive one. max |P| <= limit is
    exact (run_slsqp clips the plan, asserted in _check_solve)."""
    reached = float(np.max(np.abs(points)))
    assert limit * (1.0 - 1e-4) <= reached <= limit, (reached, limit)


def test_solve_with_an_unbounded_joint():
    """Shoulder unbounded, elbow +-5 N m: converges, the elbow at its limit, the shoulder
    beyond any limit the other joint has (measured: -20.1 .. 23.2 N m; 0.6 s)."""
    points = _check_solve(HALF_OPEN, np.array([-np.inf, -5.0]), np.array([np.inf, 5.0]))
    _assert_at_limit(points[:, 1], 5.0)
    assert np.max(np.abs(points[:, 0])) > 10.0
