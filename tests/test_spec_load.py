"""Loading, validating, overriding and dumping problem files (motionuq.spec.load)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from motionuq.errors import SpecError
from motionuq.spec import (
    DEFAULT_MAX_STEP,
    DEFAULT_METHOD,
    Problem,
    dump_problem,
    load_problem,
    load_problem_text,
)
from motionuq.spec.schema import Link, System, Task, collocation_size, propagation_size

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*/*.yaml"))
GOOD = sorted((ROOT / "tests" / "data" / "good").glob("*.yaml"))
PAPER = ROOT / "configs" / "paper"

MINIMAL = """\
system:
  links:
    - {length: 1.0, mass: 2.0}
    - {length: 0.5, mass: 1.0}
task:
  duration: 2
  q0: [0, 0]
  qf: [pi/2, -pi/4]
"""


def test_configs_exist() -> None:
    names = {path.relative_to(ROOT / "configs").as_posix() for path in CONFIGS}
    assert {"paper/deterministic.yaml", "paper/uncertain-effort.yaml",
            "paper/terminal-variance.yaml", "examples/three-link.yaml"} <= names


@pytest.mark.parametrize("path", CONFIGS + GOOD, ids=lambda p: p.name)
def test_round_trip(path: Path) -> None:
    problem = load_problem(path)
    text = dump_problem(problem)
    again = load_problem_text(text)
    assert again == problem
    assert hash(again) == hash(problem)
    # The dump is a fixed point: dumping the reloaded problem changes nothing but comments.
    def body(dump: str) -> list[str]:
        return [line for line in dump.splitlines() if not line.startswith("#")]

    assert body(dump_problem(again)) == body(text)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_configs_start_with_a_comment_block(path: Path) -> None:
    lines = path.read_text().splitlines()
    assert all(line.startswith("#") for line in lines[:6])


def test_paper_deterministic() -> None:
    problem = load_problem(PAPER / "deterministic.yaml")
    assert problem.name == "paper-deterministic"
    assert problem.n_joints == 2 and not problem.is_uncertain
    assert problem.uncertainty is None
    assert problem.system.gravity == 1.0 and problem.system.payload_mass == 1.0
    # identity: the default inertia mass * length**2 / 12 is the same operations on the
    # same values (1.0 * 1.0**2 / 12: products with 1.0 are exact), the com length / 2
    # is exact; the angles are the parsed expression pi/6, one division as here.
    assert problem.system.links == (Link(1.0, 1.0, 0.5, 1 / 12), Link(1.0, 1.0, 0.5, 1 / 12))
    assert problem.system.joint_damping == (0.0, 0.0)
    assert problem.task.duration == 1.5
    assert problem.task.q0 == (math.pi / 6, math.pi / 6)
    assert problem.task.qf == (-math.pi / 6, -math.pi / 6)
    assert problem.task.qd0 == problem.task.qdf == (0.0, 0.0)
    assert problem.task.time_points == 101
    assert problem.controls.degree == 3 and problem.controls.control_points == 12
    assert problem.controls.torque_limits == ((-10.0, 10.0), (-10.0, 10.0))
    assert problem.environment.wall is not None
    assert problem.environment.wall.point == (0.0, 0.0)
    assert problem.environment.wall.normal == (1.0, 0.0)
    (circle,) = problem.environment.obstacles
    assert circle.center == (0.75, 0.95) and circle.radius == 0.23
    assert problem.objective.effort == 1.0 and problem.objective.terminal_variance == 0.0
    assert propagation_size(problem) == (1, 1)


def test_paper_uncertain() -> None:
    effort = load_problem(PAPER / "uncertain-effort.yaml")
    variance = load_problem(PAPER / "terminal-variance.yaml")
    deterministic = load_problem(PAPER / "deterministic.yaml")
    for problem in (effort, variance):
        assert problem.is_uncertain
        assert problem.uncertainty is not None
        (parameter,) = problem.uncertainty.parameters
        assert parameter.path == "payload_mass" and parameter.distribution == "uniform"
        assert parameter.params == {"low": 0.5, "high": 1.5}
        assert problem.uncertainty.order == 5
        assert problem.uncertainty.collocation.factor == 3.0
        assert problem.constraints.sigma_factor == 1.0 and problem.constraints.mode == "sigma"
        # The paper: n_b = 6 basis terms, n_cp = 3 n_b = 18 collocation points.
        assert propagation_size(problem) == (6, 18)
        # Same arm and task as the deterministic design.
        assert problem.system == deterministic.system
        assert problem.task == deterministic.task
        assert problem.environment == deterministic.environment
    assert effort.name == "paper-uncertain-effort"
    assert variance.name == "paper-terminal-variance"
    assert (variance.objective.effort, variance.objective.terminal_variance) == (0.0, 1.0)


def test_three_link_example() -> None:
    # What the example is for (a 3-link arm, two uncertain parameters of which one is
    # normal, worst-case constraints); its tuned values are not pinned here.
    problem = load_problem(ROOT / "configs" / "examples" / "three-link.yaml")
    assert problem.n_joints == 3
    assert problem.uncertainty is not None and problem.uncertainty.n_parameters == 2
    assert "normal" in {p.distribution for p in problem.uncertainty.parameters}
    assert problem.constraints.mode == "worst-case"
    assert len(problem.controls.torque_limits) == 3


def test_defaults_filled() -> None:
    problem = load_problem_text(MINIMAL)
    assert problem.name == "problem"
    assert problem.system.kind == "planar-serial"
    assert problem.system.gravity == 9.81
    assert problem.system.payload_mass == 0.0
    assert problem.system.joint_damping == (0.0, 0.0)
    # identity: the default inertia 2.0 * 1.0**2 / 12 (exact products with 1.0) and com.
    assert problem.system.links[0] == Link(1.0, 2.0, 0.5, 2.0 / 12)
    assert problem.system.links[1].com == 0.25
    assert problem.task.qd0 == (0.0, 0.0) and problem.task.qdf == (0.0, 0.0)
    assert problem.task.time_points == 101
    assert problem.controls.degree == 3 and problem.controls.control_points == 12
    assert problem.controls.torque_limits == ((-math.inf, math.inf),) * 2
    assert problem.controls.initial is None
    assert problem.environment.wall is None and problem.environment.obstacles == ()
    assert dataclasses.astuple(problem.objective) == (1.0, 0.0, 0.0, 0.0)
    assert dataclasses.astuple(problem.constraints) == (1.0, "sigma", 0.999, "mean", 0.99)
    assert dataclasses.astuple(problem.solver) == (300, 1e-8, "deterministic", 1)
    assert problem.numerics.method == DEFAULT_METHOD
    assert problem.numerics.max_step == DEFAULT_MAX_STEP
    assert problem.numerics.seed == 0
    assert problem.uncertainty is None and problem.source == "<string>"


def test_uncertainty_defaults() -> None:
    text = MINIMAL + "uncertainty:\n  parameters:\n    gravity: {distribution: gamma, " \
                     "shape: 400, scale: 0.0245}\n"
    problem = load_problem_text(text)
    assert problem.uncertainty is not None
    assert problem.uncertainty.order == 5
    assert problem.uncertainty.collocation.rule == "auto"
    assert problem.uncertainty.truncation.q_norm == 1.0
    assert problem.uncertainty.truncation.max_interaction is None
    (parameter,) = problem.uncertainty.parameters
    assert parameter.params == {"shape": 400.0, "scale": 0.0245, "loc": 0.0}
    assert parameter.line == 11


def test_name_defaults_to_file_stem(tmp_path: Path) -> None:
    path = tmp_path / "my-arm.yaml"
    path.write_text(MINIMAL)
    assert load_problem(path).name == "my-arm"
    assert load_problem(path).source == str(path)


def test_nominal_value_and_with_values() -> None:
    problem = load_problem(ROOT / "tests" / "data" / "good" / "every-key.yaml")
    assert problem.nominal_value("payload_mass") == 0.0
    assert problem.nominal_value("gravity") == 9.81
    assert problem.nominal_value("links.0.com") == 0.25
    # identity: the default inertia mass * length**2 / 12, the same operations in the same
    # order on the same values.
    assert problem.nominal_value("links.1.inertia") == 0.8 * 0.5**2 / 12
    assert problem.nominal_value("joint_damping.2") == 0.01
    assert problem.nominal_value("q0.0") == 0.52
    assert problem.nominal_value("qd0.1") == 0.1
    for bad in ("qf.0", "links.3.mass", "links.0", "mass", "q0.x"):
        with pytest.raises(KeyError):
            problem.nominal_value(bad)
    changed = problem.with_values({"links.1.length": 0.55, "gravity": 9.0, "q0.2": 0.1,
                                   "joint_damping.0": 0.2})
    assert changed.nominal_value("links.1.length") == 0.55
    assert changed.nominal_value("gravity") == 9.0
    assert changed.task.q0 == (0.52, math.pi / 6, 0.1)
    assert changed.system.joint_damping == (0.2, 0.05, 0.01)
    assert changed.system.links[1].com == problem.system.links[1].com
    assert problem.nominal_value("links.1.length") == 0.5  # frozen: the original is unchanged


def test_dataclass_defaults_in_code() -> None:
    system = System(links=(Link(1.0, 3.0), Link(2.0, 1.0)))
    assert system.joint_damping == (0.0, 0.0)
    assert system.links[1].com == 1.0 and system.links[1].inertia == 4.0 / 12
    task = Task(duration=1.0, q0=(0.0, 0.0, 0.0), qf=(1.0, 1.0, 1.0))
    assert task.qd0 == (0.0, 0.0, 0.0) and task.qdf == (0.0, 0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.duration = 2.0  # type: ignore[misc]


def test_collocation_size_rounding() -> None:
    assert collocation_size(6, 3.0) == 18
    assert collocation_size(10, 1.1) == 11  # 1.1 * 10 = 11.000000000000002 in floats
    assert collocation_size(7, 1.5) == 11


def test_expressions_in_every_numeric_field() -> None:
    text = MINIMAL.replace("length: 0.5", "length: 1/2").replace("duration: 2", "duration: 4/2")
    controls = "controls: {control_points: 2*6, torque_limits: [-2*5, 10]}\n"
    problem = load_problem_text(text + controls)
    assert problem.system.links[1].length == 0.5
    assert problem.task.duration == 2.0
    assert problem.controls.control_points == 12
    assert problem.controls.torque_limits[0] == (-10.0, 10.0)


def test_ints_accepted_for_floats_but_not_bools() -> None:
    problem = load_problem_text(MINIMAL)
    assert isinstance(problem.task.duration, float)
    with pytest.raises(SpecError, match="boolean"):
        load_problem_text(MINIMAL.replace("duration: 2", "duration: true"))


def test_wall_normal_is_normalised() -> None:
    text = MINIMAL + "environment:\n  wall: {point: [-1, 0], normal: [3, 4]}\n"
    wall = load_problem_text(text).environment.wall
    assert wall is not None
    assert wall.normal == (0.6, 0.8)


def test_every_error_is_collected() -> None:
    text = MINIMAL.replace("mass: 2.0", "mass: -2.0").replace("duration: 2", "duration: x")
    text += "objective: {effort: -1}\nsolver: {tolerance: 0, startz: 1}\n"
    with pytest.raises(SpecError) as info:
        load_problem_text(text, source="f.yaml")
    errors = info.value.errors  # type: ignore[attr-defined]
    assert [(e.line, e.key_path) for e in errors] == [
        (3, "system.links.0.mass"),
        (6, "task.duration"),
        (9, "objective.effort"),
        (10, "solver.startz"),  # unknown keys of a mapping are found before its values
        (10, "solver.tolerance"),
    ]
    assert errors[0] is info.value
    assert all(e.file == "f.yaml" for e in errors)


def test_link_count_mismatch_reports_each_vector() -> None:
    text = MINIMAL.replace("    - {length: 0.5, mass: 1.0}\n", "")
    with pytest.raises(SpecError) as info:
        load_problem_text(text)
    paths = [e.key_path for e in info.value.errors]  # type: ignore[attr-defined]
    assert paths == ["task.q0", "task.qf"]


def test_overrides() -> None:
    path = PAPER / "uncertain-effort.yaml"
    overrides = ["uncertainty.order=3", "constraints.sigma_factor=2", "system.links.0.mass=2",
                 "task.q0=[0.1, 0.2]", "uncertainty.parameters.payload_mass.high=1.25",
                 "numerics.max_step=0.01",
                 "uncertainty.parameters.links.1.length={distribution: normal, mean: 1, "
                 "std: 0.01}",
                 "uncertainty.parameters.links.1.length.std=0.02", "solver.starts = 3"]
    problem = load_problem(path, overrides=overrides)
    assert problem.overrides == tuple(overrides)
    assert problem.uncertainty is not None
    assert problem.uncertainty.order == 3
    assert problem.constraints.sigma_factor == 2.0
    assert problem.system.links[0].mass == 2.0
    assert problem.task.q0 == (0.1, 0.2)
    assert problem.uncertainty.parameters[0].params == {"low": 0.5, "high": 1.25}
    assert problem.uncertainty.parameters[1].path == "links.1.length"
    assert problem.uncertainty.parameters[1].params == {"mean": 1.0, "std": 0.02}
    assert problem.numerics.max_step == 0.01
    assert problem.solver.starts == 3
    # The override is recorded in the dump; the dump loads to the same problem.
    text = dump_problem(problem)
    assert "# override: uncertainty.order=3" in text
    assert load_problem_text(text) == problem


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ("constraints.sigma_facto=2", r"constraints\.sigma_facto: unknown key 'sigma_facto'; "
                                      r"did you mean 'sigma_factor'\? \(set by override "
                                      r"'constraints\.sigma_facto=2'\)"),
        ("links.0.mass=2", r"unknown key 'links'.*set by override 'links\.0\.mass=2'"),
        ("system.links.5.mass=2", r"override 'system\.links\.5\.mass=2': system\.links has no "
                                  r"item '5' \(valid indices: 0\.\.1\)"),
        ("system.links.0.mass=-1", r"system\.links\.0\.mass: must be > 0.*set by override"),
        ("task.q0=[0.1]", r"task\.q0: expected 2 values.*set by override 'task\.q0=\[0\.1\]'"),
        ("name.x=1", r"override 'name\.x=1': name is 'paper-uncertain-effort', not a mapping"),
        ("uncertainty.order", r"override 'uncertainty\.order': expected KEY\.PATH=VALUE"),
        ("=3", r"expected KEY\.PATH=VALUE"),
        ("a..b=3", r"expected KEY\.PATH=VALUE"),
        ("task.q0=[1, 2", r"override 'task\.q0=\[1, 2': bad value: malformed YAML"),
    ],
)
def test_bad_overrides(override: str, match: str) -> None:
    path = PAPER / "uncertain-effort.yaml"
    with pytest.raises(SpecError, match=match) as info:
        load_problem(path, overrides=[override])
    assert info.value.file == str(path)
    assert info.value.line is None


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="no such file") as info:
        load_problem(tmp_path / "missing.yaml")
    assert info.value.file == str(tmp_path / "missing.yaml")
    with pytest.raises(SpecError, match="is a directory"):
        load_problem(tmp_path)
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"name: x\n\xff\xfe\n")
    with pytest.raises(SpecError, match="not UTF-8") as info:
        load_problem(binary)
    assert info.value.line == 2


def test_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + MINIMAL.encode())
    assert isinstance(load_problem(path), Problem)


def test_source_and_overrides_are_not_compared() -> None:
    a = load_problem_text("name: arm\n" + MINIMAL, source="a.yaml")
    b = load_problem_text("name: arm\n" + MINIMAL, source="b.yaml", overrides=["task.duration=2"])
    assert a == b and hash(a) == hash(b)
    assert b.overrides == ("task.duration=2",)


def test_torque_limits_forms() -> None:
    per_joint = load_problem_text(MINIMAL + "controls: {torque_limits: [[-1, 2], [-.inf, 5]]}\n")
    assert per_joint.controls.torque_limits == ((-1.0, 2.0), (-math.inf, 5.0))
    with pytest.raises(SpecError, match="mixing numbers and lists"):
        load_problem_text(MINIMAL + "controls: {torque_limits: [[-1, 2], 5]}\n")
    with pytest.raises(SpecError, match="expected a finite number"):
        load_problem_text(MINIMAL + "controls: {torque_limits: [.nan, 5]}\n")


def test_distribution_support_checks() -> None:
    def with_parameter(spec: str) -> str:
        return MINIMAL + f"uncertainty:\n  parameters:\n    {spec}\n"

    # A normal length 100 std from zero, a gamma gravity: allowed.
    load_problem_text(with_parameter("links.1.length: {distribution: normal, mean: 0.5, "
                                     "std: 0.005}"))
    load_problem_text(with_parameter("gravity: {distribution: gamma, shape: 400, "
                                     "scale: 0.0245}"))
    # A start angle may take any value.
    load_problem_text(with_parameter("q0.0: {distribution: normal, mean: 0, std: 10}"))
    with pytest.raises(SpecError, match=r"com outside \[0, length\]"):
        load_problem_text(with_parameter("links.0.com: {distribution: uniform, low: 0.5, "
                                         "high: 1.5}"))
    with pytest.raises(SpecError, match=r"gravity < 0"):
        load_problem_text(with_parameter("gravity: {distribution: normal, mean: 1, std: 1}"))
    with pytest.raises(SpecError, match=r"joint damping < 0"):
        load_problem_text(with_parameter("joint_damping.0: {distribution: gamma, shape: 2, "
                                         "scale: 1, loc: -1}"))


def test_pose_on_the_wall_is_allowed() -> None:
    # The base sits on the wall line x = 0: distance exactly 0 is inside.
    load_problem(PAPER / "deterministic.yaml", overrides=["task.q0=[pi/2, 0]"])
    with pytest.raises(SpecError, match=r"task\.q0: the start pose has the tip outside"):
        load_problem(PAPER / "deterministic.yaml", overrides=["task.q0=[pi/2, pi/2]"])
