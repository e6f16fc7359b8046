"""``controller``: joint PD tracking of the planned path (with ``formulation: inverse``).

kind (``pd``); kp [N m/rad] and kd [N m s/rad]: one gain per joint, or one number for
every joint, each >= 0; both default to DEFAULT_KP and DEFAULT_KD per joint. ``controller:
null`` is no controller (the path itself is the plan: position control)."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, mapping, number, vector
from motionuq.spec.roots import N_JOINTS
from motionuq.spec.schema import CONTROLLER_KINDS, Controller
from motionuq.spec.yaml_source import KeyPath

CONTROLLER_KEYS = ("kind", "kp", "kd")

DEFAULT_KP = 100.0
"""[N m/rad] per joint: a 0.1 rad tracking error asks for 10 N m."""
DEFAULT_KD = 20.0
"""[N m s/rad] per joint (a fifth of kp: near critical damping for unit inertias)."""


def read_controller(
    r: Reader, path: KeyPath, raw: Any, n_joints: int | None
) -> Controller | None:
    if raw is None:  # `controller: null` (e.g. --set controller=null): open loop
        return None
    raw = mapping(r, path, raw, CONTROLLER_KEYS, ("kind",), null_is_empty=False)
    kind = r.attempt(choice, (*path, "kind"), raw["kind"], CONTROLLER_KINDS)
    kp = r.optional(raw, "kp", DEFAULT_KP, read_gains, path, n_joints, "N m/rad")
    kd = r.optional(raw, "kd", DEFAULT_KD, read_gains, path, n_joints, "N m s/rad")
    if r.failed(kind, kp, kd):
        raise Failed
    n = n_joints or 1
    return Controller(kind=kind, kp=_per_joint(kp, n), kd=_per_joint(kd, n))


def read_gains(
    r: Reader, path: KeyPath, raw: Any, n_joints: int | None, unit: str
) -> float | tuple[float, ...]:
    """One gain per joint (a list of n_joints numbers) or one for every joint, each >= 0."""
    if isinstance(raw, list):
        if n_joints is None:  # the joints are unknown (the system failed): check entries only
            values = [r.attempt(number, (*path, i), v, ge=0.0) for i, v in enumerate(raw)]
            if r.failed(*values):
                raise Failed
            return tuple(values)
        return vector(r, path, raw, n_joints, f"one gain per joint, {unit}", N_JOINTS,
                      ge=0.0)
    return number(r, path, raw, ge=0.0, what=f"gain [{unit}]")


def _per_joint(gain: float | tuple[float, ...], n: int) -> tuple[float, ...]:
    return tuple(gain) if isinstance(gain, tuple) else (float(gain),) * n
