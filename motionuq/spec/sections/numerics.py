"""``numerics``: integration method, largest step max_step [s] (null = one step per grid
interval and knot), the seed of random choices and the true-dynamics reference integrator."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, integer, mapping, number
from motionuq.spec.schema import (
    DEFAULT_MAX_STEP,
    DEFAULT_METHOD,
    DEFAULT_REFERENCE,
    INTEGRATION_METHODS,
    REFERENCE_ENGINES,
    Numerics,
)
from motionuq.spec.yaml_source import KeyPath

NUMERICS_KEYS = ("method", "max_step", "seed", "reference")


def read_numerics(r: Reader, path: KeyPath, raw: Any) -> Numerics:
    raw = mapping(r, path, raw, NUMERICS_KEYS)
    method = r.optional(raw, "method", DEFAULT_METHOD, choice, path, INTEGRATION_METHODS)
    max_step = DEFAULT_MAX_STEP
    if raw.get("max_step") is not None:
        max_step = r.optional(raw, "max_step", None, number, path, gt=0.0,
                              what="largest step [s], or null")
    seed = r.optional(raw, "seed", 0, integer, path, ge=0)
    reference = r.optional(raw, "reference", DEFAULT_REFERENCE, choice, path, REFERENCE_ENGINES)
    if r.failed(method, max_step, seed, reference):
        raise Failed
    return Numerics(method=method, max_step=max_step, seed=seed, reference=reference)
