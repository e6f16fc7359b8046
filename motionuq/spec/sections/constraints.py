"""``constraints``: sigma_factor k of mean - k std (mode ``sigma``), ``worst-case`` over
the support (unbounded inputs cut to the central box of probability ``coverage``) or
``chance`` (the share of systems keeping every constraint at least ``probability``, in
(0, 1); read in every mode, used in ``chance``); ``terminal`` conditions on the mean or
none."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, mapping, number
from motionuq.spec.schema import CONSTRAINT_MODES, TERMINAL_MODES, Constraints
from motionuq.spec.yaml_source import KeyPath

CONSTRAINTS_KEYS = ("sigma_factor", "mode", "coverage", "terminal", "probability")


def read_constraints(r: Reader, path: KeyPath, raw: Any) -> Constraints:
    raw = mapping(r, path, raw, CONSTRAINTS_KEYS)
    defaults = Constraints()
    sigma = r.optional(raw, "sigma_factor", defaults.sigma_factor, number, path, ge=0.0,
                       what="k in mean - k std")
    mode = r.optional(raw, "mode", defaults.mode, choice, path, CONSTRAINT_MODES)
    coverage = r.optional(raw, "coverage", defaults.coverage, number, path, gt=0.0, lt=1.0,
                          what="a probability")
    terminal = r.optional(raw, "terminal", defaults.terminal, choice, path, TERMINAL_MODES)
    probability = r.optional(raw, "probability", defaults.probability, number, path, gt=0.0,
                             lt=1.0, what="a probability")
    if r.failed(sigma, mode, coverage, terminal, probability):
        raise Failed
    return Constraints(sigma_factor=sigma, mode=mode, coverage=coverage, terminal=terminal,
                       probability=probability)
