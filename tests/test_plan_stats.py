"""The result file's constraint summary reports the statistic that was constrained."""

from __future__ import annotations

import numpy as np
from tests_support import PAPER

from motionuq.checks.montecarlo import true_trajectories
from motionuq.nlp.assemble import build, initial_plan, planning_problem
from motionuq.planning.record import plan_record
from motionuq.spec import load_problem

WORST_CASE = ("constraints.mode=worst-case", "task.time_points=41", "controls.control_points=8")


def test_worst_case_mode_reports_the_worst_case_clearance() -> None:
    """min_obstacle_statistic in worst-case mode is min over the point set and the grid
    (t > 0, as constrained) of the gPC surrogate, not mean - k std. Checked against the
    true dynamics at the same 201 payloads: |min surrogate - min truth| <= |surrogate -
    truth| at the two minimisers (an exact bound, no tolerance to choose), which
    mean - k std misses by far."""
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
    surrogate = np.tensordot(basis.evaluate(points), coefficients, axes=(1, 0))[:, 1:]
    # min f - min g is bounded by |f - g| at the two minimisers: exact, nothing to tune.
    error = np.abs(surrogate - truth).reshape(-1)
    bound = max(error[np.argmin(surrogate)], error[np.argmin(truth)])
    assert abs(reported - float(np.min(truth))) <= bound
    assert np.isclose(reported, float(np.min(surrogate)), rtol=1e-12, atol=1e-15)
    sigma = float(np.min((record.obstacle_mean - record.obstacle_std)[1:]))  # k = 1
    assert abs(sigma - float(np.min(truth))) > 10 * bound
