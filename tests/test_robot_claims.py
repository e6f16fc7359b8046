"""The README's claims on the robot examples (configs/robots/): each of panda-table,
panda-table-com and ur5-shelf solves deterministic, sigma and worst-case as a joint path,
and the worst-case design certifies with no system breaking a constraint.

Reduced, to fit the suite's time budget (the full figures, 0 of 2,400 systems at 51 grid
times and 10-12 control points, are measured by the command in each example's comment
block, not here): `REDUCED` below, i.e. 21 grid times (31 for the UR5, whose
certify-and-tighten re-solve with a margin ends infeasible at 21, and since the joint
limits are rows on the path's convex hull at 26 too: 1 cm of margin), 8 path control points
per joint, an order-1 gPC where only the payload mass is uncertain (the inverse form's
torques are affine in it: order 1 is exact for them; panda-table-com keeps its order 3,
exact for m c^2), and the planner's checks and our certify on CHECK_SAMPLES random
systems plus a support grid of about SUPPORT_GRID systems (instead of 200 / 2,000 + 400).
Every feature stays: the URDF's torque, position and rate limits, the half-space and the
boxes, the uncertain centre of mass, each constraint mode, the CLI's exit code.

Certify is not taken on its word: its worst geometric violation, joint-limit excess and
(for a payload mass alone) torque excess are recomputed here by an independent chain
(Pinocchio's own forward kinematics and RNEA on a model built here from the URDF, the
payload appended as a point mass, scipy's BSpline of the plan and its derivative,
sphere-to-box distances by clamping to the box) on certify's 10x finer grid. The
deterministic and sigma designs touch the obstacles on the task grid and break them
between grid times (the comment blocks: "all 2400 systems break"): there certify must
find every system breaking, as the independent computation does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robots_support import IndependentRobot
from scipy.interpolate import BSpline
from typer.testing import CliRunner

from motionuq import cli
from motionuq.checks import certify as certify_module
from motionuq.checks.certify import FINE_FACTOR, RESOLUTION, TOLERANCE, certify
from motionuq.nlp.assemble import build
from motionuq.output import hdf5
from motionuq.planning import planner
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "configs" / "robots"
REDUCED = {
    "panda-table": ("task.time_points=21", "controls.control_points=8", "uncertainty.order=1"),
    "panda-table-com": ("task.time_points=21", "controls.control_points=8"),
    "ur5-shelf": ("task.time_points=31", "controls.control_points=8", "uncertainty.order=1"),
}
MODES = {
    "deterministic": ("uncertainty=null",),
    "sigma": ("constraints.mode=sigma",),
    "worst-case": ("constraints.mode=worst-case",),
}
CHECK_SAMPLES = 20
SUPPORT_GRID = 16  # 16 masses in 1-D, a 4 x 4 grid in 2-D
# Rounding allowance of a distance [m] recomputed in another order: forward kinematics
# through <= 9 joints (a few dozen operations on coordinates of ~1 m, each <= 4 ulps) and
# the distance formula: rounding_tolerance(1 m, 100) = 8.9e-14 m, floored at 1e-13; held
# at 1e-12 m (1e-8 of the 0.1 mm tolerance, so the verdict cannot hinge on it).
DISTANCE_ROUNDING = 1e-12
# A joint rate from the spline's derivative (another evaluation order than the planner's
# design matrix): |q| <= 3 rad, 8 terms, times p / knot spacing <= 30 /s: ~1e-12 rad/s.
RATE_ROUNDING = 1e-11
# RNEA through <= 9 bodies, torques up to 87 N m: 4u x ~1000 operations x 100 N m = 1e-10.
TORQUE_ROUNDING = 1e-9


@pytest.fixture
def fewer_systems(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(planner, "TIGHTEN_CHECK_SAMPLES", CHECK_SAMPLES)
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", CHECK_SAMPLES)
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", SUPPORT_GRID)


def _solve(name: str, mode: str, out: Path):
    """`motionuq solve` of the reduced example: (exit code, record, overrides)."""
    overrides = (*REDUCED[name], *MODES[mode])
    args = ["solve", str(ROBOTS / f"{name}.yaml"), "-o", str(out), "--no-figures", "-q"]
    for override in overrides:
        args += ["--set", override]
    result = CliRunner().invoke(cli.app, args)
    return result.exit_code, hdf5.read_plan(out / f"{name}.h5"), overrides, result.output


def _smallest_clearance(problem, robot: IndependentRobot, q: np.ndarray) -> float:
    """Smallest signed distance [m] over times t > 0 of any sphere to the half-spaces and to
    the (axis-aligned) boxes, by clamping each centre to each box."""
    centres = robot.centres(q)[1:]  # (n_t - 1, n_pts, 3)
    radii = np.array([radius for *_, radius in robot.spheres])
    distances = []
    for half in problem.environment.half_spaces:
        normal = np.array(half.normal) / np.linalg.norm(half.normal)
        distances.append((centres - np.array(half.point)) @ normal - radii)
    for box in problem.environment.obstacles:
        assert type(box).__name__ == "Box" and not any(box.rpy)  # axis-aligned in these examples
        low = np.array(box.center) - 0.5 * np.array(box.size)
        high = np.array(box.center) + 0.5 * np.array(box.size)
        nearest = np.clip(centres, low, high)
        outside = np.linalg.norm(centres - nearest, axis=-1)
        depth = np.min(np.concatenate([centres - low, high - centres], axis=-1), axis=-1)
        distances.append(np.where(outside > 0, outside, -depth) - radii)
    return float(min(np.min(d) for d in distances))


def _path(record, fine: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    spline = BSpline(record.knots, record.control_points, record.degree)
    return spline(fine), spline.derivative(1)(fine), spline.derivative(2)(fine)


def _independent(problem, record, fine: np.ndarray) -> dict:
    """The plan's worst geometric violation [m] and joint-limit excess [rad or rad/s] on
    `fine`, and its torque excess [N m] at the ends of the payload mass's range (the
    torques are affine in it, so the excess over all masses is largest at an end)."""
    robot = IndependentRobot(problem)
    q, qd, qdd = _path(record, fine)
    joint = np.maximum(np.maximum(robot.lower - q, q - robot.upper), np.abs(qd) - robot.velocity)
    out = {"geometric": -_smallest_clearance(problem, robot, q), "joint": float(np.max(joint))}
    uncertain = {p.path: p.params for p in problem.uncertainty.parameters} if (
        problem.uncertainty is not None) else {}  # fmt: skip
    masses = (uncertain["payload.mass"]["low"], uncertain["payload.mass"]["high"]) if (
        "payload.mass" in uncertain) else (problem.system.payload.mass,)  # fmt: skip
    excess = []
    for mass in masses:
        tau = IndependentRobot(problem, payload_mass=mass).torques(q, qd, qdd)
        excess.append(np.max(np.abs(tau) - robot.effort))
    out["torque"] = float(max(excess))
    return out


@pytest.mark.parametrize("name", list(REDUCED))
def test_the_worst_case_design_converges_and_certifies(name: str, tmp_path: Path,
                                                       fewer_systems: None) -> None:  # fmt: skip
    code, record, overrides, output = _solve(name, "worst-case", tmp_path)
    assert code == 0, output
    assert record.status == "converged", record.message
    assert record.sections["certify"]["share_violating"] == 0.0  # the planner's final check
    problem = load_problem(ROBOTS / f"{name}.yaml", overrides)
    built = build(problem)
    check = certify(built, record.control_points, CHECK_SAMPLES, seed=5)
    assert check.random_systems == CHECK_SAMPLES and check.support_grid_systems >= SUPPORT_GRID
    # exact: counts of systems.
    assert check.share_violating == 0.0 and check.share_torque_exceeding == 0.0
    assert check.share_joint_limit_exceeding == 0.0 and check.share_geometric_violating == 0.0
    assert check.worst_violation <= 0.0
    # Not vacuous: certify's worst clearance, joint and torque margins are the plan's.
    fine = np.linspace(0.0, problem.task.duration, FINE_FACTOR * (problem.task.time_points - 1) + 1)
    truth = _independent(problem, record, fine)
    # Every margin kept; the joint limits on the path's convex hull (inverse form) hold
    # at every instant, the path on a limit where its rows are active (certify counts an
    # excess beyond RESOLUTION; scipy's evaluation rounds to 1e-15 rad/s) ...
    assert truth["geometric"] < 0.0 and truth["joint"] <= RESOLUTION
    # ... and the path passes within 2 cm: the reduced designs' tightening margins are
    # about 1 cm (measured 1.9, 0.7 and 6.5 mm clearance; 2-4 mm at the full size).
    assert truth["geometric"] > -0.02
    assert check.geometric_violation == pytest.approx(truth["geometric"], abs=DISTANCE_ROUNDING)
    assert check.joint_limit_violation == pytest.approx(truth["joint"], abs=RATE_ROUNDING)
    if name != "panda-table-com":  # the payload mass alone: the extremes are at its ends
        assert check.torque_violation == pytest.approx(truth["torque"], abs=TORQUE_ROUNDING)
    else:  # a max over more systems than the ends
        assert check.torque_violation >= truth["torque"] - TORQUE_ROUNDING
        assert check.torque_violation < 0.0


@pytest.mark.parametrize("mode", ["deterministic", "sigma"])
@pytest.mark.parametrize("name", list(REDUCED))
def test_the_deterministic_and_sigma_designs_converge_and_break_between_grid_times(
    name: str, mode: str, tmp_path: Path, fewer_systems: None
) -> None:
    """Both converge (exit 0) and touch an obstacle on the task grid; between grid times
    they pass through it, which certify reports for every system, by the amount the
    independent computation finds."""
    code, record, overrides, output = _solve(name, mode, tmp_path)
    assert code == 0, output
    assert record.status == "converged", record.message
    problem = load_problem(ROBOTS / f"{name}.yaml", overrides)
    check = certify(build(problem), record.control_points, CHECK_SAMPLES, seed=5)
    fine = np.linspace(0.0, problem.task.duration, FINE_FACTOR * (problem.task.time_points - 1) + 1)
    truth = _independent(problem, record, fine)
    on_grid = _independent(problem, record, record.time)
    assert on_grid["geometric"] <= 1e-6  # kept on the task grid (SLSQP's feasibility 1e-6) ...
    assert truth["geometric"] > TOLERANCE  # ... and broken between its times
    assert check.share_violating == 1.0 and check.share_geometric_violating == 1.0
    assert check.geometric_violation == pytest.approx(truth["geometric"], abs=DISTANCE_ROUNDING)
    assert check.joint_limit_violation == pytest.approx(truth["joint"], abs=RATE_ROUNDING)
