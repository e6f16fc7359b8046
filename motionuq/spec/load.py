"""Load and validate problem files.

``load_problem(path)`` reads YAML (with line numbers), applies ``key.path=value`` overrides
(``overrides``), reads every section (``sections``) and runs the checks spanning several
(``crosschecks``), returning a resolved, frozen ``Problem``; ``dump.dump_problem`` writes
it back.

Validation collects every error it can: each field is checked on its own, cross-field checks
(list lengths per joint, control points vs time points, start pose vs obstacles, basis
size) run when the fields they need are valid. The raised SpecError is the first error in
file order; ``error.errors`` holds all of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from motionuq.errors import SpecError
from motionuq.spec.crosschecks import (
    check_path_ends,
    check_pose,
    check_pose_support,
    check_size,
    check_urdf_rates,
    covered_environments,
)
from motionuq.spec.overrides import apply_overrides
from motionuq.spec.readers import Failed, Reader, choice, mapping
from motionuq.spec.schema import FORMULATIONS, INVERSE_MIN_CONTROL_POINTS, Controls, Problem
from motionuq.spec.sections.constraints import CONSTRAINTS_KEYS, read_constraints
from motionuq.spec.sections.controller import CONTROLLER_KEYS, read_controller
from motionuq.spec.sections.controls import CONTROLS_KEYS, read_controls
from motionuq.spec.sections.environment import (
    CIRCLE_KEYS,
    ENVIRONMENT_KEYS,
    WALL_KEYS,
    read_environment,
)
from motionuq.spec.sections.name import default_name, read_name
from motionuq.spec.sections.numerics import NUMERICS_KEYS, read_numerics
from motionuq.spec.sections.objective import OBJECTIVE_KEYS, read_objective
from motionuq.spec.sections.solver import SOLVER_KEYS, read_solver
from motionuq.spec.sections.system import (
    LINK_KEYS,
    SYSTEM_KEYS,
    count_links,
    peek_kind,
    read_system,
)
from motionuq.spec.sections.task import TARGET_KEYS, TASK_KEYS, peek_time_points, read_task
from motionuq.spec.sections.uncertainty import (
    COLLOCATION_KEYS,
    TRUNCATION_KEYS,
    UNCERTAINTY_KEYS,
    read_uncertainty,
)
from motionuq.spec.targets import resolve_target, target_pose_path
from motionuq.spec.yaml_source import load_yaml

TOP_KEYS = (
    "name", "system", "task", "controls", "environment", "objective",
    "constraints", "solver", "numerics", "uncertainty", "formulation", "controller",
)  # fmt: skip

__all__ = [  # the loaders, and the keys of every section (docs/problem-file.md lists them)
    "CIRCLE_KEYS", "COLLOCATION_KEYS", "CONSTRAINTS_KEYS", "CONTROLLER_KEYS", "CONTROLS_KEYS",
    "ENVIRONMENT_KEYS", "LINK_KEYS", "NUMERICS_KEYS", "OBJECTIVE_KEYS", "SOLVER_KEYS",
    "SYSTEM_KEYS", "TARGET_KEYS", "TASK_KEYS", "TOP_KEYS", "TRUNCATION_KEYS",
    "UNCERTAINTY_KEYS", "WALL_KEYS",
    "load_problem", "load_problem_text",
]  # fmt: skip


def read_problem(r: Reader, overrides: tuple[str, ...]) -> Problem:
    """Every section of the document, then the cross checks; Failed once errors are
    recorded."""
    data = mapping(r, (), r.doc.data, TOP_KEYS, ("system", "task"))
    name = r.optional(data, "name", default_name(r.doc.source), read_name, ())
    system = r.attempt(read_system, ("system",), data["system"])
    n_joints = count_links(data["system"])
    kind = peek_kind(data["system"])
    task = r.attempt(read_task, ("task",), data["task"], n_joints, kind)
    time_points = peek_time_points(r, data["task"])
    controls = r.attempt(read_controls, ("controls",), data.get("controls"), n_joints,
                         time_points)
    environment = r.attempt(read_environment, ("environment",), data.get("environment"), kind)
    uncertainty = r.attempt(read_uncertainty, ("uncertainty",), data.get("uncertainty"),
                            system, kind, n_joints, environment)
    objective = r.attempt(read_objective, ("objective",), data.get("objective"), uncertainty)
    constraints = r.attempt(read_constraints, ("constraints",), data.get("constraints"))
    solver = r.attempt(read_solver, ("solver",), data.get("solver"))
    numerics = r.attempt(read_numerics, ("numerics",), data.get("numerics"), kind)
    formulation = r.optional(data, "formulation", "forward", choice, (), FORMULATIONS)
    if not r.failed(formulation, controls) and formulation == "inverse":
        check_inverse_controls(r, controls)
    controller = r.optional(data, "controller", None, read_controller, (), n_joints)
    if controller is not None and not r.failed(controller, formulation) \
            and formulation != "inverse":
        r.note(("controller",), "a controller tracks a planned joint path: it needs "
                                f"formulation: inverse (found formulation: {formulation})")
    if not r.failed(system, task, environment):
        r.attempt(check_pose, ("task", "q0"), task.q0, system, environment)
        for key in ("qd0", "qdf"):
            r.attempt(check_urdf_rates, ("task", key), getattr(task, key), system)
        # A Cartesian target gives qf by inverse kinematics (None until then), clear of the
        # environment and, in an uncertain world, of every environment its covered box holds.
        covered = [] if task.target is None or r.failed(uncertainty, constraints) \
            else covered_environments(environment, uncertainty, constraints.coverage)
        final = task if task.target is None else r.attempt(resolve_target, task, system,
                                                            environment, covered)
        if not r.failed(final):
            r.attempt(check_pose, target_pose_path(final), final.qf, system, environment)
            task = final
    if not r.failed(system, task, environment, uncertainty, constraints) and not r.errors \
            and uncertainty is not None:
        # The poses clear the environment over the box worst-case covers (an uncertain
        # world): the start, and the final pose however it was given.
        for path, pose in ((("task", "q0"), task.q0), (target_pose_path(task), task.qf)):
            r.attempt(check_pose_support, path, pose, system, environment, uncertainty,
                      constraints.coverage)
    if not r.failed(system, task, controls, formulation) and formulation == "inverse" \
            and not r.errors:
        r.attempt(check_path_ends, task, controls, system)
    if not r.failed(system, task, uncertainty):
        r.attempt(check_size, system, task, uncertainty)
    sections = (name, system, task, controls, environment, uncertainty, objective,
                constraints, solver, numerics, formulation, controller)
    if r.failed(*sections) and not r.errors:  # pragma: no cover - a safety net
        r.note((), "invalid problem")
    if r.errors:
        raise Failed
    return Problem(
        name=name, system=system, task=task, controls=controls, environment=environment,
        objective=objective, constraints=constraints, solver=solver, numerics=numerics,
        uncertainty=uncertainty, formulation=formulation, controller=controller,
        source=r.doc.source,
        overrides=overrides,
    )


def check_inverse_controls(r: Reader, controls: Controls) -> None:
    """The inverse formulation fixes the first two and last two joint-path control points
    (q and qd at both ends): at least one must stay free for a degree >= 2 spline."""
    if controls.degree < 2:
        r.note(("controls", "degree"),
               "formulation: inverse needs joint accelerations: degree >= 2")
    elif controls.control_points < INVERSE_MIN_CONTROL_POINTS:
        r.note(("controls", "control_points"),
               f"formulation: inverse fixes four control points (q and qd at both ends); "
               f"{controls.control_points} leave none free (need at least "
               f"{INVERSE_MIN_CONTROL_POINTS})")


def load_problem_text(
    text: str, source: str = "<string>", overrides: Sequence[str] = ()
) -> Problem:
    """The Problem of YAML ``text``; ``source`` names it in messages. SpecError (with
    ``.errors``, every error found) if invalid."""
    document = load_yaml(text, source)
    overrides = tuple(overrides)
    apply_overrides(document, overrides)
    reader = Reader(document)
    try:
        return read_problem(reader, overrides)
    except Failed:
        pass
    except SpecError as error:  # a reader's error that stops the whole document
        reader.errors.append(error)
    reader.raise_errors()
    raise AssertionError("unreachable: raise_errors raised")  # pragma: no cover


def load_problem(path: str | Path, overrides: Sequence[str] = ()) -> Problem:
    """The Problem of the YAML file at ``path`` with ``overrides`` (``key.path=value``)
    applied. SpecError if the file cannot be read or is invalid."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise SpecError("no such file", file=source) from None
    except IsADirectoryError:
        raise SpecError("is a directory, not a problem file", file=source) from None
    except OSError as error:
        raise SpecError(f"cannot read: {error.strerror or error}", file=source) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise SpecError(f"not UTF-8 text (byte {error.start})", file=source,
                        line=line) from None
    return load_problem_text(text, source=source, overrides=overrides)
