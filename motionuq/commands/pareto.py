"""`motionuq pareto sweep`: the sweep file around the sweep of `motionuq.planning.pareto`.

Resumable. Every finished point is added to `NAME-pareto.h5` at once (an atomic rewrite),
by this process, never by a worker, as soon as it is done (not after its partner in the
step). If a worker dies, the sweep stops with `BrokenRunError` (exit 4) naming how many
points are saved. A rerun of the same command reads the file, keeps every finished point
and solves only the missing ones, warm-starting each from its chain neighbour as before.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from motionuq.commands.workflows import command_runner
from motionuq.errors import SpecError
from motionuq.output import hdf5
from motionuq.parallel import BrokenRunError, Runner
from motionuq.planning.pareto import point_problem, run_sweep, sweep_weights
from motionuq.records import ParetoPoint, ParetoRecord
from motionuq.spec import Problem, dump_problem

Progress = Callable[[int, int], None]


def sweep(
    problem: Problem,
    out_dir: Path,
    n_points: int = 11,
    workers: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: Progress | None = None,
    runner: Runner | None = None,
) -> tuple[Path, ParetoRecord]:
    """Run (or finish) the sweep of the problem; returns the sweep file and its record.
    The two chains' points run on `runner` (the caller's, left open), else on a new
    `Runner(min(workers, 2), backend, scheduler)` closed at the end (at most two points
    run at a time)."""
    if not problem.is_uncertain:
        raise SpecError(
            "a Pareto sweep needs an uncertain problem (terminal variance is 0 "
            "without uncertainty)",
            key_path="uncertainty",
            file=problem.source,
        )
    problem = point_problem(problem)
    weights = sweep_weights(n_points)
    problem_yaml = dump_problem(problem)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{problem.name}-pareto.h5"
    done: dict[int, ParetoPoint] = {}
    if path.exists():
        existing = hdf5.read_pareto(path)
        if existing.problem_yaml != problem_yaml or not np.array_equal(existing.weights, weights):
            raise SpecError(
                f"{path} holds a sweep of another problem or other weights; remove it or "
                "choose another output folder",
                key_path="--out",
            )
        done = dict(existing.points)

    def save(point: ParetoPoint) -> None:
        hdf5.write_pareto_point(path, point, problem_yaml, weights)
        if progress is not None:
            progress(len(done), n_points)

    if progress is not None:
        progress(len(done), n_points)
    try:
        with command_runner(runner, min(workers, 2), backend, scheduler) as active:
            run_sweep(problem, weights, done, save, active)
    except BrokenRunError as error:  # a worker died (the Runner says so); bugs propagate
        raise BrokenRunError(
            f"the sweep broke off: {error}; {len(done)} of {n_points} "
            f"points are saved in {path}: rerun the same command to finish"
        ) from None
    return path, hdf5.read_pareto(path)
