"""The result file's constraint summary reports the statistic that was constrained."""

from __future__ import annotations

import numpy as np
from tests_support import PAPER, rounding_tolerance

from motionuq.checks.montecarlo import true_trajectories
from motionuq.nlp.assemble import build, planning_problem
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

WORST_CASE = ("constraints.mode=worst-case", "task.time_points=41", "controls.control_points=8")


def test_worst_case_mode_reports_the_worst_case_clearance() -> None:
    """min_obstacle_statistic in worst-case mode is min over the point set and the grid
    (t > 0, as constrained) of the gPC surrogate, not mean - k std. Checked against the
    true dynamics at the same 201 payloads: |min surrogate - min truth| <= |surrogate -
    truth| at the two minimisers (an exact bound in real arithmetic, plus the rounding of
    both sides), which mean - k std misses by far."""
    built = build(load_problem(PAPER, overrides=WORST_CASE))
    planning = planning_problem(built)
    plan = initial_plan(built)
    record = plan_record(built, plan, "simulated", "", problem=planning)
    reported = record.constraints["min_obstacle_statistic"]

    points = planning.settings.worst_case_points  # (201, 1) standard points
    basis = built.gpc.basis
    theta = basis.distribution.to_physical(points)
    joints = true_trajectories(built, plan, theta, built.grid).points
    truth = built.environment.obstacle_distances(joints)[:, 1:]  # constrained: t > 0
    outputs = planning.formulation.outputs(plan)
    coefficients = planning.coefficients(outputs.obstacles)
    psi = basis.evaluate(points)
    surrogate = np.tensordot(psi, coefficients, axes=(1, 0))[:, 1:]
    # The record evaluates the surrogate at its minimiser by another contraction (einsum
    # at one point, not tensordot over the set): each is an n_b-term sum rounded at the
    # size of sum_j |psi_j c_j|, so the two minima differ by at most twice that.
    n_b = len(coefficients)
    terms = np.tensordot(np.abs(psi), np.abs(coefficients), axes=(1, 0))[:, 1:]
    order = 2 * rounding_tolerance(float(np.max(terms)), n_b)
    assert abs(reported - float(np.min(surrogate))) <= order
    # min f - min g is bounded by |f - g| at the two minimisers: exact in real arithmetic;
    # on top, the two evaluation orders (above) and the rounding of f - g (one subtraction
    # on distances up to max |f|, |g|).
    error = np.abs(surrogate - truth).reshape(-1)
    bound = max(error[np.argmin(surrogate)], error[np.argmin(truth)])
    subtraction = rounding_tolerance(float(max(np.max(np.abs(surrogate)), np.max(np.abs(truth)))))
    assert abs(reported - float(np.min(truth))) <= bound + order + subtraction
    sigma = float(np.min((record.obstacle_mean - record.obstacle_std)[1:]))  # k = 1
    assert abs(sigma - float(np.min(truth))) > 10 * bound
