"""``task``: move from (q0 [rad], qd0 [rad/s]) to (qf, qdf) in ``duration`` [s], on a grid
of ``time_points`` instants. Vectors have one entry per joint (velocities default to 0)."""

from __future__ import annotations

from typing import Any

from motionuq.errors import SpecError
from motionuq.spec.readers import FAILED, Failed, Reader, integer, mapping, number, vector
from motionuq.spec.roots import N_JOINTS
from motionuq.spec.schema import Task
from motionuq.spec.yaml_source import KeyPath

TASK_KEYS = ("duration", "q0", "qd0", "qf", "qdf", "time_points")
_UNITS = {"q0": "rad", "qf": "rad", "qd0": "rad/s", "qdf": "rad/s"}


def peek_time_points(r: Reader, raw_task: Any) -> int | None:
    """``task.time_points`` (or its default) when valid, for the controls; else None (the
    task reader reports it)."""
    if not isinstance(raw_task, dict):
        return None
    value = raw_task.get("time_points", Task.__dataclass_fields__["time_points"].default)
    try:
        return integer(r, ("task", "time_points"), value, ge=2)
    except SpecError:
        return None  # reported by read_task()


def read_task(r: Reader, path: KeyPath, raw: Any, n_joints: int | None) -> Task:
    """``n_joints`` None: the links are invalid (and reported); the vectors are not read."""
    raw = mapping(r, path, raw, TASK_KEYS, ("duration", "q0", "qf"), null_is_empty=False)
    duration = r.attempt(number, (*path, "duration"), raw["duration"], gt=0.0,
                         what="duration [s]")
    time_points = r.optional(raw, "time_points", 101, integer, path, ge=2,
                             what="time grid points")
    values: dict[str, Any] = {}
    for key in ("q0", "qd0", "qf", "qdf"):
        if n_joints is None:
            values[key] = FAILED  # reported with the links
        else:
            values[key] = r.optional(raw, key, None, vector, path, n_joints,
                                     f"one per joint, {_UNITS[key]}", follows=N_JOINTS)
    if r.failed(duration, time_points, *values.values()):
        raise Failed
    return Task(duration=duration, time_points=time_points, **values)
