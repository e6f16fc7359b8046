"""Problem files: safe ``pi`` arithmetic, YAML with line numbers, frozen dataclasses, checks.

    load_problem(path, overrides=())        file -> Problem (SpecError naming file, line, key)
    load_problem_text(text, source, ...)    text -> Problem
    dump_problem(problem)                   Problem -> YAML text (loads back to an equal one)
"""

from motionuq.spec.expr import parse_number
from motionuq.spec.load import apply_overrides, dump_problem, load_problem, load_problem_text
from motionuq.spec.model import (
    COLLOCATION_RULES,
    DEFAULT_MAX_STEP,
    DEFAULT_METHOD,
    DISTRIBUTIONS,
    INTEGRATION_METHODS,
    MAX_PROPAGATION_ELEMENTS,
    Circle,
    Collocation,
    Constraints,
    Controls,
    Environment,
    Link,
    Numerics,
    Objective,
    Problem,
    Solver,
    System,
    Task,
    Truncation,
    UncertainParameter,
    Uncertainty,
    Wall,
    collocation_size,
    propagation_size,
    total_degree_basis_size,
)

__all__ = [
    "COLLOCATION_RULES",
    "DEFAULT_MAX_STEP",
    "DEFAULT_METHOD",
    "DISTRIBUTIONS",
    "INTEGRATION_METHODS",
    "MAX_PROPAGATION_ELEMENTS",
    "Circle",
    "Collocation",
    "Constraints",
    "Controls",
    "Environment",
    "Link",
    "Numerics",
    "Objective",
    "Problem",
    "Solver",
    "System",
    "Task",
    "Truncation",
    "UncertainParameter",
    "Uncertainty",
    "Wall",
    "apply_overrides",
    "collocation_size",
    "dump_problem",
    "load_problem",
    "load_problem_text",
    "parse_number",
    "propagation_size",
    "total_degree_basis_size",
]
