"""``solver``: SLSQP max_iterations, tolerance, warm_start (deterministic or none) and the
number of starts."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, integer, mapping, number
from motionuq.spec.schema import WARM_STARTS, Solver
from motionuq.spec.yaml_source import KeyPath

SOLVER_KEYS = ("max_iterations", "tolerance", "warm_start", "starts")


def read_solver(r: Reader, path: KeyPath, raw: Any) -> Solver:
    raw = mapping(r, path, raw, SOLVER_KEYS)
    defaults = Solver()
    iterations = r.optional(raw, "max_iterations", defaults.max_iterations, integer, path,
                            ge=1)
    tolerance = r.optional(raw, "tolerance", defaults.tolerance, number, path, gt=0.0)
    warm = r.optional(raw, "warm_start", defaults.warm_start, choice, path, WARM_STARTS)
    starts = r.optional(raw, "starts", defaults.starts, integer, path, ge=1)
    if r.failed(iterations, tolerance, warm, starts):
        raise Failed
    return Solver(max_iterations=iterations, tolerance=tolerance, warm_start=warm,
                  starts=starts)
