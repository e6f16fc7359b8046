"""Batches of problems: each its own solve and result file, run over a parallel runner.

Workers receive the resolved problem, solve it and return the record; the client writes
every file (no shared file system is needed for the workers). A problem whose result
file already holds the same resolved problem (same SHA-256 of its YAML) is skipped, so
rerunning an interrupted batch solves only what is missing. An exception in one problem
is recorded as that problem's failure; the others go on. `batch-summary.json` lists every
problem's status, objective terms, violation and time, and `batch-table.csv` beside it
the study table of every result (`motionuq table`'s columns; a failed problem, having
no result, has no row).

Results are taken in the order the problems finish, so a finished problem is written even
while an earlier one still runs. If the parallel run breaks off (a worker process dies),
every problem finished so far is written, the others are listed as not solved in
`batch-summary.json`, and `BrokenRunError` (exit 4) says what is saved.
"""

from __future__ import annotations

import time
from pathlib import Path

from motionuq.commands.workflows import command_runner
from motionuq.errors import MotionUQError, ResultFileError
from motionuq.output import hdf5
from motionuq.output.table import record_rows, write_table
from motionuq.parallel import BrokenRunError, Runner
from motionuq.planning.order import solve_record
from motionuq.planning.record import problem_hash
from motionuq.records import PlanRecord
from motionuq.spec import Problem, dump_problem, load_problem

BATCH_TABLE = "batch-table.csv"  # the study table (`motionuq table`) beside the summary


def solve_problem(problem: Problem) -> PlanRecord:
    """Solve one resolved problem and return its record (no file written)."""
    record = solve_record(problem)
    if problem.overrides:
        record.attrs["overrides"] = list(problem.overrides)
    return record


def _solve_safely(problem: Problem) -> tuple[str, PlanRecord | str]:
    try:
        return "ok", solve_problem(problem)
    except MotionUQError as error:
        return "error", f"{type(error).__name__}: {error}"
    except Exception as error:
        return "error", f"internal error: {type(error).__name__}: {error}"


def _already_solved(path: Path, problem: Problem) -> PlanRecord | None:
    if not path.exists():
        return None
    try:
        record = hdf5.read_plan(path)
    except ResultFileError:
        return None
    if record.attrs.get("problem_sha256") != problem_hash(dump_problem(problem)):
        return None
    return record


def _row(
    name: str, path: Path, record: PlanRecord | None, error: str | None, skipped: bool
) -> dict:
    if record is None:
        return {
            "name": name,
            "file": str(path),
            "status": "failed",
            "message": error,
            "skipped": False,
        }
    return {
        "name": name,
        "file": str(path),
        "status": record.status,
        "message": record.message,
        "objective": dict(record.objective),
        "max_violation": record.constraints.get("max_violation"),
        "wall_seconds": record.timing.get("wall_seconds"),
        "skipped": skipped,
    }


def solve_batch(
    files: list[Path],
    out_dir: Path,
    overrides: tuple[str, ...] = (),
    workers: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    figures: bool = True,
    runner: Runner | None = None,
) -> dict:
    """Solve every file (see the module docstring); returns the batch summary. The
    problems run on `runner` (the caller's, left open), else on a new
    `Runner(workers, backend, scheduler)` closed at the end; `workers` and `backend` are
    also what the summary records."""
    started = time.perf_counter()
    problems = [load_problem(f, overrides) for f in files]  # all input errors first
    names = [p.name for p in problems]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        from motionuq.errors import SpecError

        raise SpecError(
            f"several problems are named {sorted(duplicates)}: each needs its own result file",
            key_path="name",
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: dict[int, dict] = {}
    records: dict[int, PlanRecord] = {}  # what the study table is made of
    todo = []
    for index, problem in enumerate(problems):
        path = out_dir / f"{problem.name}.h5"
        done = _already_solved(path, problem)
        if done is not None:
            rows[index] = _row(problem.name, path, done, None, skipped=True)
            records[index] = done
        else:
            todo.append(index)
    broken = None
    try:
        with command_runner(runner, workers, backend, scheduler) as active:
            results = active.imap_unordered(_solve_safely, [problems[i] for i in todo])
            for slot, (kind, value) in results:
                index = todo[slot]
                problem = problems[index]
                path = out_dir / f"{problem.name}.h5"
                if kind == "ok":
                    hdf5.write_plan(path, value)
                    if figures:
                        from motionuq.output.figures import plot_plan

                        plot_plan(value, out_dir, problem.name)
                    rows[index] = _row(problem.name, path, value, None, skipped=False)
                    records[index] = value
                else:
                    rows[index] = _row(problem.name, path, None, value, skipped=False)
    except BrokenRunError as error:  # a worker died (the Runner says so); bugs propagate
        broken = str(error)
        message = f"not solved: the parallel run broke off ({broken})"
        for index in todo:
            if index not in rows:
                problem = problems[index]
                rows[index] = _row(
                    problem.name, out_dir / f"{problem.name}.h5", None, message, skipped=False
                )
    summary = {
        "problems": [rows[i] for i in range(len(problems))],
        "workers": workers,
        "backend": backend,
        "overrides": list(overrides),
        "wall_seconds": time.perf_counter() - started,
    }
    _write_json(out_dir / "batch-summary.json", summary)
    write_table(
        out_dir / BATCH_TABLE,
        [row for i in sorted(records) for row in record_rows(records[i], rows[i]["file"])],
    )
    if broken is not None:
        saved = sum(1 for row in summary["problems"] if row["status"] != "failed")
        raise BrokenRunError(
            f"the batch broke off: {broken}; {saved} of {len(problems)} problems are solved "
            f"and saved in {out_dir} (see batch-summary.json): rerun the same command to "
            f"solve the other {len(problems) - saved}"
        )
    return summary


def _write_json(path: Path, value: dict) -> None:
    from motionuq.output.atomic import write_json
    from motionuq.output.report import to_jsonable

    write_json(path, to_jsonable(value))
