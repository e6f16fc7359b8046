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
    DEFAULT_MAX_STEP,
    DEFAULT_METHOD,
    Constraints,
    Environment,
    Objective,
    Problem,
    Solver,
    UncertainParameter,
    Wall,
    collocation_size,
    propagation_size,
)

__all__ = [
    "DEFAULT_MAX_STEP",
    "DEFAULT_METHOD",
    "Constraints",
    "Environment",
    "Objective",
    "Problem",
    "Solver",
    "UncertainParameter",
    "Wall",
    "collocation_size",
    "dump_problem",
    "load_problem",
    "load_problem_text",
    "propagation_size",
]
