"""`certify`'s geometry for joint-path plans (`formulation: inverse`), against closed forms.

The twin of tests/test_certify_known.py for a position-controlled robot: the planned path
is what the arm does (nothing is integrated), so the path is chosen to make the geometry
hand-computable. A straight two-link arm (1 m links, q2 = 0) turns at a constant rate,
q1(t) = t rad on [0, 1] s: a clamped cubic B-spline with its control points at the
Greville abscissae of its knots is exactly linear in t (B-splines reproduce degree-one
polynomials), and its end control points are the ones the formulation fixes for q0 = 0,
qd0 = 1, qf = 1, qdf = 1. At an angle delta off the arm (|delta| small), a circle of
radius r whose centre is rho from the base is

- rho sin|delta| from link 2 when 1 <= rho cos delta <= 2 (the foot of the perpendicular
  on the link): penetration r - rho |sin delta|, deepest (r) when the arm points at it;
- |c - tip| = sqrt(rho^2 + 4 - 4 rho cos delta) from the segment when rho cos delta > 2
  (the projection is clamped at the tip): penetration r - (rho - 2) at delta = 0.

Each circle sits at the angle the arm has at a time midway between two task-grid times
(every 0.1 s) and exactly on certify's 10x finer grid (every 0.01 s), so the task grid sees
the arm 0.05 rad off and the fine grid sees the deepest point.

The shared-geometry shortcut: with no uncertain parameter that moves the geometry (here a
joint damping), `replay` places the path once and broadcasts it to every system
(`points.strides[0] == 0`) and `certify._check_chunk` measures it once. The same plan with
the geometry materialised per system (the model's `geometry_is_uncertain` patched to
True) must give the same numbers, and both the closed forms. The URDF kind likewise: the
paper arm as a URDF with one collision sphere on link 2, passing a ball between task
times (its geometry never depends on an uncertain parameter, so it always takes the
shortcut in the inverse formulation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.checks.certify import FINE_FACTOR, RESOLUTION, certify, support_grid
from motionuq.checks.montecarlo import sample_parameters
from motionuq.checks.replay import true_trajectories
from motionuq.dual import Dual
from motionuq.models.planar.model import PlanarModel
from motionuq.nlp.assemble import build
from motionuq.planning.record import plan_record
from motionuq.spec import load_problem_text

OMEGA, T_F, TASK_POINTS, N_CTRL = 1.0, 1.0, 11, 7
R = 0.05  # every circle's radius [m]
# On link 2 (1.5 m out) at the arm's angle at t = 0.55 s: depth R.
LINK = (1.5, 0.55)
# Beyond the tip (2.03 m out) at the arm's angle at t = 0.25 s: the tip dips 0.02 m in.
TIP = (2.03, 0.25)
# 2.1 m out at t = 0.75 s: the tip passes 0.05 m clear.
CLEAR = (2.1, 0.75)
DEPTH = {LINK: R, TIP: R - (2.03 - 2.0), CLEAR: R - (2.1 - 2.0)}

# Size of the operands (coordinates up to 2.1 m) times the operations from the path to a
# distance: the spline (about 20 operations), the angle's cos and sin (4 ulps each, on
# coordinates of 2 m), the segment projection and the square root (about 20): 2.1 m x
# max(1e-13, 4u x 50) = 2.1e-13 m.
DEPTH_TOLERANCE = rounding_tolerance(2.1, 50)


def _circle(rho: float, angle: float) -> str:
    # repr of a float round-trips exactly through the YAML reader.
    x, y = float(rho * np.cos(angle)), float(rho * np.sin(angle))
    return f"{{shape: circle, center: [{x!r}, {y!r}], radius: {R}}}"


def _text(circles, uncertainty: str = "", limits: str = "[-.inf, .inf]") -> str:
    obstacles = ", ".join(_circle(*c) for c in circles)
    return f"""\
