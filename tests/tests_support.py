"""Shared helpers of the tests (not a test module)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motionuq.spec import Problem, load_problem

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
# A smaller version of the paper problem so that a sweep takes seconds: fewer grid points,
# control points and a lower order change the numbers, not the machinery under test. Its
# order-2 surrogate has a pooled LOO error of about 0.21, above the default
# uncertainty.max_loo_error (0.1), which would make every solve `inaccurate`: the
# threshold is raised for these machinery tests (tests/test_status_guarantees.py holds
# the default's verdict).
SMALL = (
    "uncertainty.order=2",
    "task.time_points=41",
    "controls.control_points=8",
    "uncertainty.max_loo_error=0.5",
)


def small_paper_problem() -> Problem:
    return load_problem(PAPER, overrides=SMALL)


# The tolerance policy (tests/README.md): no tolerance below this, relative to the size of
# the operands (about 450 ulps of 1).
ROUNDING_FLOOR = 1e-13
UNIT_ROUNDOFF = float(np.finfo(float).eps)  # 2**-52: one ulp of 1.0


def rounding_tolerance(scale: float = 1.0, operations: int = 1) -> float:
    """Rounding allowance of a chain of `operations` floating-point operations on operands
    of size `scale` (units of the quantity): scale · max(ROUNDING_FLOOR, 4u · operations),
    u = 2⁻⁵², each operation or library function counted as 4 ulps (tests/README.md)."""
    return float(scale) * max(ROUNDING_FLOOR, 4.0 * UNIT_ROUNDOFF * operations)
