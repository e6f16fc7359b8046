"""A bad file names its root cause, and only true errors (motionuq.spec.roots).

The base is tests/data/bad/urdf-finger-joint-planned.yaml: the Panda's prismatic finger planned
as an eighth joint, every per-joint value given for the seven arm joints. The expected
errors below are written out by hand from the file: what is wrong in it, at which line.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from motionuq import cli
from motionuq.errors import EXIT_BAD_INPUT, SpecError
from motionuq.spec import load_problem_text, roots

BAD = Path(__file__).resolve().parent / "data" / "bad"
FINGER = (BAD / "urdf-finger-joint-planned.yaml").read_text()
JOINTS_7 = (11, "system.joints.7")  # the finger: the root cause
ARM_JOINTS = ("joints: [panda_joint1, panda_joint2, panda_joint3, panda_joint4,\n"
              "           panda_joint5, panda_joint6, panda_joint7,\n"
              "           panda_finger_joint1]  # <-")
# Every check made against the eight joints' count: dropped while the joints are in error.
PER_JOINT = [
    "system.joint_damping", "task.q0", "task.qd0", "task.qf", "task.qdf",
    "controls.torque_limits", "controller.kp", "controller.kd",
]  # fmt: skip


def errors_of(text: str, overrides: tuple[str, ...] = ()) -> tuple[SpecError, SpecError]:
    with pytest.raises(SpecError) as info:
        load_problem_text(text, source="f.yaml", overrides=overrides)
    return info.value, info.value.errors  # type: ignore[attr-defined, return-value]


def where(errors: tuple[SpecError, ...]) -> list[tuple[int | None, str]]:
    return [(e.line, e.key_path) for e in errors]


def edit(old: str, new: str, text: str = FINGER) -> str:
    assert text.count(old) == 1, old
    return text.replace(old, new)


def test_the_root_cause_alone() -> None:
    first, errors = errors_of(FINGER)
    assert where(errors) == [JOINTS_7]
    assert "joint 'panda_finger_joint1' is prismatic" in first.message
    assert sorted(e.key_path for e in first.dropped) == sorted(PER_JOINT)  # type: ignore[attr-defined]


def test_fixing_the_root_cause_fixes_the_file() -> None:
    # Every dropped error was one of the finger: planning the seven arm joints, the file is
    # valid, with the vectors as given.
    text = edit(",\n           panda_finger_joint1]  # <-", "]")
    text = edit("locked: {panda_finger_joint2: 0.0}",
                "locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}", text)
    problem = load_problem_text(text)
    assert problem.n_joints == 7
    assert problem.system.joint_damping == (0.0,) * 7
    assert problem.uncertainty is not None
    assert problem.uncertainty.paths == ("payload.mass", "joint_damping.6")


def test_the_root_cause_leads_and_independent_errors_stay() -> None:
    text = edit("name: bad-example", "name: ../elsewhere/x")  # line 5, before the joints
    text = edit("q0: [0.329, 0.043, 0.338,", "q0: [0.329, 0.043, x,", text)  # an entry
    text = edit("time_points: 51", "time_points: 51\nsolver: {tolerance: 0}", text)
    # index 8 of eight joints: out of range, but a check against the joints' count
    text = edit("    joint_damping.6:", "    qd0.8: {distribution: normal, mean: 0, std: 1}\n"
                                       "    joint_damping.6:", text)
    first, errors = errors_of(text)
    assert where(errors) == [
        JOINTS_7,                        # the root first, then file order
        (5, "name"),
        (24, "task.q0.2"),               # the entry is wrong whatever the count
        (29, "solver.tolerance"),
    ]
    assert first is errors[0]
    assert "expected a number, found 'x'" in errors[2].message
    dropped = [e.key_path for e in first.dropped]  # type: ignore[attr-defined]
    assert sorted(dropped) == sorted([*PER_JOINT, "uncertainty.parameters.qd0.8"])


def test_count_errors_stand_when_the_joints_are_fine() -> None:
    # The seven arm joints planned, a gravity of two values: the system is in error, its
    # joints are not, so what is checked against their count stands.
    text = edit(",\n           panda_finger_joint1]  # <-", "]")
    text = edit("locked: {panda_finger_joint2: 0.0}",
                "locked: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}\n"
                "  gravity: [0, -9.81]", text)
    text = edit("qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631, -0.031]",
                "qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631]", text)
    text = edit("    joint_damping.6:", "    qd0.7: {distribution: normal, mean: 0, std: 1}\n"
                                       "    joint_damping.6:", text)
    first, errors = errors_of(text)
    assert where(errors) == [(12, "system.gravity"), (20, "uncertainty.parameters.qd0.7"),
                             (26, "task.qf")]
    assert "index 7 out of range: the arm has 7 joints" in errors[1].message
    assert "expected 7 values" in errors[2].message
    assert first.dropped == ()  # type: ignore[attr-defined]


def test_urdf_parameter_paths_while_the_system_is_in_error() -> None:
    # The planar form of the payload's mass: the error lists the URDF kind's paths (as
    # docs/problem-file.md gives them), though the system is in error.
    text = edit("payload.mass: {distribution", "payload_mass: {distribution")
    _, errors = errors_of(text)
    assert where(errors) == [JOINTS_7, (19, "uncertainty.parameters.payload_mass")]
    message = errors[1].message
    for form in ("payload.mass", "payload.com.I", "links.NAME.mass", "joint_damping.I",
                 "q0.I", "qd0.I"):
        assert form in message, message
    assert "links.I" not in message and "gravity" not in message, message


def test_an_unknown_kind_checks_no_parameter_path_nor_environment() -> None:
    # (which paths and shapes are valid depends on the kind)
    _, errors = errors_of(edit("kind: urdf", "kind: urdff"))
    assert where(errors) == [(7, "system.kind")]


@pytest.mark.parametrize(
    ("old", "new", "other"),
    [
        ("locked: {panda_finger_joint2: 0.0}", "locked: {panda_finger_joint2: x}",
         (12, "system.locked.panda_finger_joint2")),
        ("offset: [0, 0, 0.1]", "offset: [0, 0]", (13, "system.end_effector.offset")),
        ("payload: {mass: 1.5,", "payload: {mass: -1.5,", (14, "system.payload.mass")),
    ],
    ids=["locked", "end-effector", "payload"],
)
def test_the_robot_checks_the_joints_when_other_system_keys_are_in_error(
    old: str, new: str, other: tuple[int, str]
) -> None:
    # and a key in error is not checked against the robot (a locked value that is not a
    # number is not "the finger locked at 0 by default").
    _, errors = errors_of(edit(old, new))
    assert where(errors) == [JOINTS_7, other]


def test_a_locked_value_in_error_is_not_taken_as_0() -> None:
    # Joint 4 locked (its URDF range [-3.0718, -0.0698] rad leaves out 0) at a value that
    # is not a number: one error, not also "locked at 0 by default, outside its limits".
    text = edit("panda_joint4,\n", "\n")
    text = edit("locked: {panda_finger_joint2: 0.0}",
                "locked: {panda_joint4: -1.5x, panda_finger_joint2: 0.0}", text)
    _, errors = errors_of(text)
    assert where(errors) == [(11, "system.joints.6"), (12, "system.locked.panda_joint4")]


PLANAR = """\
system:
  links:
    - {length: 1.0, mass: 2.0}
    - {length: 0.5, mass: 1.0}
