"""``task``: move from (q0 [rad], qd0 [rad/s]) to (qf, qdf) in ``duration`` [s], on a grid
of ``time_points`` instants. Vectors have one entry per joint (velocities default to 0).

For a URDF robot ``target`` may replace ``qf`` (exactly one of the two): a Cartesian target,
``position`` [m], ``orientation`` (roll, pitch, yaw [rad]) or null, ``frame`` (default: the
end effector's), and ``qf``, the joint angles it was resolved to (written by the resolved
dump; given, they are checked against the target instead of searched). The reader keeps
the target as read; `motionuq.spec.targets` resolves it once the system and the environment
are read."""

from __future__ import annotations

from typing import Any

from motionuq.errors import SpecError
from motionuq.spec.readers import (
    FAILED,
    Failed,
    Reader,
    describe,
    integer,
    mapping,
    number,
    vector,
)
from motionuq.spec.roots import N_JOINTS
from motionuq.spec.schema import URDF_KIND, Target, Task
from motionuq.spec.yaml_source import KeyPath

TASK_KEYS = ("duration", "q0", "qd0", "qf", "qdf", "time_points", "target")
TARGET_KEYS = ("position", "orientation", "frame", "qf")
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


def read_task(r: Reader, path: KeyPath, raw: Any, n_joints: int | None,
              kind: str | None = None) -> Task:
    """``n_joints`` None: the links are invalid (and reported); the vectors are not read.
    ``kind``: the system's (None when in error): a target needs a URDF robot."""
    raw = mapping(r, path, raw, TASK_KEYS, ("duration", "q0"), null_is_empty=False)
    duration = r.attempt(number, (*path, "duration"), raw["duration"], gt=0.0,
                         what="duration [s]")
    time_points = r.optional(raw, "time_points", 101, integer, path, ge=2,
                             what="time grid points")
    exactly_one = ("qf" in raw) != ("target" in raw)
    if "qf" in raw and "target" in raw:
        r.note(path, "give either qf (the final joint angles) or target (a Cartesian "
                     "target of a URDF robot), not both")
    elif "qf" not in raw and "target" not in raw:
        r.note(path, "required key is missing: give qf (the final joint angles, rad) or, for "
                     "a URDF robot, target ({position: [x, y, z], orientation: [roll, pitch, "
                     "yaw] or null, frame: NAME})")
    target = r.optional(raw, "target", None, read_target, path, n_joints, kind)
    values: dict[str, Any] = {}
    for key in ("q0", "qd0", "qf", "qdf"):
        if n_joints is None:
            values[key] = FAILED  # reported with the links
        else:
            values[key] = r.optional(raw, key, None, vector, path, n_joints,
                                     f"one per joint, {_UNITS[key]}", follows=N_JOINTS)
    if r.failed(duration, time_points, target, *values.values()) or not exactly_one:
        raise Failed
    if target is not None:
        target, values["qf"] = target
    return Task(duration=duration, time_points=time_points, target=target, **values)


def read_target(r: Reader, path: KeyPath, raw: Any, n_joints: int | None,
                kind: str | None) -> tuple[Target, tuple[float, ...] | None]:
    """(the target, its given ``qf`` or None). The frame stays None when not given (the
    end effector's, filled in on resolution)."""
    if kind is not None and kind != URDF_KIND:
        raise r.error(path, f"a Cartesian target needs a URDF robot (system.kind: {URDF_KIND}; "
                            f"found {kind}): give task.qf, the final joint angles")
    raw = mapping(r, path, raw, TARGET_KEYS, ("position",), null_is_empty=False)
    position = r.attempt(vector, (*path, "position"), raw["position"], 3,
                         "x, y, z in m, in the world")
    orientation = r.optional(raw, "orientation", None, _orientation, path)
    frame = r.optional(raw, "frame", None, _frame, path)
    qf: Any = None
    if n_joints is None:
        qf = FAILED  # reported with the joints
    elif "qf" in raw:
        qf = r.attempt(vector, (*path, "qf"), raw["qf"], n_joints, "one per joint, rad",
                       follows=N_JOINTS)
    if r.failed(position, orientation, frame, qf):
        raise Failed
    return Target(position=position, orientation=orientation, frame=frame), qf


def _orientation(r: Reader, path: KeyPath, raw: Any) -> tuple[float, ...] | None:
    if raw is None:
        return None
    return vector(r, path, raw, 3, "roll, pitch, yaw in rad, in the world; or null")


def _frame(r: Reader, path: KeyPath, raw: Any) -> str:
    if not isinstance(raw, str) or not raw.strip():
        raise r.error(path, f"expected a frame name of the URDF, found {describe(raw)}")
    return raw
