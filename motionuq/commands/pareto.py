"""`motionuq pareto sweep`: the sweep file around the sweep of `motionuq.planning.pareto`.

The weighted sweep writes `NAME-pareto.h5`, the epsilon sweep `NAME-pareto-epsilon.h5`
(`sweep_path`), so both can lie side by side, and beside each its study table, one row a
point (`NAME-pareto-table.csv`, `motionuq table`'s columns).

Resumable. Every finished point is added to the sweep file at once (an atomic rewrite),
by this process, never by a worker, as soon as it is done (not after its partner in the
step). If a worker dies, the sweep stops with `BrokenRunError` (exit 4) naming how many
points are saved. A rerun of the same command reads the file, keeps every finished point
and solves only the missing ones, warm-starting each from its chain neighbour as before.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from motionuq.commands.workflows import command_runner, pareto_figure
from motionuq.errors import ResultFileError, SpecError
from motionuq.output import hdf5
from motionuq.output.table import record_rows, write_table
from motionuq.parallel import BrokenRunError, Runner
from motionuq.planning.pareto import check_method, point_problem, run_sweep, sweep_weights
from motionuq.records import ParetoPoint, ParetoRecord
from motionuq.spec import Problem, dump_problem

Progress = Callable[[int, int], None]

SWEEP_SUFFIXES = {"weighted": "pareto", "epsilon": "pareto-epsilon"}


def sweep_path(out_dir: Path, name: str, method: str = "weighted") -> Path:
    """The sweep file of a method: `NAME-pareto.h5` (weighted), `NAME-pareto-epsilon.h5`."""
    return out_dir / f"{name}-{SWEEP_SUFFIXES[check_method(method)]}.h5"


def table_path(path: Path) -> Path:
    """The study table beside a sweep file: `NAME-pareto.h5` -> `NAME-pareto-table.csv`."""
    return path.with_name(f"{path.stem}-table.csv")


def companion_path(path: Path, method: str) -> Path:
    """The other method's sweep file beside the sweep file `path` of `method`."""
    stem = path.name.removesuffix(f"-{SWEEP_SUFFIXES[method]}.h5")
    other = "epsilon" if method == "weighted" else "weighted"
    return path.with_name(f"{stem}-{SWEEP_SUFFIXES[other]}.h5")


def sweep_figure(path: Path, record: ParetoRecord) -> Path:
    """The Pareto figure beside the sweep file (`NAME-pareto.png`,
    `NAME-pareto-epsilon.png`): the record's points and, when the other method's sweep of
    the same problem lies beside it (`companion_path`), that sweep's points too. Without
    such a file the figure is the one `workflows.pareto_figure` draws of the record alone."""
    companion = None
    other = companion_path(path, record.method)
    if other.exists():
        try:
            candidate = hdf5.read_pareto(other)
        except ResultFileError:
            candidate = None  # unreadable: the figure shows this sweep alone
        same = candidate is not None and candidate.problem_yaml == record.problem_yaml
        if same and candidate.points:
            companion = candidate
    if record.method == "weighted":
        return pareto_figure(record, path.with_suffix(".png"), companion=companion)
    title = "Effort vs terminal tip-error std: ε-constraint sweep"
    return pareto_figure(record, path.with_suffix(".png"), title=title, companion=companion)


def sweep(
    problem: Problem,
    out_dir: Path,
    n_points: int = 11,
    workers: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: Progress | None = None,
    runner: Runner | None = None,
    method: str = "weighted",
) -> tuple[Path, ParetoRecord]:
    """Run (or finish) the sweep of the problem; returns the sweep file and its record.
    The two chains' points run on `runner` (the caller's, left open), else on a new
    `Runner(min(workers, 2), backend, scheduler)` closed at the end (at most two points
    run at a time). method: `weighted` (scalarised) or `epsilon` (effort under a bound on
    the terminal std, `motionuq.planning.pareto`); another is a SpecError on `--method`."""
    check_method(method)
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
    path = sweep_path(out_dir, problem.name, method)
    done: dict[int, ParetoPoint] = {}
    if path.exists():
        existing = hdf5.read_pareto(path)
        if (
            existing.problem_yaml != problem_yaml
            or not np.array_equal(existing.weights, weights)
            or existing.method != method
        ):
            raise SpecError(
                f"{path} holds a sweep of another problem, other weights or another method; "
                "remove it or choose another output folder",
                key_path="--out",
            )
        done = dict(existing.points)

    def save(point: ParetoPoint) -> None:
        hdf5.write_pareto_point(path, point, problem_yaml, weights, method)
        if progress is not None:
            progress(len(done), n_points)

    if progress is not None:
        progress(len(done), n_points)
    try:
        with command_runner(runner, min(workers, 2), backend, scheduler) as active:
            run_sweep(problem, weights, done, save, active, method)
    except BrokenRunError as error:  # a worker died (the Runner says so); bugs propagate
        raise BrokenRunError(
            f"the sweep broke off: {error}; {len(done)} of {n_points} "
            f"points are saved in {path}: rerun the same command to finish"
        ) from None
    record = hdf5.read_pareto(path)
    write_table(table_path(path), record_rows(record, path))
    return path, record
