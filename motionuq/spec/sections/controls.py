"""``controls``: torques [N m] as B-splines of ``degree`` with ``control_points`` per joint
(degree < control_points <= task.time_points), ``torque_limits`` (one pair [low, high] for
every joint, or one per joint; +-.inf = unbounded) and optional ``initial`` control points
(control_points x n_joints, inside the limits)."""

from __future__ import annotations

import math
from typing import Any

from motionuq.spec.readers import (
    FAILED,
    Failed,
    Reader,
    describe,
    fmt,
    integer,
    mapping,
    number,
    vector,
)
from motionuq.spec.roots import N_JOINTS
from motionuq.spec.schema import Controls
from motionuq.spec.yaml_source import KeyPath

CONTROLS_KEYS = ("degree", "control_points", "torque_limits", "initial")


def read_controls(
    r: Reader, path: KeyPath, raw: Any, n_joints: int | None, time_points: int | None
) -> Controls:
    """``n_joints``, ``time_points`` None: invalid elsewhere (and reported there)."""
    raw = mapping(r, path, raw, CONTROLS_KEYS)
    degree = r.optional(raw, "degree", 3, integer, path, ge=1, what="B-spline degree")
    n_ctrl = r.optional(raw, "control_points", 12, integer, path, ge=1,
                        what="control points per joint")
    if not r.failed(degree, n_ctrl) and degree >= n_ctrl:
        at = path + (("degree",) if "degree" in raw else ("control_points",))
        r.note(at, f"degree {degree} needs more control points than {n_ctrl} (degree < "
                   "control_points)")
        n_ctrl = FAILED
    if not r.failed(n_ctrl) and time_points is not None and n_ctrl > time_points:
        r.note((*path, "control_points"),
               f"{n_ctrl} control points are more than the {time_points} time points "
               "(task.time_points); the torques would not be determined by the grid")
        n_ctrl = FAILED
    if n_joints is None:
        raise Failed
    limits = r.optional(raw, "torque_limits", ((-math.inf, math.inf),) * n_joints,
                        read_torque_limits, path, n_joints)
    initial = None
    if not r.failed(n_ctrl):
        initial = r.optional(raw, "initial", None, read_initial, path, n_ctrl, n_joints)
    if r.failed(degree, n_ctrl, limits, initial):
        raise Failed
    if initial is not None:
        check_initial(r, (*path, "initial"), initial, limits)
    return Controls(degree=degree, control_points=n_ctrl, torque_limits=limits,
                    initial=initial)


def read_torque_limits(
    r: Reader, path: KeyPath, raw: Any, n_joints: int
) -> tuple[tuple[float, float], ...]:
    shape = (f"a pair [low, high] for every joint or one pair per joint "
             f"({n_joints} pairs), N m")
    if not isinstance(raw, list):
        raise r.error(path, f"expected {shape}; found {describe(raw)}")
    if len(raw) == 2 and not any(isinstance(item, list) for item in raw):
        return (read_pair(r, path, raw),) * n_joints
    if not all(isinstance(item, list) for item in raw):
        raise r.error(path, f"expected {shape}; found a list mixing numbers and lists")
    if len(raw) != n_joints:
        raise r.error(path, f"expected {n_joints} pairs (one per joint), found {len(raw)}",
                      N_JOINTS)
    pairs = [r.attempt(read_pair, (*path, i), item) for i, item in enumerate(raw)]
    if r.failed(*pairs):
        raise Failed
    return tuple(pairs)


def read_pair(r: Reader, path: KeyPath, raw: Any) -> tuple[float, float]:
    if not isinstance(raw, list) or len(raw) != 2:
        found = f"{len(raw)} values" if isinstance(raw, list) else describe(raw)
        raise r.error(path, f"expected a pair [low, high] of torques [N m], found {found}")
    low = r.attempt(number, (*path, 0), raw[0], allow_inf=True)
    high = r.attempt(number, (*path, 1), raw[1], allow_inf=True)
    if r.failed(low, high):
        raise Failed
    if not low < high:
        raise r.error(path, f"inverted bounds: low {fmt(low)} must be < high {fmt(high)}")
    return (low, high)


def read_initial(
    r: Reader, path: KeyPath, raw: Any, n_ctrl: int, n_joints: int
) -> tuple[tuple[float, ...], ...] | None:
    if raw is None:
        return None
    if not isinstance(raw, list):
        raise r.error(path, f"expected {n_ctrl} rows of {n_joints} torques "
                            f"(control_points x n_joints), found {describe(raw)}")
    if len(raw) != n_ctrl:
        raise r.error(path, f"expected {n_ctrl} rows (control_points x n_joints = "
                            f"{n_ctrl} x {n_joints}), found {len(raw)}")
    rows = [r.attempt(vector, (*path, i), row, n_joints, "one torque per joint", N_JOINTS)
            for i, row in enumerate(raw)]
    if r.failed(*rows):
        raise Failed
    return tuple(rows)


def check_initial(
    r: Reader, path: KeyPath, initial: tuple[tuple[float, ...], ...],
    limits: tuple[tuple[float, float], ...],
) -> None:
    """Record every initial control point outside its joint's torque limits."""
    for i, row in enumerate(initial):
        for j, value in enumerate(row):
            low, high = limits[j]
            if not low <= value <= high:
                r.note((*path, i, j),
                       f"initial control point {fmt(value)} outside torque_limits of joint "
                       f"{j} [{fmt(low)}, {fmt(high)}]")
