"""Cartesian targets of URDF robots (`task.target`, SPEC "Robot tasks"; issue 19 part 2).

A target is made here from the forward kinematics of a known qf, by Pinocchio on a model
built from the URDF in the test (`robots_support.IndependentRobot`, no motionuq code),
and the qf the problem file resolves it to is checked on that same independent model:
its point within 1e-6 m of the target (the issue's acceptance figure; the search itself
stops below 1e-12) and, with an orientation, its frame within 1e-6 rad; inside the URDF
limits; every collision sphere clear of the box and the table by the test's own
distances. For a 6-joint arm asked for a whole pose from a start near a known solution,
the resolved qf is that solution, to the bound a residual r allows through the Jacobian:
|dq| <= |r| / sigma_min(J). Errors are exit 2 at `task.target` (unreachable: the best
residual; only in collision: the obstacle); `validate` prints qf, the residual and the
seed; the result file's /task attrs record them. No solve: the result file comes from
`simulate` of the default guess on an 11-point grid.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from robots_support import IndependentRobot
from tests_support import UNIT_ROUNDOFF, rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.errors import EXIT_BAD_INPUT, EXIT_OK, SpecError
from motionuq.output import hdf5
from motionuq.spec import Problem, dump_problem, load_problem, load_problem_text
from motionuq.spec.schema import TARGET_POSITION_TOLERANCE

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "configs" / "robots"
PANDA = ROBOTS / "panda-table.yaml"
UR5 = ROBOTS / "ur5-shelf.yaml"
EXAMPLE = ROBOTS / "panda-target.yaml"
ACCEPTANCE = 1e-6  # [m and rad] the "recovered to 1e-6"
# Forward kinematics through <= 9 joints on coordinates of ~1 m: a few hundred operations,
# each <= 4 ulps: rounding_tolerance(1 m, 300) = 2.7e-13 [m or rad]; two evaluations in
# different orders (the model's and the test's) differ by at most twice that.
FK_ROUNDING = 2 * rounding_tolerance(1.0, 300)

runner = CliRunner()


def _data(path: Path) -> dict:
    """The resolved problem of a file as plain data (a problem file's layout)."""
    return yaml.safe_load(dump_problem(load_problem(path)))


def _with_target(path: Path, target: dict, q0: list[float] | None = None) -> str:
    """The problem file text of ``path`` with ``task.qf`` replaced by ``target``."""
    data = _data(path)
    del data["task"]["qf"]
    data["task"]["target"] = target
    if q0 is not None:
        data["task"]["q0"] = q0
    return yaml.safe_dump(data, sort_keys=False)


def _pose(robot: IndependentRobot, problem: Problem, q) -> tuple[np.ndarray, np.ndarray]:
    """(the end-effector point (3,) [m], the frame's rotation (3, 3)) at q, on the test's
    own Pinocchio model."""
    effector = problem.system.end_effector
    pin.framesForwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    placement = robot.data.oMf[robot.model.getFrameId(effector.frame)]
    return placement.act(np.asarray(effector.offset, dtype=float)), placement.rotation.copy()


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """The rotation angle [rad] between two rotation matrices (by its cosine and sine, to
    keep small angles accurate)."""
    relative = a.T @ b
    sine = np.linalg.norm([relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0],
                           relative[1, 0] - relative[0, 1]]) / 2
    return math.atan2(sine, (np.trace(relative) - 1) / 2)


def _clearances(robot: IndependentRobot, problem: Problem, q) -> np.ndarray:
    """Signed distances [m] of every collision sphere to every box (axis-aligned, by the
    box's clamped point) and half-space at q, by the test's own geometry."""
    centres = robot.centres(np.asarray(q, dtype=float)[None])[0]
    radii = np.array([radius for _, _, radius in robot.spheres])
    out = []
    for box in problem.environment.obstacles:
        assert box.rpy == (0.0, 0.0, 0.0)
        half = np.asarray(box.size) / 2
        local = np.abs(centres - np.asarray(box.center))
        outside = np.linalg.norm(np.maximum(local - half, 0.0), axis=1)
        inside = np.min(half - local, axis=1)  # > 0: the centre is in the box
        out.append(np.where(np.all(local < half, axis=1), -inside, outside) - radii)
    for plane in problem.environment.half_spaces:
        out.append((centres - np.asarray(plane.point)) @ np.asarray(plane.normal) - radii)
    return np.concatenate(out)


