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
from tests_support import PAPER, SMALL

from motionuq.checks.certify import torque_rounding
from motionuq.nlp.assemble import build, initial_plan, planning_problem, torque_bounds
from motionuq.planning.planner import plan
from motionuq.planning.slsqp import FEASIBILITY_TOLERANCE, _Scaled, natural_objective_scale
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


# Measured max |analytic - central difference| relative to max |central difference| at
# STEP 1e-5 (the objective's is rounding; the constraints' truncation ~STEP^2: at 1e-4 the
# inequality rows differ by 3e-7 .. 7e-7, at 1e-6 cancellation takes over); each is held
# to 3x. A wrong scale factor would be off by order one.
MEASURED = {
    PER_JOINT: {"jac": 3.98e-11, "ineq": 3.51e-9, "eq": 2.94e-10},
    HALF_OPEN: {"jac": 1.71e-11, "ineq": 6.83e-9, "eq": 1.95e-10},
}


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
    for name, function in values.items():
        columns = []
        for d in range(len(x)):
            step = np.zeros_like(x)
            step[d] = STEP
            columns.append((function(x + step) - function(x - step)) / (2 * STEP))
        central = np.stack(columns, axis=-1)
        scale = float(np.max(np.abs(central)))
        assert scale > 0.1  # the scaled derivatives are of order one
        error = float(np.max(np.abs(analytic[name] - central))) / scale
        assert error <= 3 * MEASURED[limits][name], (name, error)


def test_the_scaled_values_are_the_physical_ones_rescaled():
    scaled, x = _scaled(PER_JOINT)
    evaluation = scaled.problem.evaluate(scaled.plan(x), with_gradient=True)
    # identity: the plan is x times the joint's scale, one correctly rounded product of
    # the same two doubles on either side, then a reshape.
    np.testing.assert_array_equal(scaled.plan(x)[0], x[:2] * [12.0, 8.0])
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
    np.testing.assert_array_equal(built.torque_limits[0], low)
    np.testing.assert_array_equal(built.torque_limits[1], high)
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
    assert np.isclose(np.max(np.abs(points[:, 0])), 12.0, rtol=0, atol=1e-9)
    assert np.isclose(np.max(np.abs(points[:, 1])), 8.0, rtol=0, atol=1e-9)


def test_solve_with_an_unbounded_joint():
    """Shoulder unbounded, elbow +-5 N m: converges, the elbow at its limit, the shoulder
    beyond any limit the other joint has (measured: -20.1 .. 23.2 N m; 0.6 s)."""
    points = _check_solve(HALF_OPEN, np.array([-np.inf, -5.0]), np.array([np.inf, 5.0]))
    assert np.isclose(np.max(np.abs(points[:, 1])), 5.0, rtol=0, atol=1e-9)
    assert np.max(np.abs(points[:, 0])) > 10.0
