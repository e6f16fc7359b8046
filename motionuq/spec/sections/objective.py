"""``objective``: weights (>= 0, not all zero) of effort [N^2 m^2], terminal_variance
[m^2] (needs an ``uncertainty`` section), terminal_mean_error [m^2] and power [W^2]."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import Failed, Reader, mapping, number
from motionuq.spec.schema import Objective
from motionuq.spec.yaml_source import KeyPath

OBJECTIVE_KEYS = ("effort", "terminal_variance", "terminal_mean_error", "power")
_STATISTICAL = ("terminal_variance",)
"""Terms that are zero for a deterministic problem."""


def read_objective(r: Reader, path: KeyPath, raw: Any, uncertainty: Any) -> Objective:
    """``uncertainty``: the read uncertainty section (None when deterministic)."""
    raw = mapping(r, path, raw, OBJECTIVE_KEYS)
    defaults = Objective()
    weights = {key: r.optional(raw, key, getattr(defaults, key), number, path, ge=0.0,
                               what="a weight")
               for key in OBJECTIVE_KEYS}
    if r.failed(*weights.values()):
        raise Failed
    if not any(weights.values()):
        raise r.error(path, "all objective weights are zero; give at least one "
                            f"positive weight ({', '.join(OBJECTIVE_KEYS)})")
    if uncertainty is None and not any(
        value for key, value in weights.items() if key not in _STATISTICAL
    ):
        raise r.error(
            (*path, "terminal_variance"),
            "a deterministic problem has zero terminal variance; add an 'uncertainty' "
            "section or weight another term")
    return Objective(**weights)
