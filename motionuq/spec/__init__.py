"""Problem files: safe ``pi`` arithmetic, YAML with line numbers, frozen dataclasses, checks.

    load_problem(path, overrides=())        file -> Problem (SpecError naming file, line, key)
    load_problem_text(text, source, ...)    text -> Problem
    dump_problem(problem)                   Problem -> YAML text (loads back to an equal one)

Modules: ``schema`` (the resolved problem's records and choice names), ``expr`` (number
arithmetic), ``yaml_source`` (YAML with lines), ``readers`` (typed readers), ``sections``
(one reader per section), ``crosschecks``, ``overrides`` (``--set``), ``dump``, ``load``.
"""

from motionuq.spec.dump import dump_problem
from motionuq.spec.load import load_problem, load_problem_text
from motionuq.spec.schema import (
    AUTO_START_ORDER,
    DEFAULT_MAX_LOO_ERROR,
    DEFAULT_MAX_STEP,
    DEFAULT_METHOD,
    MAX_AUTO_ORDER,
    Constraints,
    Environment,
    Objective,
    Problem,
    Solver,
    UncertainParameter,
    Uncertainty,
    Wall,
    collocation_size,
    propagation_size,
)

__all__ = [
    "AUTO_START_ORDER",
    "DEFAULT_MAX_LOO_ERROR",
    "DEFAULT_MAX_STEP",
    "DEFAULT_METHOD",
    "MAX_AUTO_ORDER",
    "Constraints",
    "Environment",
    "Objective",
    "Problem",
    "Solver",
    "UncertainParameter",
    "Uncertainty",
    "Wall",
    "collocation_size",
    "dump_problem",
    "load_problem",
    "load_problem_text",
    "propagation_size",
]
