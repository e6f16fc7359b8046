"""Arm models behind one interface (`motionuq.models.base`), chosen by the problem's kind.

`MODEL_KINDS` is the one table from a problem file's `system.kind` to its implementation:
how to build the model (`ArmModel`) and the environment (`Environment`) of a problem.
Nothing outside this package names an implementation; to add a kind, write its package
beside `planar/` and add a row here (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from motionuq.models.base import ArmModel, Clearances, Environment, Motion, Systems
from motionuq.models.planar import paths as planar_paths
from motionuq.models.planar.from_spec import (
    planar_environment,
    planar_model,
    planar_pose_clearances,
)
from motionuq.models.urdf import checks as urdf_checks
from motionuq.models.urdf.from_spec import (
    urdf_environment,
    urdf_model,
    urdf_pose_clearances,
    urdf_solve_target,
)
from motionuq.models.world import (
    WorldModel,
    environment_of,
    is_environment_path,
    parse_environment_path,
)
from motionuq.uq.distributions import make_distribution


@dataclass(frozen=True)
class ModelKind:
    """What a problem of one `system.kind` needs of its implementation.

    model, environment: build them from a problem (read by attribute, `motionuq.spec`
    records); parse_path: the one parser of the kind's uncertain parameter paths (raises
    ValueError naming the valid forms); pose_clearances(system, environment, q): signed
    distances of one pose of the nominal arm, for the problem file's pose checks (None:
    not available, the checks are skipped).

    A kind whose robot lives outside the problem file (a URDF) also has
    check_system(system): the errors only the robot can tell of a read ``system`` record,
    as (key path, message) pairs the spec reports with their lines; and
    derive_system(system): the values the resolved record takes from the robot (a mapping
    of field name to plain data), called once check_system found nothing. Both None for a
    kind whose file says everything (planar).

    solve_target(system, environment, target, q0, *, position_tolerance,
    orientation_tolerance, given=None): the inverse kinematics of a Cartesian target
    (`task.target`), an outcome read by attribute (frame_issue, solution, best, collision,
    seeds, reached: `motionuq.models.urdf.ik.TargetOutcome`); None for a kind without
    targets (planar).
    """

    model: Callable[[Any], ArmModel]
    environment: Callable[[Any], Environment]
    parse_path: Callable[[str], Any]
    pose_clearances: Callable[[Any, Any, Any], Clearances | None]
    check_system: Callable[[Any], list[tuple[tuple[str | int, ...], str]]] | None = None
    derive_system: Callable[[Any], dict[str, Any]] | None = None
    solve_target: Callable[..., Any] | None = None

MODEL_KINDS: dict[str, ModelKind] = {
    "planar-serial": ModelKind(
        model=planar_model,
        environment=planar_environment,
        parse_path=planar_paths.parse_path,
        pose_clearances=planar_pose_clearances,
    ),
    "urdf": ModelKind(
        model=urdf_model,
        environment=urdf_environment,
        parse_path=urdf_checks.parse_path,
        pose_clearances=urdf_pose_clearances,
        check_system=urdf_checks.check_system,
        derive_system=urdf_checks.derive_system,
        solve_target=urdf_solve_target,
    ),
}


def kind(name: str) -> ModelKind:
    """The implementation of a `system.kind` (ValueError for an unknown one)."""
    if name not in MODEL_KINDS:
        raise ValueError(f"unknown system kind {name!r}; valid: {sorted(MODEL_KINDS)}")
    return MODEL_KINDS[name]


def _paths(problem: Any) -> tuple[str, ...]:
    return tuple(problem.uncertainty.paths) if problem.is_uncertain else ()


def build_model(problem: Any) -> ArmModel:
    """The arm model of a problem (a `motionuq.spec.Problem`); with uncertain environment
    paths, the robot of its own paths behind the full parameter vector (`WorldModel`)."""
    paths = _paths(problem)
    build = kind(problem.system.kind).model
    if not any(is_environment_path(p) for p in paths):
        return build(problem)
    robot = tuple(p for p in problem.uncertainty.parameters if not is_environment_path(p.path))
    uncertainty = replace(problem.uncertainty, parameters=robot) if robot else None
    return WorldModel(build(replace(problem, uncertainty=uncertainty)), paths)


def build_environment(problem: Any) -> Environment:
    """The environment of a problem (a `motionuq.spec.Problem`): the nominal one, every
    uncertain environment parameter at its distribution's mean (a batch of one sample)."""
    environment = kind(problem.system.kind).environment(problem)
    parameters = [p for p in problem.uncertainty.parameters if is_environment_path(p.path)] \
        if problem.is_uncertain else []
    if not parameters:
        return environment
    means = [make_distribution(p.distribution, p.params).mean for p in parameters]
    paths = tuple(parse_environment_path(p.path) for p in parameters)
    return environment.sampled(paths, np.array([means], dtype=float))


__all__ = [
    "MODEL_KINDS",
    "ArmModel",
    "Clearances",
    "Environment",
    "ModelKind",
    "Motion",
    "Systems",
    "build_environment",
    "build_model",
    "environment_of",
    "is_environment_path",
    "parse_environment_path",
]