name: spin-path
formulation: inverse
system:
  gravity: 0
  links: [{{length: 1.0, mass: 1.0}}, {{length: 1.0, mass: 1.0}}]
  joint_damping: [0.2, 0]
{uncertainty}task: {{duration: {T_F}, q0: [0, 0], qd0: [{OMEGA}, 0], qf: [{OMEGA * T_F}, 0],
        qdf: [{OMEGA}, 0], time_points: {TASK_POINTS}}}
controls: {{control_points: {N_CTRL}, degree: 3, torque_limits: {limits}}}
environment:
  obstacles: [{obstacles}]
"""


def _spin_plan(built) -> np.ndarray:
    """Control points (n_ctrl, 2) [rad] of q1 = OMEGA t, q2 = 0: the Greville abscissae."""
    knots, degree = built.spline.knots, built.spline.degree
    greville = np.array(
        [np.mean(knots[i + 1 : i + degree + 1]) for i in range(len(knots) - degree - 1)]
    )
    return np.stack([OMEGA * greville, np.zeros_like(greville)], axis=1)


def test_the_planned_path_is_the_constant_spin():
    """The premise: the plan's path is q1 = t, q2 = 0 at every fine-grid time. B-spline
    evaluation of a linear function: about 20 operations on values up to 1 rad."""
    built = build(load_problem_text(_text([LINK]), "spin-path.yaml"))
    assert built.is_inverse and not built.is_closed_loop
    fine = np.linspace(0.0, T_F, FINE_FACTOR * (TASK_POINTS - 1) + 1)
    motion = true_trajectories(built, _spin_plan(built), np.empty((1, 0)), fine)
    tolerance = rounding_tolerance(1.0, 20)
    np.testing.assert_allclose(motion.states[0, :, 0], OMEGA * fine, rtol=0, atol=tolerance)
    np.testing.assert_allclose(motion.states[0, :, 2], OMEGA, rtol=0, atol=tolerance)
    np.testing.assert_allclose(motion.states[0, :, [1, 3]], 0.0, rtol=0, atol=tolerance)


@pytest.mark.parametrize(
    "circles",
    [[LINK], [TIP], [CLEAR], [TIP, LINK], [LINK, TIP], [CLEAR, TIP]],
    ids=["link", "tip", "clear", "tip-link", "link-tip", "clear-tip"],
)
def test_certify_reports_the_closed_form_depth_between_task_grid_times(circles):
    built = build(load_problem_text(_text(circles), "spin-path.yaml"))
    plan = _spin_plan(built)
    expected = max(DEPTH[c] for c in circles)
    # The task grid sees every circle from 0.05 rad off: clear. On link 2 the clearance is
    # 1.5 sin 0.05 - R; beyond the tip sqrt(rho^2 + 4 - 4 rho cos 0.05) - R.
    def task_clearance(rho):
        if rho * np.cos(0.05) <= 2.0:
            return rho * np.sin(0.05) - R
        return np.sqrt(rho**2 + 4.0 - 4.0 * rho * np.cos(0.05)) - R

    record = plan_record(built, plan, "simulated", "test")
    np.testing.assert_allclose(
        record.constraints["min_obstacle_statistic"],
        min(task_clearance(rho) for rho, _ in circles),
        rtol=0, atol=DEPTH_TOLERANCE,
    )  # fmt: skip
    assert record.constraints["min_obstacle_statistic"] > 0.02  # the task grid is clear
    result = certify(built, plan, n_samples=10, seed=1)
    assert result.fine_grid_points == FINE_FACTOR * (TASK_POINTS - 1) + 1
    assert (result.systems, result.random_systems, result.support_grid_systems) == (1, 1, 0)
    np.testing.assert_allclose(result.geometric_violation, expected, rtol=0, atol=DEPTH_TOLERANCE)
    np.testing.assert_allclose(result.worst_violation, expected, rtol=0, atol=DEPTH_TOLERANCE)
    # |expected| >= 0.02 m, far beyond rounding: the verdict is exact.
    hit = float(expected > 0)
    assert result.share_violating == result.share_geometric_violating == hit
    assert result.share_violating_beyond_tolerance == hit
    assert result.torque_violation == -np.inf  # no limits


# ------------------------------------------------------------------- the shared geometry

DAMPING_LOW, DAMPING_HIGH, TORQUE_LIMIT = 0.0, 0.4, 0.37
DAMPING = f"""\
uncertainty:
  order: 1
  parameters:
    joint_damping.0: {{distribution: uniform, low: {DAMPING_LOW}, high: {DAMPING_HIGH}}}