@pytest.mark.parametrize("with_orientation", [False, True], ids=["position", "pose"])
def test_a_target_from_the_forward_kinematics_of_a_known_qf_is_recovered(
    with_orientation: bool,
) -> None:
    known = load_problem(PANDA)
    robot = IndependentRobot(known)
    point, rotation = _pose(robot, known, known.task.qf)
    target = {"position": point.tolist(),
              "orientation": pin.rpy.matrixToRpy(rotation).tolist() if with_orientation
              else None}
    problem = load_problem_text(_with_target(PANDA, target))
    resolution = problem.task.resolution
    assert resolution is not None and resolution.seed is not None and resolution.seeds == 16
    reached, reached_rotation = _pose(robot, problem, problem.task.qf)
    distance = float(np.linalg.norm(reached - point))
    assert distance <= ACCEPTANCE
    # The reported residual is this distance, computed by the model's own kinematics.
    assert abs(resolution.position_residual - distance) <= FK_ROUNDING
    if with_orientation:
        angle = _angle(reached_rotation, rotation)
        assert angle <= ACCEPTANCE
        assert resolution.orientation_residual is not None
        assert abs(resolution.orientation_residual - angle) <= FK_ROUNDING
    else:
        assert resolution.orientation_residual is None
    qf = np.array(problem.task.qf)
    assert np.all(qf >= robot.lower) and np.all(qf <= robot.upper)
    assert np.min(_clearances(robot, problem, qf)) >= 0.0
    # The resolved dump keeps the target and the angles: it reloads to the same problem,
    # the angles checked, not searched.
    again = load_problem_text(dump_problem(problem))
    assert again == problem
    assert again.task.resolution is not None and again.task.resolution.seed is None


