"""Test-only start-up hook that makes a loky worker process SIGKILL itself mid-item.

tests/test_worker_death.py puts this folder on PYTHONPATH of a `motionuq` subprocess, so
Python imports this module at the start of that process and of every process it spawns.
It does nothing unless MOTIONUQ_TEST_KILL is set, and nothing outside loky worker
processes (the main process and loky's resource trackers are left alone). In a worker it
wraps the function the worker is sent:

- MOTIONUQ_TEST_KILL=problem:NAME  `motionuq.commands.batch.solve_problem` dies on problem NAME;
- MOTIONUQ_TEST_KILL=weight:W       `motionuq.planning.pareto.solve_point` dies on weight W.

MOTIONUQ_TEST_KILL_AFTER=PATH makes the doomed worker first wait (at most 60 s) until PATH
is written (created, or replaced by a new version) after the doomed item started: the
result file of a problem the other worker solves, or the sweep file that gains the point
the other worker solves. So the kill lands when the run has finished and saved some work
that was dispatched together with the doomed item.
No production code knows about this hook: the worker dies as one killed by the OOM killer.
"""

from __future__ import annotations

import os
import signal
import sys
import time
from collections.abc import Callable
from typing import Any


def _version(path: str) -> tuple[int, int, int] | None:
    """What identifies one version of the file at `path` (None: no file)."""
    try:
        stat = os.stat(path)
    except FileNotFoundError:
        return None
    return stat.st_ino, stat.st_mtime_ns, stat.st_size


def _die_when_ready() -> None:
    """Wait until MOTIONUQ_TEST_KILL_AFTER is written (if set), then SIGKILL this process."""
    after = os.environ.get("MOTIONUQ_TEST_KILL_AFTER")
    if after:
        started = _version(after)
        deadline = time.monotonic() + 60.0
        while _version(after) == started and time.monotonic() < deadline:
            time.sleep(0.02)
    os.kill(os.getpid(), signal.SIGKILL)


def _wrap(function: Callable[[Any], Any], doomed: Callable[[Any], bool]) -> Callable[[Any], Any]:
    def wrapper(item: Any) -> Any:
        if doomed(item):
            _die_when_ready()
        return function(item)

    wrapper.__wrapped__ = function  # type: ignore[attr-defined]
    return wrapper


def _install(spec: str) -> None:
    kind, _, value = spec.partition(":")
    if kind == "problem":
        from motionuq.commands import batch

        batch.solve_problem = _wrap(batch.solve_problem, lambda problem: problem.name == value)
    elif kind == "weight":
        from motionuq.planning import pareto

        pareto.solve_point = _wrap(
            pareto.solve_point, lambda task: abs(float(task.weight) - float(value)) < 1e-12
        )
    else:
        raise ValueError(f"MOTIONUQ_TEST_KILL: unknown kind {kind!r} (problem:NAME, weight:W)")


_SPEC = os.environ.get("MOTIONUQ_TEST_KILL")
if _SPEC and any("popen_loky_posix" in arg for arg in getattr(sys, "orig_argv", ())):
    _install(_SPEC)