"""


def _thetas(built, n_samples: int, seed: int) -> np.ndarray:
    """The systems certify checks, in its order: the seeded draw, then the support grid."""
    draw = sample_parameters(built, n_samples, np.random.default_rng(seed))
    return np.concatenate([draw, support_grid(built)])


@pytest.mark.parametrize("circle", [LINK, CLEAR], ids=["hit", "clear"])
def test_the_shared_geometry_matches_the_per_system_geometry(circle, monkeypatch):
    """An uncertain joint-1 damping b (U[0, 0.4]) does not move the path's geometry: every
    system has the geometry of the one path. The torque tells the systems apart: at the
    constant spin with q2 = 0 and no gravity the inverse dynamics are tau = (b OMEGA, 0)
    exactly (no inertial term: qdd = 0; no Coriolis one: sin q2 = 0), so against a 0.37
    N m limit a system exceeds by b - 0.37 when b > 0.37. Closed forms: the geometric
    violation is DEPTH[circle] for every system; the worst violation max(DEPTH, b_max -
    0.37) with b_max = 0.4 (a support-grid corner); the share violating 1 (hit) or the
    share with b > 0.37 (clear)."""
    n_samples, seed = 200, 3
    built = build(load_problem_text(
        _text([circle], DAMPING, f"[{-TORQUE_LIMIT}, {TORQUE_LIMIT}]"), "spin-path.yaml"
    ))  # fmt: skip
    plan = _spin_plan(built)
    theta = _thetas(built, n_samples, seed)
    b = theta[:, 0]
    # No b within rounding of the limit: the torque verdicts are exact.
    assert np.min(np.abs(b * OMEGA - TORQUE_LIMIT)) > 1e-9
    exceeds = b * OMEGA > TORQUE_LIMIT
    assert 0.02 < np.mean(exceeds) < 0.2  # some systems, not all
    depth = DEPTH[circle]
    torque_excess = DAMPING_HIGH * OMEGA - TORQUE_LIMIT  # 0.03 N m, b = 0.4 on the grid
    # Torque: b OMEGA through the inverse dynamics (about 30 operations on 1 N m).
    torque_tolerance = rounding_tolerance(1.0, 30)

    def check(result):
        # Shares are counts over the same number of systems: exact, compared with ==.
        assert result.systems == len(theta)
        np.testing.assert_allclose(result.geometric_violation, depth, rtol=0,
                                   atol=DEPTH_TOLERANCE)  # fmt: skip
        np.testing.assert_allclose(result.torque_violation, torque_excess, rtol=0,
                                   atol=torque_tolerance)  # fmt: skip
        np.testing.assert_allclose(result.worst_violation, max(depth, torque_excess), rtol=0,
                                   atol=max(DEPTH_TOLERANCE, torque_tolerance))  # fmt: skip
        assert result.share_geometric_violating == float(depth > 0)
        assert result.share_torque_exceeding == np.mean(exceeds)
        share = 1.0 if depth > 0 else np.mean(exceeds)
        assert result.share_violating == share
        assert result.share_violating_random == (1.0 if depth > 0 else np.mean(exceeds[:n_samples]))
        return result

    # The shortcut is taken: one geometry, broadcast.
    shared_motion = true_trajectories(built, plan, theta[:5], built.grid)
    assert shared_motion.points.strides[0] == 0
    shared = check(certify(built, plan, n_samples=n_samples, seed=seed))
    # The same plan with the geometry placed for every system.
    monkeypatch.setattr(PlanarModel, "geometry_is_uncertain", property(lambda self: True))
    per_system_motion = true_trajectories(built, plan, theta[:5], built.grid)
    assert per_system_motion.points.strides[0] != 0
    per_system = check(certify(built, plan, n_samples=n_samples, seed=seed))
    # One system measured alone vs every system in a batch: another evaluation order.
    np.testing.assert_allclose(per_system.worst_violation, shared.worst_violation, rtol=0,
                               atol=DEPTH_TOLERANCE)  # fmt: skip
    np.testing.assert_allclose(per_system.geometric_violation, shared.geometric_violation,
                               rtol=0, atol=DEPTH_TOLERANCE)  # fmt: skip
    assert per_system.share_violating == shared.share_violating
    assert per_system.worst_parameters == pytest.approx(shared.worst_parameters, abs=1e-12)


LENGTH_LOW, LENGTH_HIGH = 0.3, 0.7
LENGTH = f"""\
uncertainty:
  order: 1
  parameters:
    links.1.length: {{distribution: uniform, low: {LENGTH_LOW}, high: {LENGTH_HIGH}}}
