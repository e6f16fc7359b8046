"""Shared helpers of the tests (not a test module)."""

from __future__ import annotations

from pathlib import Path

from motionuq.spec import Problem, load_problem

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
# A smaller version of the paper problem so that a sweep takes seconds: fewer grid points,
# control points and a lower order change the numbers, not the machinery under test.
SMALL = ("uncertainty.order=2", "task.time_points=41", "controls.control_points=8")


def small_paper_problem() -> Problem:
    return load_problem(PAPER, overrides=SMALL)
