"""`certify` on deterministic problems whose collisions are known in closed form.

Gravity 0 and no damping, so the motions are hand-integrable:

1. one uniform rod (mass 3 kg, length 1 m: inertia about the joint J = m l^2 / 3 = 1
   kg m^2) under a constant torque tau (every control point tau, the clamped spline
   being a partition of unity): q(t) = q0 + tau t^2 / (2 J). It swings monotonically
   towards a circle it reaches only near t_f, so the deepest penetration is at t_f;
2. a straight two-link arm spinning at a constant rate with zero torque (q2 = 0 is an
   exact solution: the centrifugal force on link 2 is along it), passing a small circle
   on link 2 between two task-grid times, at the instant of a fine-grid time.
"""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.checks.certify import FINE_FACTOR, certify
from motionuq.checks.montecarlo import true_trajectories
from motionuq.nlp.assemble import build, planning_problem
from motionuq.planning.record import plan_record
from motionuq.spec import load_problem_text

# ------------------------------------------------------------------- rounding bounds

# Both motions are polynomials of degree <= 2 in t, which every Runge-Kutta method of order
# >= 2 integrates exactly: only rounding remains (tests/README.md). A step of an s-stage
# method rounds the state (size x) in its s stage sums and its final sum: counted as
# 2 (s + 1) operations per step on x. The reference (scipy's DOP853, 12 stages, restarted
# at each of the spline's 3 knot intervals) starts every interval at a step >= 1e-6 s
# (scipy's initial-step rule) and, its error estimate being rounding only, grows it by its
# maximal factor 10 per step: <= 8 steps per 1/3 s interval, 24 in all; its dense output
# adds a degree-7 polynomial (16 operations).
REFERENCE_OPS = 3 * 8 * 2 * (12 + 1) + 16
# Link positions follow the angles with a lever arm of at most the reach (1 m the rod, 2 m
# the two-link arm); a signed distance is ~30 operations on coordinates of that size
# (forward kinematics with 4-ulp sin/cos, the projection onto a segment, a square root).
GEOMETRY_OPS = 30


def _fixed_step_ops(built) -> int:
    """Rounding operations of the planner's fixed-step propagation, as above."""
    integrator = planning_problem(built).formulation.integrator
    return integrator.n_steps * 2 * (integrator.tableau.n_stages + 1)


def _distance_rounding(reach: float, state_size: float, integration_ops: int) -> float:
    """Rounding bound [m] of a signed distance of a link of the given reach [m] whose
    angles (state of size state_size) carry the integration's rounding."""
    return reach * rounding_tolerance(state_size, integration_ops) + rounding_tolerance(
        reach, GEOMETRY_OPS
    )


# ------------------------------------------------------------------- constant torque

TAU, J, T_F, N_CTRL = 0.4, 1.0, 1.0, 6
Q_FINAL = TAU * T_F**2 / (2 * J)  # 0.2 rad at t_f, from q0 = 0
# A circle of radius R around the point at distance RHO along the direction PHI: the rod
# at angle q is RHO sin(PHI - q) from its centre (foot of the perpendicular on the rod:
# RHO cos(PHI - q) < 1 m), so the penetration at t_f is R - RHO sin(PHI - Q_FINAL).
RHO, PHI, R = 0.6, 0.3, 0.09
EXPECTED_DEPTH = R - RHO * np.sin(PHI - Q_FINAL)  # 0.0301 m
# Wall y <= 0.1 (normal (0, -1)); the tip (cos q, sin q) crosses it at q = asin 0.1.
EXPECTED_WALL = np.sin(Q_FINAL) - 0.1  # 0.0987 m

ROD = """\
name: rod
system:
  gravity: 0
  links: [{{length: 1.0, mass: 3.0}}]
task: {{duration: {t_f}, q0: [0], qf: [0], time_points: 21}}
controls: {{control_points: {n_ctrl}}}
environment:
  {environment}
"""
CENTER = [float(RHO * np.cos(PHI)), float(RHO * np.sin(PHI))]  # repr round-trips exactly
OBSTACLE = f"obstacles: [{{shape: circle, center: {CENTER!r}, radius: {R}}}]"
WALL = "wall: {point: [0, 0.1], normal: [0, -1]}"


def _rod(environment: str):
    text = ROD.format(t_f=T_F, n_ctrl=N_CTRL, environment=environment)
    return build(load_problem_text(text, "rod.yaml"))


def test_the_rod_moves_as_computed_by_hand():
    """The premise: q(t) = tau t^2 / (2 J) on the true dynamics. A quadratic in t is
    integrated exactly by DOP853, so only rounding remains."""
    built = _rod(OBSTACLE)
    plan = np.full((N_CTRL, 1), TAU)
    motion = true_trajectories(built, plan, np.empty((1, 0)), built.grid)
    # rounding: the reference's operations (above) on a state of size 0.4 (q <= 0.2 rad,
    # qd <= 0.4 rad/s).
    np.testing.assert_allclose(
        motion.states[0, :, 0],
        TAU * built.grid**2 / (2 * J),
        rtol=0,
        atol=rounding_tolerance(0.4, REFERENCE_OPS),
    )


