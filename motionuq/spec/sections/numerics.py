"""``numerics``: integration method, largest step max_step [s] (null = one step per grid
interval and knot), the seed of random choices, the true-dynamics reference integrator and
the closed loop's integrator."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, integer, mapping, number
from motionuq.spec.schema import (
    CLOSED_LOOP_INTEGRATORS,
    DEFAULT_CLOSED_LOOP_INTEGRATOR,
    DEFAULT_MAX_STEP,
    DEFAULT_METHOD,
    DEFAULT_REFERENCE,
    DEFAULT_URDF_CLOSED_LOOP_INTEGRATOR,
    INTEGRATION_METHODS,
    REFERENCE_ENGINES,
    URDF_KIND,
    Numerics,
)
from motionuq.spec.yaml_source import KeyPath

NUMERICS_KEYS = ("method", "max_step", "seed", "reference", "closed_loop_integrator")


def read_numerics(r: Reader, path: KeyPath, raw: Any, kind: str | None = None) -> Numerics:
    """The section; kind: the system's (`system.kind`), which sets the closed loop's default
    integrator (implicit for a URDF robot, explicit for a planar arm)."""
    raw = mapping(r, path, raw, NUMERICS_KEYS)
    method = r.optional(raw, "method", DEFAULT_METHOD, choice, path, INTEGRATION_METHODS)
    max_step = DEFAULT_MAX_STEP
    if raw.get("max_step") is not None:
        max_step = r.optional(raw, "max_step", None, number, path, gt=0.0,
                              what="largest step [s], or null")
    seed = r.optional(raw, "seed", 0, integer, path, ge=0)
    reference = r.optional(raw, "reference", DEFAULT_REFERENCE, choice, path, REFERENCE_ENGINES)
    default = (DEFAULT_URDF_CLOSED_LOOP_INTEGRATOR if kind == URDF_KIND
               else DEFAULT_CLOSED_LOOP_INTEGRATOR)  # fmt: skip
    closed_loop = r.optional(raw, "closed_loop_integrator", default,
                             choice, path, CLOSED_LOOP_INTEGRATORS)  # fmt: skip
    if r.failed(method, max_step, seed, reference, closed_loop):
        raise Failed
    return Numerics(method=method, max_step=max_step, seed=seed, reference=reference,
                    closed_loop_integrator=closed_loop)  # fmt: skip