"""


def test_an_uncertain_link_length_gives_each_system_its_own_depth():
    """Link 2's length l uncertain (U[0.3, 0.7]) moves the geometry: no shortcut. The circle
    on the arm's ray 1.5 m out at t = 0.55 s: a system with l >= 0.5 reaches past its centre
    (depth R); a shorter one reaches 1 + l, its tip 0.5 - l short of the centre (depth
    R - (0.5 - l), a violation iff l > 0.45). Worst R, share the systems with l > 0.45."""
    n_samples, seed = 200, 5
    built = build(load_problem_text(_text([LINK], LENGTH), "spin-path.yaml"))
    plan = _spin_plan(built)
    theta = _thetas(built, n_samples, seed)
    length = theta[:, 0]
    assert np.min(np.abs(length - (0.5 - R))) > 1e-9  # no verdict within rounding
    hits = length > 0.5 - R
    assert 0.3 < np.mean(hits) < 0.9
    assert true_trajectories(built, plan, theta[:5], built.grid).points.strides[0] != 0
    result = certify(built, plan, n_samples=n_samples, seed=seed)
    assert result.systems == len(theta)
    np.testing.assert_allclose(result.worst_violation, R, rtol=0, atol=DEPTH_TOLERANCE)
    # Shares are counts over the same number of systems: exact.
    assert result.share_violating == result.share_geometric_violating == np.mean(hits)
    assert result.share_violating_random == np.mean(hits[:n_samples])
    # The worst system reaches past the centre.
    assert result.worst_parameters["links.1.length"] >= 0.5


# ------------------------------------------------------------------- a URDF robot

URDF = Path(__file__).resolve().parent / "data" / "urdf" / "paper_2link.urdf"
# The paper arm as a URDF (1 m links in the vertical x-z plane: planar x is world x, planar
# y is world z), one collision sphere of radius RHO_S at the middle of link 2, the same
# spin. The sphere's centre is 1.5 m out at the arm's angle; a ball of radius R_BALL 1.5 m
# out at the angle 0.55 rad is 2 (1.5) sin(|delta| / 2) from it: penetration R_BALL +
# RHO_S at t = 0.55 s, and 3 sin(0.025) - R_BALL - RHO_S = 0.015 m clear at the task times.
RHO_S, R_BALL = 0.02, 0.04
BALL = [float(1.5 * np.cos(0.55)), 0.0, float(1.5 * np.sin(0.55))]
URDF_TEXT = f"""\
name: spin-path-urdf
formulation: inverse
system:
  kind: urdf
  urdf: {URDF}
  joints: [joint1, joint2]
  end_effector: {{frame: tip, offset: [0, 0, 0]}}
  gravity: [0, 0, 0]
  payload: {{mass: 1.0, com: [0, 0, 0], frame: tip}}
  collision: [{{frame: link2, center: [0.5, 0, 0], radius: {RHO_S}}}]
uncertainty:
  order: 1
  parameters:
    payload.mass: {{distribution: uniform, low: 0.5, high: 1.5}}