@pytest.mark.parametrize(
    ("environment", "expected"),
    [(OBSTACLE, EXPECTED_DEPTH), (WALL, EXPECTED_WALL)],
    ids=["obstacle", "wall"],
)
def test_certify_reports_the_known_penetration_depth(environment, expected):
    built = _rod(environment)
    assert not built.is_uncertain
    result = certify(built, np.full((N_CTRL, 1), TAU), n_samples=50, seed=1)
    # The deterministic problem has the nominal system only.
    assert (result.systems, result.random_systems, result.support_grid_systems) == (1, 1, 0)
    assert result.fine_grid_points == FINE_FACTOR * 20 + 1
    assert result.share_violating == 1.0 and result.share_violating_beyond_tolerance == 1.0
    assert result.worst_parameters == {}
    assert result.torque_violation == -np.inf  # no limits
    # The motion is exact to rounding (above), so is the depth: rounding of the angle
    # (state size 0.4) moved by the 1 m rod, and of the geometry on 1 m coordinates.
    np.testing.assert_allclose(
        result.worst_violation, expected, rtol=0, atol=_distance_rounding(1.0, 0.4, REFERENCE_OPS)
    )


def test_the_rod_clear_of_the_obstacle_certifies_clean():
    """Half the torque: q(t_f) = 0.1 rad, the rod stays RHO sin(0.2) - R = 0.029 m clear:
    no violation, and the worst 'violation' is minus that clearance."""
    built = _rod(OBSTACLE)
    result = certify(built, np.full((N_CTRL, 1), TAU / 2), n_samples=50, seed=1)
    assert result.share_violating == 0.0
    # rounding: as above.
    np.testing.assert_allclose(
        result.worst_violation,
        -(RHO * np.sin(PHI - Q_FINAL / 2) - R),
        rtol=0,
        atol=_distance_rounding(1.0, 0.4, REFERENCE_OPS),
    )


# ------------------------------------------------------------------- between grid times

OMEGA, SPIN_T_F, TASK_POINTS = 1.0, 1.0, 11  # task grid every 0.1 s = 0.1 rad
# The circle sits on link 2 (1.5 m out) at the angle the arm has at t = 0.55 s, midway
# between task times 0.5 and 0.6 s and exactly on the fine grid (every 0.01 s).
SPIN_PHI, SPIN_RHO, SPIN_R = 0.55, 1.5, 0.05
# At the nearest task times the arm is 0.05 rad off: 1.5 sin(0.05) - 0.05 = 0.025 m clear.
TASK_CLEARANCE = SPIN_RHO * np.sin(0.05) - SPIN_R

SPIN = f"""\
name: spin
system:
  gravity: 0
  links: [{{length: 1.0, mass: 1.0}}, {{length: 1.0, mass: 1.0}}]
task: {{duration: {SPIN_T_F}, q0: [0, 0], qd0: [{OMEGA}, 0], qf: [1, 0],
        qdf: [{OMEGA}, 0], time_points: {TASK_POINTS}}}
controls: {{control_points: 6}}
environment:
  obstacles: [{{shape: circle, center: [{float(SPIN_RHO * np.cos(SPIN_PHI))!r},
               {float(SPIN_RHO * np.sin(SPIN_PHI))!r}], radius: {SPIN_R}}}]
"""


def test_a_collision_between_task_grid_times_is_reported():
    built = build(load_problem_text(SPIN, "spin.yaml"))
    plan = np.zeros((6, 2))
    # The task grid sees a clear plan: the planner's statistics (fixed-step integrator)
    # and the true dynamics on the task grid agree that the closest approach is 0.025 m.
    record = plan_record(built, plan, "simulated", "test")
    task_truth = built.environment.obstacle_distances(
        true_trajectories(built, plan, np.empty((1, 0)), built.grid).points
    )
    # Rotation at a constant rate (q linear in t) is integrated exactly by both
    # integrators: rounding only, of angles and rates of size 1 (q1 <= 1 rad, qd1 = 1
    # rad/s) moved by the 2 m arm, then of the geometry on 2 m coordinates.
    np.testing.assert_allclose(
        record.constraints["min_obstacle_statistic"],
        TASK_CLEARANCE,
        rtol=0,
        atol=_distance_rounding(2.0, 1.0, _fixed_step_ops(built)),
    )
    np.testing.assert_allclose(
        np.min(task_truth), TASK_CLEARANCE, rtol=0, atol=_distance_rounding(2.0, 1.0, REFERENCE_OPS)
    )
    assert np.min(task_truth[..., 0, :]) > 0.3  # link 1 never comes near
    # certify's 10x finer grid lands on t = 0.55 s: link 2 through the centre, depth r.
    result = certify(built, plan, n_samples=50, seed=1)
    assert result.fine_grid_points == FINE_FACTOR * (TASK_POINTS - 1) + 1
    assert result.share_violating == 1.0
    # rounding: the reference's, as for the task grid above.
    np.testing.assert_allclose(
        result.worst_violation, SPIN_R, rtol=0, atol=_distance_rounding(2.0, 1.0, REFERENCE_OPS)
    )
