"""Problem files of ``system.kind: urdf``: the records they read into, the URDF description
and its sphere cover, and every bad input of tests/data/bad/urdf-*.yaml (exit 2, key path,
line)."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from tests_support import rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli, models
from motionuq.errors import EXIT_BAD_INPUT, EXIT_OK, SpecError
from motionuq.models.urdf import checks, description
from motionuq.models.urdf.from_spec import sphere_centers, urdf_pose_clearances
from motionuq.spec import dump_problem, load_problem, load_problem_text
from motionuq.spec.schema import (
    Box,
    CollisionSphere,
    EndEffector,
    HalfSpace,
    Payload,
    Sphere,
    UrdfSystem,
)

DATA = Path(__file__).resolve().parent / "data"
PROBLEMS = DATA / "urdf-problems"
PANDA = PROBLEMS / "panda.yaml"
ARM = PROBLEMS / "test-arm.yaml"
ARM_URDF = PROBLEMS / "test-arm.urdf"
BAD = DATA / "bad"

runner = CliRunner()

PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
# The Panda's URDF (example-robot-data 6): position limits [rad] and efforts [N m].
PANDA_LIMITS = (
    (-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.0698),
    (-2.8973, 2.8973), (-0.0175, 3.7525), (-2.8973, 2.8973),
)  # fmt: skip
PANDA_EFFORTS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)


# ------------------------------------------------------------------------- good files


def test_panda_reads_into_records() -> None:
    problem = load_problem(PANDA)
    system = problem.system
    assert isinstance(system, UrdfSystem)
    assert system.kind == "urdf" and system.robot == "panda"
    assert Path(system.urdf).is_absolute()
    assert system.urdf.endswith("panda_description/urdf/panda.urdf")
    assert system.joints == PANDA_JOINTS
    assert problem.n_joints == system.n_joints == 7
    assert system.locked == (("panda_finger_joint1", 0.0), ("panda_finger_joint2", 0.0))
    assert system.end_effector == EndEffector(frame="panda_hand", offset=(0.0, 0.0, 0.1))
    assert system.gravity == (0.0, 0.0, -9.81)
    assert system.payload == Payload(mass=1.0, com=(0.0, 0.0, 0.1), frame="panda_hand")
    assert system.joint_damping == (0.0,) * 7
    assert system.position_limits == PANDA_LIMITS
    assert system.velocity_limits == (2.175,) * 4 + (2.61,) * 3
    assert system.effort_limits == PANDA_EFFORTS
    # controls.torque_limits: urdf resolves to the efforts.
    assert problem.controls.torque_limits == tuple((-e, e) for e in PANDA_EFFORTS)
    masses = dict(system.link_masses)
    assert masses["panda_link7"] == 0.735522 and masses["panda_hand"] == 0.73
    assert "panda_link0" not in masses  # the base: no planned joint moves it
    # Derived collision spheres: on the links the planned joints move, not on the base.
    assert len(system.collision) == 35
    assert {s.frame for s in system.collision} == {
        *(f"panda_link{i}" for i in range(1, 8)), "panda_hand", "panda_leftfinger",
        "panda_rightfinger",
    }  # fmt: skip
    assert all(s.radius > 0.0 and len(s.center) == 3 for s in system.collision)
    assert problem.task.q0 == (0.8, -0.3, 0.0, -2.2, 0.0, 1.9, math.pi / 4)
    assert problem.task.duration == 2.0
    environment = problem.environment
    assert environment.wall is None
    assert environment.half_spaces == (HalfSpace(point=(0.0, 0.0, 0.0), normal=(0.0, 0.0, 1.0)),)
    assert environment.obstacles == (
        Sphere(center=(0.5, 0.0, 0.4), radius=0.1),
        Box(center=(0.45, -0.3, 0.15), size=(0.2, 0.2, 0.3), rpy=(0.0, 0.0, 0.0)),
    )
    assert problem.uncertainty is not None
    assert problem.uncertainty.paths == ("payload.mass",)


def test_urdf_file_relative_to_the_problem_file() -> None:
    problem = load_problem(ARM)
    system = problem.system
    assert isinstance(system, UrdfSystem)
    assert system.robot is None and system.urdf == str(ARM_URDF)
    # Every joint neither planned nor fixed is locked, 0 by default, in the URDF's order.
    assert system.locked == (("wrist", 0.3), ("side_joint", 0.0))
    assert system.payload.frame == "tool"  # the end effector's frame by default
    assert system.payload.inertia == ((1e-3, 0.0, 0.0), (0.0, 1e-3, 0.0), (0.0, 0.0, 2e-3))
    assert system.gravity == (0.0, 0.0, -9.81)
    assert system.link_masses == (
        ("upper", 2.0), ("fore", 1.0), ("hand", 0.5), ("tool", 0.0), ("side", 0.2),
    )  # fmt: skip
    assert system.effort_limits == (40.0, 20.0)
    # A normal of length 2 is normalised; the box keeps its rotation. exact: sqrt(4) = 2
    # is correctly rounded and 2 / 2, 0 / 2 exact; pi/4 is pi scaled by a power of two.
    assert problem.environment.half_spaces[0].normal == (0.0, 0.0, 1.0)
    assert problem.environment.obstacles[1] == Box(
        center=(-0.5, 0.0, 0.3), size=(0.2, 0.4, 0.6), rpy=(0.0, 0.0, math.pi / 4)
    )


def test_derived_cover_of_primitive_shapes() -> None:
    # The test arm's cylinder (radius 0.05, length 0.5), box (0.08 x 0.08 x 0.5) and sphere
    # (radius 0.04) in closed form: k = ceil(h / rho) = 5 slices of the cylinder, each in
    # the sphere through its rim; ceil(0.25 / 0.04) = 7 slices of the box, capped at 6.
    collision = load_problem(ARM).system.collision
    upper = [s for s in collision if s.frame == "upper"]
    fore = [s for s in collision if s.frame == "fore"]
    hand = [s for s in collision if s.frame == "hand"]
    # rounding: a centre is ~6 operations (the slice's offset, the axis, the element's
    # translation) on lengths up to 0.5 m; a radius ~6 (squares, a sum, a square root),
    # relative: both within the floor.
    np.testing.assert_allclose(
        [s.center[2] for s in upper],
        [0.05, 0.15, 0.25, 0.35, 0.45],
        rtol=0,
        atol=rounding_tolerance(0.5, 6),
    )
    np.testing.assert_allclose(
        [s.radius for s in upper], math.sqrt(2) * 0.05, rtol=rounding_tolerance(1.0, 6)
    )
    assert len(fore) == description.MAX_SPHERES_PER_ELEMENT
    np.testing.assert_allclose(
        [s.radius for s in fore],
        math.sqrt((0.25 / 6) ** 2 + 2 * 0.04**2),
        rtol=rounding_tolerance(1.0, 6),
    )
    assert hand == [CollisionSphere(frame="hand", center=(0.0, 0.0, 0.0), radius=0.04)]


@pytest.mark.parametrize("path", [PANDA, ARM], ids=lambda p: p.stem)
def test_dump_loads_back_equal(path: Path) -> None:
    problem = load_problem(path)
    text = dump_problem(problem)
    assert load_problem_text(text) == problem
    assert "torque_limits: urdf" not in text  # written resolved


def test_validate_prints_the_derived_collision_spheres() -> None:
    result = runner.invoke(cli.app, ["validate", str(PANDA)])
    assert result.exit_code == EXIT_OK, result.output
    problem = load_problem(PANDA)
    assert load_problem_text(result.stdout) == problem
    assert result.stdout.count("- frame: panda_") == len(problem.system.collision)
    assert "  robot: panda\n" in result.stdout and "urdf:" not in result.stdout
    last = result.stdout.strip().splitlines()[-1]
    assert last == ("# ok: n_joints = 7; uncertain parameters: payload.mass (uniform); "
                    "n_b = 4, n_cp = 12")  # fmt: skip


def test_given_collision_spheres_are_kept() -> None:
    sphere = "{frame: panda_link5, center: [0, 0.08, -0.13], radius: 0.06}"
    problem = load_problem(PANDA, overrides=[f"system.collision=[{sphere}]"])
    assert problem.system.collision == (
        CollisionSphere(frame="panda_link5", center=(0.0, 0.08, -0.13), radius=0.06),
    )
    assert load_problem_text(dump_problem(problem)) == problem


def test_explicit_torque_limits() -> None:
    problem = load_problem(PANDA, overrides=["controls.torque_limits=[-50, 50]"])
    assert problem.controls.torque_limits == ((-50.0, 50.0),) * 7
    problem = load_problem(PANDA, overrides=["controls.torque_limits=[-.inf, .inf]"])
    assert problem.controls.torque_limits == ((-math.inf, math.inf),) * 7


def test_nominal_value_and_with_values() -> None:
    problem = load_problem(ARM)
    assert problem.nominal_value("payload.mass") == 0.5
    assert problem.nominal_value("payload.com.2") == 0.03
    assert problem.nominal_value("links.fore.mass") == 1.0
    assert problem.nominal_value("joint_damping.1") == 0.05
    assert problem.nominal_value("q0.1") == 0.5
    for bad in ("links.base.mass", "q0.2", "payload_mass", "gravity"):
        with pytest.raises(KeyError):
            problem.nominal_value(bad)
    changed = problem.with_values({"payload.mass": 0.7, "payload.com.0": 0.01,
                                   "links.fore.mass": 1.2, "joint_damping.0": 0.2,
                                   "qd0.1": 0.3})  # fmt: skip
    system = changed.system
    assert system.payload == dataclasses.replace(problem.system.payload, mass=0.7,
                                                 com=(0.01, 0.0, 0.03))  # fmt: skip
    assert system.link_mass("fore") == 1.2 and system.link_mass("upper") == 2.0
    assert system.joint_damping == (0.2, 0.05)
    assert changed.task.qd0 == (0.0, 0.3)
    assert problem.system.link_mass("fore") == 1.0  # the original is unchanged


def test_the_kind_row() -> None:
    row = models.kind("urdf")
    assert row.check_system is checks.check_system
    assert row.derive_system is checks.derive_system
    assert models.kind("planar-serial").check_system is None


# --------------------------------------------------------------------------- bad files


def bad_urdf_cases() -> list[tuple[Path, str, int]]:
    """(path, expected regex, line) of tests/data/bad/urdf-*.yaml (the corpus format of
    test_spec_bad_files.py)."""
    cases = []
    for path in sorted(BAD.glob("urdf-*.yaml")):
        text = path.read_text()
        expect = re.search(r"^# expect: (.+)$", text, re.MULTILINE)
        line = re.search(r"^# line: (\d+)$", text, re.MULTILINE)
        assert expect and line, path.name
        cases.append((path, expect.group(1), int(line.group(1))))
    return cases


BAD_CASES = bad_urdf_cases()

COVERED = {
    # system: the robot and its file
    "robot-unknown", "file-missing", "robot-and-file", "no-robot", "collision-mesh-missing",
    # system: joints, frames, chain, locked joints
    "joint-unknown", "joint-twice", "joint-prismatic", "finger-joint-planned",
    "joint-continuous", "joint-fixed",
    "joints-out-of-order", "joints-branch", "locked-outside-limits", "locked-planned",
    "locked-unknown", "frame-unknown", "payload-frame-unknown",
    # system: values
    "payload-inertia-asymmetric", "collision-frame-unknown", "collision-radius-zero",
    "collision-center-length", "gravity-length", "offset-length", "damping-length",
    # task and controls
    "q0-length", "q0-outside-limits", "qf-outside-limits", "start-pose-in-obstacle",
    "qd0-beyond-velocity-limit", "qdf-beyond-velocity-limit", "path-end-beyond-limit",
    "target-pose-below-table", "torque-limits-no-effort",
    # task: a Cartesian target
    "target-and-qf", "target-unreachable", "target-in-obstacle", "target-below-table",
    "target-frame-unknown", "target-qf-misses", "target-position-length",
    "target-orientation-length",
    # uncertain parameter paths
    "path-payload-com-axis", "path-link-not-moved", "path-link-massless",
    "path-damping-index", "path-qd0-index", "path-planar-form",
    # environment, both ways
    "half-space-zero-normal", "box-size-zero", "box-rpy-length", "circle-obstacle", "wall",
    "sphere-in-planar", "half-spaces-in-planar",
}  # fmt: skip


def test_every_bad_input_has_a_file() -> None:
    assert {path.stem.removeprefix("urdf-") for path, _, _ in BAD_CASES} == COVERED


@pytest.mark.parametrize(("path", "expect", "line"), BAD_CASES, ids=[c[0].stem for c in BAD_CASES])
def test_bad_file_exits_2_naming_key_path_and_line(path: Path, expect: str, line: int) -> None:
    result = runner.invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert result.stdout == ""
    first = result.stderr.splitlines()[0]
    assert first.startswith(f"{path}:{line}: "), first
    assert re.search(expect, first), first
    with pytest.raises(SpecError) as info:
        load_problem(path)
    key_path = re.match(r"([\w.]+): ", expect.replace("\\.", "."))
    assert key_path is not None
    assert info.value.key_path == key_path.group(1)
    assert info.value.line == line


def test_wrong_kind_of_system_is_not_read_as_planar() -> None:
    text = PANDA.read_text().replace("kind: urdf", "kind: urdff")
    with pytest.raises(SpecError, match=r"system\.kind: unknown value 'urdff'; did you mean "
                                        r"'urdf'\?"):  # fmt: skip
        load_problem_text(text, source=str(PANDA))


# ---------------------------------------------------------------- the URDF description


def test_robot_names() -> None:
    assert description.robot_urdf("panda").name == "panda.urdf"
    assert description.robot_urdf("ur5").name == "ur5_robot.urdf"
    assert description.robot_urdf("ur10").name == "ur10_robot.urdf"
    with pytest.raises(ValueError, match=r"no robot 'puma'.*valid: panda, ur3, ur5, ur10"):
        description.robot_urdf("puma")


def test_describe_the_test_arm() -> None:
    robot = description.describe(ARM_URDF)
    types = {joint.name: joint.type for joint in robot.joints}
    assert types == {"shoulder": "revolute", "elbow": "revolute", "wrist": "continuous",
                     "side_joint": "revolute", "tool_joint": "fixed"}  # fmt: skip
    elbow = robot.joint("elbow")
    assert elbow is not None
    assert (elbow.parent, elbow.lower, elbow.upper) == ("shoulder", -2.5, 2.5)
    assert (elbow.velocity, elbow.effort) == (2.5, 20.0)
    wrist = robot.joint("wrist")
    assert wrist is not None and wrist.lower == -math.inf and wrist.effort == math.inf
    assert robot.ancestors("tool_joint") == ("wrist", "elbow", "shoulder")
    assert robot.moved_by(["elbow"]) == {"elbow", "wrist"}
    assert {"base", "upper", "tool", "shoulder", "tool_joint"} <= set(robot.frames)


def test_describe_refuses_what_is_not_a_urdf(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no such URDF file"):
        description.describe(tmp_path / "none.urdf")


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_cover_contains_the_collision_vertices(robot: str) -> None:
    # The cover of a mesh is the cover of its vertices' bounding box in the link frame: so
    # every vertex lies in one of its element's spheres.
    import pinocchio as pin

    path = description.robot_urdf(robot)
    model = description.pinocchio_model(path)
    geometry = pin.buildGeomFromUrdf(
        model,
        str(path),
        pin.GeometryType.COLLISION,
        package_dirs=[str(description.data_dir().parent)],
    )
    cover = description.sphere_cover(path)
    for element in geometry.geometryObjects:
        shape = element.geometry
        if not hasattr(shape, "vertices"):
            continue
        frame = model.frames[element.parentFrame]
        placement = frame.placement.inverse() * element.placement
        points = np.asarray(shape.vertices()) @ np.asarray(placement.rotation).T
        points += np.asarray(placement.translation)
        spheres = [(np.array(c), r) for name, c, r in cover if name == frame.name]
        inside = np.zeros(len(points), dtype=bool)
        for center, radius in spheres:
            inside |= np.linalg.norm(points - center, axis=1) <= radius + 1e-12
        assert inside.all(), element.name


def test_cover_contains_primitive_shapes() -> None:
    # Random points of the test arm's cylinder and box (in their link frames) are covered.
    rng = np.random.default_rng(0)
    cover = description.sphere_cover(ARM_URDF)
    n = 2000
    angle, radial = rng.uniform(0, 2 * np.pi, n), 0.05 * np.sqrt(rng.uniform(0, 1, n))
    cylinder = np.column_stack(
        [radial * np.cos(angle), radial * np.sin(angle), rng.uniform(0.0, 0.5, n)]
    )
    box = rng.uniform([-0.04, -0.04, 0.0], [0.04, 0.04, 0.5], (n, 3))
    for frame, points in (("upper", cylinder), ("fore", box)):
        spheres = [(np.array(c), r) for name, c, r in cover if name == frame]
        distance = np.min([np.linalg.norm(points - c, axis=1) - r for c, r in spheres], axis=0)
        assert np.all(distance <= 1e-12), frame


def test_sphere_centres_by_forward_kinematics() -> None:
    # The test arm's hand sphere is 0.1 + 0.5 + 0.5 m above the base when upright, and
    # (0.5, 0, 0.6) with the elbow at pi/2 about y (z turns to x).
    system = load_problem(ARM).system
    hand = [i for i, s in enumerate(system.collision) if s.frame == "hand"]
    # rounding: Pinocchio's chain of a few rigid transforms (4-ulp sin/cos, 3x3 products
    # and sums), ~30 operations on translations up to 1.1 m.
    tolerance = rounding_tolerance(1.1, 30)
    np.testing.assert_allclose(sphere_centers(system, [0.0, 0.0])[hand], [[0.0, 0.0, 1.1]],
                               rtol=0, atol=tolerance)  # fmt: skip
    np.testing.assert_allclose(sphere_centers(system, [0.0, np.pi / 2])[hand],
                               [[0.5, 0.0, 0.6]], rtol=0, atol=tolerance)  # fmt: skip


def test_pose_clearances_follow_the_file_order() -> None:
    # A box given before a sphere: the clearances keep the file's order of obstacles.
    problem = load_problem(ARM)
    environment = dataclasses.replace(
        problem.environment, obstacles=problem.environment.obstacles[::-1]
    )
    ahead = urdf_pose_clearances(problem.system, problem.environment, problem.task.q0)
    behind = urdf_pose_clearances(problem.system, environment, problem.task.q0)
    assert ahead is not None and behind is not None
    # identity: the same distances of the same sphere centres to the same ball and box,
    # only put back into another file order.
    np.testing.assert_array_equal(ahead.obstacles.value, behind.obstacles.value[:, ::-1])
    assert ahead.wall.value.shape == (len(problem.system.collision), 1)


@pytest.mark.parametrize(
    ("path", "parsed"),
    [
        ("payload.mass", checks.UrdfParameterPath("payload_mass")),
        ("payload.com.2", checks.UrdfParameterPath("payload_com", axis=2)),
        ("links.panda_link7.mass", checks.UrdfParameterPath("mass", link="panda_link7")),
        ("links.a.b.mass", checks.UrdfParameterPath("mass", link="a.b")),
        ("joint_damping.3", checks.UrdfParameterPath("joint_damping", index=3)),
        ("q0.0", checks.UrdfParameterPath("q0", index=0)),
        ("qd0.12", checks.UrdfParameterPath("qd0", index=12)),
    ],
)
def test_parse_path(path: str, parsed: checks.UrdfParameterPath) -> None:
    assert checks.parse_path(path) == parsed


@pytest.mark.parametrize(
    "path",
    ["payload_mass", "payload.com.3", "payload.com", "links.1.length", "links..mass", "q0.01",
     "q0", "gravity", "links.panda_link7.inertia"],
)  # fmt: skip
def test_parse_path_refuses(path: str) -> None:
    with pytest.raises(ValueError):
        checks.parse_path(path)


def test_default_lock_outside_limits(tmp_path: Path) -> None:
    # A joint neither planned nor locked is locked at 0: with limits [0.5, 1] it must be
    # given a value.
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        ARM_URDF.read_text().replace('lower="-1.0" upper="1.0"', 'lower="0.5" upper="1.0"')
    )
    text = ARM.read_text().replace("urdf: test-arm.urdf", f"urdf: {urdf}")
    expect = r"system\.locked: joint 'side_joint' is locked at 0 by default, outside its URDF"
    with pytest.raises(SpecError, match=expect + r" limits \[0\.5, 1\]"):
        load_problem_text(text, source=str(tmp_path / "problem.yaml"))
    fixed = text.replace("locked: {wrist: 0.3}", "locked: {wrist: 0.3, side_joint: 0.7}")
    problem = load_problem_text(fixed, source=str(tmp_path / "problem.yaml"))
    assert problem.system.locked == (("wrist", 0.3), ("side_joint", 0.7))