task: {{duration: {T_F}, q0: [0, 0], qd0: [{OMEGA}, 0], qf: [{OMEGA * T_F}, 0],
        qdf: [{OMEGA}, 0], time_points: {TASK_POINTS}}}
controls: {{control_points: {N_CTRL}, degree: 3}}
environment:
  obstacles: [{{shape: sphere, center: {BALL!r}, radius: {R_BALL}}}]
"""


def test_a_urdf_robot_between_task_grid_times_shared_and_per_system(monkeypatch):
    """The URDF kind's shortcut (its geometry never depends on an uncertain parameter: the
    payload mass here) against the geometry placed per system, and both against the
    closed form. Tolerance: coordinates of 1.5 m through Pinocchio's frame placements
    (a few tens of operations with 4-ulp sin and cos) and the distance: 1.5 m x 4u x 50."""
    from motionuq.models.urdf.model import UrdfModel

    built = build(load_problem_text(URDF_TEXT, "spin-path-urdf.yaml"))
    plan = _spin_plan(built)
    tolerance = rounding_tolerance(1.5, 50)
    task_clearance = 3.0 * np.sin(0.025) - R_BALL - RHO_S
    task_truth = built.environment.clearances(
        Dual(true_trajectories(built, plan, np.empty((1, 0)), built.grid).points)
    ).obstacles.value
    np.testing.assert_allclose(np.min(task_truth), task_clearance, rtol=0, atol=tolerance)
    theta = np.array([[0.5], [1.5]])
    assert true_trajectories(built, plan, theta, built.grid).points.strides[0] == 0
    shared = certify(built, plan, n_samples=20, seed=2)
    monkeypatch.setattr(UrdfModel, "geometry_is_uncertain", property(lambda self: True))
    assert true_trajectories(built, plan, theta, built.grid).points.strides[0] != 0
    per_system = certify(built, plan, n_samples=20, seed=2)
    for result in (shared, per_system):
        np.testing.assert_allclose(result.worst_violation, R_BALL + RHO_S, rtol=0,
                                   atol=tolerance)  # fmt: skip
        np.testing.assert_allclose(result.geometric_violation, R_BALL + RHO_S, rtol=0,
                                   atol=tolerance)  # fmt: skip
        # exact: every system is 0.06 m deep, far beyond rounding: a share of 1.
        assert result.share_violating == result.share_geometric_violating == 1.0
        assert result.systems == 20 + len(support_grid(built))


@pytest.mark.parametrize(
    ("overlap", "counted"),
    [(0.0, False), (1e-12, False), (-1e-12, False), (1e-8, True)],
    ids=["tangent", "below-resolution", "clear-by-1e-12", "beyond-resolution"],
)
def test_a_plan_on_a_constraint_is_counted_the_same_on_every_machine(overlap, counted):
    """A circle just beyond the tip at t = 0.55 s, its centre 2 + r' m out along the arm,
    radius r' + overlap: the tip touches it there (penetration `overlap` in real arithmetic)
    and stays clear at every other time. A penetration at rounding level (the tangent case:
    0 up to the last bits of cos, sin and sqrt on this CPU) or below RESOLUTION does not
    count as breaking the constraint; one beyond it does. worst_violation reports the
    penetration itself, within rounding."""
    radius = 0.05
    angle = 0.55
    rho = 2.0 + radius
    x, y = float(rho * np.cos(angle)), float(rho * np.sin(angle))
    circle = f"{{shape: circle, center: [{x!r}, {y!r}], radius: {radius + overlap!r}}}"
    text = _text([LINK]).replace(_circle(*LINK), circle)
    built = build(load_problem_text(text, "touch.yaml"))
    result = certify(built, _spin_plan(built), n_samples=10, seed=1)
    np.testing.assert_allclose(result.geometric_violation, overlap, rtol=0, atol=DEPTH_TOLERANCE)
    assert DEPTH_TOLERANCE < RESOLUTION / 100  # rounding cannot reach the resolution
    # exact: shares of one system are 0 or 1.
    assert result.share_violating == result.share_geometric_violating == float(counted)
