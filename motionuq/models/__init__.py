"""Arm models behind one interface (`motionuq.models.base`), chosen by the problem's kind.

`MODEL_KINDS` is the one table from a problem file's `system.kind` to its implementation:
how to build the model (`ArmModel`) and the environment (`Environment`) of a problem.
Nothing outside this package names an implementation; to add a kind, write its package
beside `planar/` and add a row here (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from motionuq.models.base import ArmModel, Clearances, Environment, Motion, Systems
from motionuq.models.planar.from_spec import planar_environment, planar_model


@dataclass(frozen=True)
class ModelKind:
    """How a problem of one `system.kind` becomes a model and an environment."""

    model: Callable[[Any], ArmModel]
    environment: Callable[[Any], Environment]


MODEL_KINDS: dict[str, ModelKind] = {
    "planar-serial": ModelKind(model=planar_model, environment=planar_environment),
}


def _kind(problem: Any) -> ModelKind:
    kind = problem.system.kind
    if kind not in MODEL_KINDS:
        raise ValueError(f"unknown system kind {kind!r}; valid: {sorted(MODEL_KINDS)}")
    return MODEL_KINDS[kind]


def build_model(problem: Any) -> ArmModel:
    """The arm model of a problem (a `motionuq.spec.Problem`)."""
    return _kind(problem).model(problem)


def build_environment(problem: Any) -> Environment:
    """The environment of a problem (a `motionuq.spec.Problem`)."""
    return _kind(problem).environment(problem)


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
]