task:
  duration: 2
  q0: [0, 0, 0]
  qf: [0, 0, 0]
"""


def test_planar_links() -> None:
    # A link that is not a mapping: still two entries, so two joints; the counts that
    # disagree with them are errors of their own (a planar arm's joint count is the length
    # of its links list, whatever an entry holds; a URDF joint entry in error is different:
    # it may mean a joint the user did not mean to plan).
    _, errors = errors_of(PLANAR.replace("- {length: 0.5, mass: 1.0}", "- 0.5"))
    assert where(errors) == [(4, "system.links.1"), (7, "task.q0"), (8, "task.qf")]
    # A link's mass in error: there are still two links, three values are one too many.
    _, errors = errors_of(PLANAR.replace("mass: 1.0", "mass: 0"))
    assert where(errors) == [(4, "system.links.1.mass"), (7, "task.q0"), (8, "task.qf")]


def test_an_override_in_error_names_the_override() -> None:
    first, errors = errors_of(FINGER, overrides=("task.duration=-1",
                                                 "system.joints.0=panda_joint9"))
    # the roots first (file order, then the overrides, which have no line), then the rest
    assert where(errors) == [JOINTS_7, (None, "system.joints.0"), (None, "task.duration")]
    assert first is errors[0]
    assert errors[1].message == ("the URDF has no joint 'panda_joint9'; its joints: "
                                 "panda_joint1, panda_joint2, panda_joint3, panda_joint4, "
                                 "panda_joint5, panda_joint6, panda_joint7, panda_finger_joint1, "
                                 "panda_finger_joint2 (set by override "
                                 "'system.joints.0=panda_joint9')")


def test_validate_prints_the_root_cause_only() -> None:
    path = BAD / "urdf-finger-joint-planned.yaml"
    result = CliRunner().invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_BAD_INPUT
    assert result.stderr.splitlines() == [
        f"{path}:11: system.joints.7: joint 'panda_finger_joint1' is prismatic (a sliding "
        "joint); a planned joint must be revolute with position limits (lock it in "
        "system.locked)"
    ]


def test_every_dropped_error_lies_at_a_dependent_of_its_root() -> None:
    # The roots table says which keys are read against which root; a check that names a
    # root (follows=) must be at one of them. Over every bad file and the cases above.
    texts = [path.read_text() for path in sorted(BAD.glob("*.yaml"))]
    seen = 0
    for text in [*texts, edit("name: bad-example", "name: ../x"), FINGER]:
        try:
            load_problem_text(text, source=str(BAD / "x.yaml"))
        except SpecError as error:
            for each in (*getattr(error, "errors", ()), *getattr(error, "dropped", ())):
                root = roots.follows(each)
                if root is not None:
                    seen += 1
                    assert any(roots.below(roots.parts(each), dependent)
                               for dependent in roots.ROOTS[root].dependents), str(each)
    assert seen >= len(PER_JOINT)


def test_a_target_s_angles_follow_the_joints_count() -> None:
    # target.qf is one value per joint: with the finger planned (eight joints), its seven
    # angles are dropped with the other per-joint vectors; the finger alone is reported.
    text = edit("  qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631, -0.031]",
                "  target: {position: [0.45, -0.35, 0.07],\n"
                "           qf: [-0.613, 0.495, -0.046, -2.137, 0.045, 2.631, -0.031]}")
    first, errors = errors_of(text)
    assert where(errors) == [JOINTS_7]
    dropped = sorted(e.key_path for e in first.dropped)  # type: ignore[attr-defined]
    assert dropped == sorted([*(p for p in PER_JOINT if p != "task.qf"), "task.target.qf"])