def test_the_unique_nearest_pose_solution_of_a_six_joint_arm_is_the_known_qf() -> None:
    known = load_problem(UR5)
    robot = IndependentRobot(known)
    qf = np.array(known.task.qf)
    point, rotation = _pose(robot, known, qf)
    q0 = qf + np.array([0.05, -0.05, 0.05, -0.05, 0.05, -0.05])  # near one of its <= 8 branches
    target = {"position": point.tolist(), "orientation": pin.rpy.matrixToRpy(rotation).tolist()}
    problem = load_problem_text(_with_target(UR5, target, q0.tolist()))
    reached, reached_rotation = _pose(robot, problem, problem.task.qf)
    position_error = float(np.linalg.norm(reached - point))
    angle = _angle(reached_rotation, rotation)
    assert position_error <= ACCEPTANCE and angle <= ACCEPTANCE
    # The pose's Jacobian at the known qf (the end-effector point's, world axes): a pose
    # residual r leaves |q - qf| <= |r| / sigma_min to first order; twice that, with the
    # target's own rounding, bounds the second-order terms at residuals this small.
    effector = known.system.end_effector
    frame = robot.model.getFrameId(effector.frame)
    jac = pin.computeFrameJacobian(robot.model, robot.data, qf, frame,
                                   pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    arm = robot.data.oMf[frame].rotation @ np.asarray(effector.offset)
    jac[:3] -= np.cross(arm, jac[3:], axis=0)
    sigma_min = float(np.linalg.svd(jac, compute_uv=False)[-1])
    assert sigma_min > 0.01  # far from a singularity: the solution is locally unique
    bound = 2 * (position_error + angle + FK_ROUNDING) / sigma_min
    assert float(np.linalg.norm(np.array(problem.task.qf) - qf)) <= bound


def test_an_unreachable_target_is_a_clean_exit_2(tmp_path: Path) -> None:
    known = load_problem(PANDA)
    point, _ = _pose(IndependentRobot(known), known, known.task.qf)
    far = point + np.array([2.0, 0.0, 0.0])  # 2 m beyond a reachable point
    path = tmp_path / "far.yaml"
    path.write_text(_with_target(PANDA, {"position": far.tolist()}))
    result = runner.invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert "Traceback" not in result.output
    match = re.search(r"^(.+):(\d+): task\.target: no joint angles within the URDF limits "
                      r"reach the target: the best of 16 starts of the inverse kinematics "
                      r"\(seed \d+\) ends ([\d.e+-]+) m from it \(at most 0\.0001 m\)",
                      result.stderr, re.MULTILINE)
    assert match is not None, result.stderr
    assert match.group(1) == str(path)
    # No pose gets nearer than |target - o_1| - R: every point of the arm lies within R, the
    # sum of the lengths from joint 1's (fixed) origin o_1 out to the end-effector point
    # (the triangle inequality along the chain), of o_1. Printed to 6 significant digits.
    model = IndependentRobot(known).model
    frame = model.frames[model.getFrameId(known.system.end_effector.frame)]
    lengths = [np.linalg.norm(model.jointPlacements[j].translation)
               for j in range(2, frame.parentJoint + 1)]
    reach = sum(lengths) + np.linalg.norm(frame.placement.act(
        np.asarray(known.system.end_effector.offset, dtype=float)))
    floor = np.linalg.norm(far - model.jointPlacements[1].translation) - reach
    assert floor > 0.5  # the bound says something
    assert float(match.group(3)) >= floor * (1 - 5e-6)


def test_a_target_inside_an_obstacle_names_it() -> None:
    known = load_problem(PANDA)
    crate = known.environment.obstacles[0]
    with pytest.raises(SpecError) as info:
        load_problem_text(_with_target(PANDA, {"position": list(crate.center)}), "crate.yaml")
    error = info.value
    assert error.key_path == "task.target" and error.file == "crate.yaml"
    assert re.search(r"the target is reached only in collision: each of the \d+ joint "
                     r"solutions found \(of 16 starts\) .* inside obstacle 0 \(a box; ",
                     error.message), error.message


def test_validate_prints_the_resolved_qf_its_residual_and_its_seed() -> None:
    result = runner.invoke(cli.app, ["validate", str(EXAMPLE)])
    assert result.exit_code == EXIT_OK, result.output
    problem = load_problem(EXAMPLE)
    resolution = problem.task.resolution
    assert resolution is not None
    line = next(line for line in result.stdout.splitlines() if line.startswith("# target:"))
    match = re.fullmatch(r"# target: qf = \[(.+)\] rad, from seed (\d+) \((q0|a random start)\)"
                         r" of 16; residual (\S+) m, (\S+) rad", line)
    assert match is not None, line
    printed = np.array([float(v) for v in match.group(1).split(", ")])
    # Printed to six significant digits (%g): at most half a unit of the sixth, 5e-6
    # relative, from the resolved angles.
    np.testing.assert_allclose(printed, problem.task.qf, rtol=5e-6)  # %g's 6 digits: above
    assert int(match.group(2)) == resolution.seed  # exact: an integer
    assert float(match.group(4)) <= TARGET_POSITION_TOLERANCE
    # The printed problem is the resolved one, the target with its angles (target.qf).
    again = load_problem_text(result.stdout)
    assert again == problem
    assert again.task.target == problem.task.target


def test_the_result_file_records_the_target(tmp_path: Path) -> None:
    overrides = ["uncertainty=null", "task.time_points=11", "controls.control_points=6"]
    args = ["simulate", str(EXAMPLE), "-o", str(tmp_path), "--no-figures", "-q"]
    for override in overrides:
        args += ["--set", override]
    result = runner.invoke(cli.app, args)
    assert result.exit_code == EXIT_OK, result.output
    record = hdf5.read_plan(tmp_path / "panda-target-simulation.h5")
    problem = load_problem(EXAMPLE, overrides)
    resolution = problem.task.resolution
    assert resolution is not None
    attrs = record.sections["task"]
    # identity: the same problem resolved by the same code, through an HDF5 round trip.
    assert attrs["qf_from_target"] == list(problem.task.qf)
    assert attrs["target_residual"] == resolution.position_residual  # identity: as above
    assert attrs["target_orientation_residual"] == resolution.orientation_residual  # identity
    assert attrs["target_seed"] == resolution.seed == 0  # exact: integers
    assert attrs["target_seeds"] == 16 and attrs["target_frame"] == "panda_hand"  # exact
    # The recorded angles put the hand at the target (the test's own kinematics).
    robot = IndependentRobot(problem)
    reached, rotation = _pose(robot, problem, attrs["qf_from_target"])
    target = problem.task.target
    assert target is not None and target.orientation is not None
    wanted = pin.rpy.rpyToMatrix(*target.orientation)
    assert float(np.linalg.norm(reached - np.array(target.position))) <= ACCEPTANCE
    assert _angle(rotation, wanted) <= ACCEPTANCE
    # `show` prints them.
    shown = runner.invoke(cli.app, ["show", str(tmp_path / "panda-target-simulation.h5")])
    assert shown.exit_code == EXIT_OK, shown.output
    row = re.search(r"^qf from target \[rad\] +\[(.+)\] \(seed 0 of 16; residual \S+ m, "
                    r"\S+ rad\)$", shown.stdout, re.MULTILINE)
    assert row is not None, shown.stdout
    printed = [float(v) for v in row.group(1).split(", ")]
    np.testing.assert_allclose(printed, problem.task.qf, rtol=5e-6)  # %g's 6 digits, as above
    # And the file's problem re-runs from the same final pose.
    assert load_problem_text(record.problem_yaml).task.qf == problem.task.qf  # identity


def _with_table_offset(std: float) -> str:
    """panda-target.yaml (its target searched for) with the table's height uncertain:
    `environment.half_spaces.0.offset` normal, mean 0, std ``std`` [m]."""
    data = _data(EXAMPLE)
    del data["task"]["target"]["qf"]  # search again: the dump holds the resolved angles
    data["uncertainty"]["parameters"]["environment.half_spaces.0.offset"] = {
        "distribution": "normal", "mean": 0.0, "std": std}
    return yaml.safe_dump(data, sort_keys=False)


def test_in_an_uncertain_world_the_target_pose_clears_the_covered_box() -> None:
    """The search takes the nearest solution that clears every environment of the box the
    constraints cover, not only the file's: with the table's height normal (std 1 cm,
    coverage 0.999: +-3.3 cm) the tip's sphere 2 cm above it cannot clear it, and the error
    names the sample; at std 0.1 mm the nominal solution clears the whole box and is the
    one found (the same angles as with a certain table)."""
    with pytest.raises(SpecError) as info:
        load_problem_text(_with_table_offset(0.01), "table.yaml")
    error = info.value
    assert error.key_path == "task.target"
    assert re.search(r"reached only in collision: .* outside half-space 0 .*, with "
                     r"environment\.half_spaces\.0\.offset = [0-9.e-]+, inside the box the "
                     r"constraints cover", error.message), error.message
    certain = load_problem(EXAMPLE).task
    narrow = load_problem_text(_with_table_offset(1e-4), "narrow.yaml").task
    # identity: the same search from the same starts; the covered box only filters.
    assert narrow.qf == certain.qf  # identity: above
    assert narrow.resolution.seed == certain.resolution.seed  # exact: integers


def test_the_resolved_pose_is_the_nearest_to_q0_along_the_targets_self_motions() -> None:
    """The Panda has one joint more than a whole pose needs: its poses on the target form a
    curve (the self-motions, the null space of the pose Jacobian J). The resolved qf is a
    nearest point of that curve to q0 (`ik._Kinematics.toward`): q0 - qf has no component
    along the null space, to the search's stop (1e-10 rad a step at gain 0.5), by the
    test's own Pinocchio Jacobian; so whichever starts reach the target, the pose is the
    same (seed 0, q0's own descent, reports it)."""
    problem = load_problem(EXAMPLE)
    robot = IndependentRobot(problem)
    qf, q0 = np.array(problem.task.qf), np.array(problem.task.q0)
    frame = robot.model.getFrameId(problem.system.end_effector.frame)
    pin.computeJointJacobians(robot.model, robot.data, qf)
    pin.framesForwardKinematics(robot.model, robot.data, qf)
    jacobian = pin.getFrameJacobian(robot.model, robot.data, frame,
                                    pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    _, singular, vh = np.linalg.svd(jacobian)
    assert singular[-1] > 1e-3  # full row rank: one self-motion direction
    null = vh[-1]  # the 7th right singular vector spans the null space (6 x 7)
    along = abs(float(null @ (q0 - qf)))
    # Where the search stops: the projection's largest component below 1e-10 (its norm
    # below sqrt(7) 1e-10), or a step that no longer shortens |q - q0| = d in floating
    # point: a step of gain g along the projection p shortens d by g p^2 / d, invisible
    # once below the rounding u d of d, so p <= sqrt(u d^2 / g) there (u d in the step's
    # own rounding doubled: 4 u). The point offset of the end effector does not change the
    # null space of the frame's J (the same rows recombined).
    d, gain = float(np.linalg.norm(q0 - qf)), 0.5
    stop = max(math.sqrt(7) * 1e-10, math.sqrt(4 * UNIT_ROUNDOFF * d * d / gain))
    assert along <= stop, (along, stop)
    assert problem.task.resolution.seed == 0
