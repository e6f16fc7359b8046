"""`batch`: a 12-problem batch solved with --workers 1 and --workers 2 (loky).

`python -m benchmarks.batch [--repeats R] [--out DIR]` writes `benchmarks/out/batch.json`.

The 12 problems are variants of configs/paper/uncertain-effort.yaml: sigma_factor in
{0.5, 1.0, 1.5} x 4 payload ranges (uniform, centred on the nominal 1 kg), each written
as its own small YAML file (the paper file's text with `name`, the payload range and the
sigma factor changed) into a temporary folder, because `motionuq.commands.batch.solve_batch` takes
file paths plus global overrides only. Every run goes into a fresh temporary folder
(solve_batch skips problems whose result file already holds the same problem), with
`figures=False`, exactly as `motionuq solve A.yaml ... --workers N --backend loky
--no-figures` runs it.

Recorded: the wall time of each `solve_batch` call (median, min, max over the repeats;
the runs alternate 1, 2, 1, 2, ... so that a drift in the machine's load hits both),
the speed-up workers=1 / workers=2 (of the medians), the sum of the per-problem solve
times (the work, which the second worker shares), every problem's status, before every
run the cores two CPU-bound processes actually get (`parallel_capacity_before`: 2.0 on
an idle machine; other people's jobs on this shared machine lower it, and with it the
speed-up two workers can reach), and
`identical`: whether every result's `/solution/control_points` (read back with
`motionuq.output.hdf5.read_plan`) is bit-for-bit the same in every run of both worker
counts. The acceptance line this answers: "a 12-problem batch with --workers 2 finishes
in less wall time than with --workers 1 on this 2-core machine, and with identical
numbers" (`pass_faster_with_2_workers`, `identical`).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy (also benchmarks/__init__)

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from benchmarks import common

NAME = "batch"
CONFIG = "uncertain-effort"
SIGMA_FACTORS = (0.5, 1.0, 1.5)
PAYLOAD_RANGES = ((0.5, 1.5), (0.6, 1.4), (0.75, 1.25), (0.9, 1.1))
BACKEND = "loky"
PAYLOAD_LINE = "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}\n"


def variants() -> list[tuple[str, str]]:
    """(name, YAML text) of the 12 problems: the paper file with three fields changed."""
    text = common.config(CONFIG).read_text()
    for needed in ("name: paper-uncertain-effort\n", PAYLOAD_LINE, "  sigma_factor: 1.0\n"):
        if needed not in text:
            raise RuntimeError(f"{common.config(CONFIG)} no longer holds {needed!r}")
    problems = []
    for sigma in SIGMA_FACTORS:
        for low, high in PAYLOAD_RANGES:
            name = f"batch-k{sigma:g}-payload{low:g}-{high:g}"
            variant = (
                text.replace("name: paper-uncertain-effort\n", f"name: {name}\n")
                .replace(
                    PAYLOAD_LINE,
                    f"    payload_mass: {{distribution: uniform, low: {low}, high: {high}}}\n",
                )
                .replace("  sigma_factor: 1.0\n", f"  sigma_factor: {sigma}\n")
            )
            problems.append((name, variant))
    return problems


def write_files(folder: Path) -> list[Path]:
    """The 12 problem files in `folder`; each loads and keeps its own name and values."""
    from motionuq.spec import load_problem

    files = []
    for name, text in variants():
        path = folder / f"{name}.yaml"
        path.write_text(text)
        problem = load_problem(path)
        if problem.name != name:
            raise RuntimeError(f"{path}: name {problem.name!r}, expected {name!r}")
        files.append(path)
    return files


_SPIN = (
    "import time\n"
    "t, c = time.perf_counter(), time.process_time()\n"
    "while time.process_time() - c < {seconds}: pass\n"
    "print(time.perf_counter() - t)\n"
)


def parallel_capacity(seconds: float = 1.0) -> float:
    """How many cores two CPU-bound processes get right now: 2 x (CPU seconds each) /
    (wall seconds of the slower); 2.0 on an idle 2-core machine, about 1.3 when another
    process keeps one core busy. Other people's work on the machine shows here."""
    import subprocess

    code = _SPIN.format(seconds=seconds)
    procs = [
        subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    walls = [float(p.communicate()[0]) for p in procs]
    return 2.0 * seconds / max(walls)


def one_run(files: list[Path], out_dir: Path, workers: int) -> dict:
    """One `solve_batch` call into the empty folder out_dir: wall time, summary, plans."""
    import numpy as np

    from motionuq.commands.batch import solve_batch
    from motionuq.output import hdf5

    load_before = os.getloadavg()
    capacity = parallel_capacity()
    start = time.perf_counter()
    summary = solve_batch(files, out_dir, (), workers=workers, backend=BACKEND, figures=False)
    wall = time.perf_counter() - start
    plans = {}
    for row in summary["problems"]:
        path = Path(row["file"])
        plans[row["name"]] = (
            np.asarray(hdf5.read_plan(path).control_points) if path.exists() else None
        )
    return {
        "workers": workers,
        "wall_s": wall,
        "summary_wall_seconds": summary["wall_seconds"],
        "load_average_before": list(load_before),
        "parallel_capacity_before": capacity,
        "load_average_after": list(os.getloadavg()),
        "problem_seconds": {r["name"]: r.get("wall_seconds") for r in summary["problems"]},
        "statuses": {r["name"]: r["status"] for r in summary["problems"]},
        "skipped": sum(bool(r.get("skipped")) for r in summary["problems"]),
        "plans": plans,
    }


def _same(a, b) -> bool:
    import numpy as np

    return a is not None and b is not None and a.shape == b.shape and bool(np.array_equal(a, b))


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/batch.json`, return the record (2 repeats; quick: 1)."""
    n_repeats = repeats or (1 if quick else 2)
    record = common.machine()
    record.update(
        {
            "benchmark": NAME,
            "config": f"configs/paper/{CONFIG}.yaml",
            "backend": BACKEND,
            "sigma_factors": list(SIGMA_FACTORS),
            "payload_ranges": [list(r) for r in PAYLOAD_RANGES],
            "n_problems": len(SIGMA_FACTORS) * len(PAYLOAD_RANGES),
            "repeats": n_repeats,
            "run_order": "alternating workers 1, 2, 1, 2, ...",
        }
    )
    runs: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="motionuq-batch-bench-") as tmp:
        folder = Path(tmp)
        (folder / "problems").mkdir()
        files = write_files(folder / "problems")
        record["problem_names"] = [f.stem for f in files]
        # Warm the numba cache (compile on first use) outside the timed runs.
        from motionuq.nlp import assemble
        from motionuq.planning.starts import initial_plan
        from motionuq.spec import load_problem

        built = assemble.build(load_problem(files[0]))
        assemble.planning_problem(built).evaluate(initial_plan(built), True)
        for repeat in range(n_repeats):
            for workers in (1, 2):
                out = folder / f"run-{repeat}-workers-{workers}"
                common.log(f"{NAME}: repeat {repeat + 1}/{n_repeats}, workers={workers}")
                result = one_run(files, out, workers)
                common.log(f"{NAME}:   {result['wall_s']:.1f} s")
                runs.append(result)
    reference = runs[0]["plans"]
    identical = all(
        _same(reference[name], run_["plans"][name]) for run_ in runs for name in reference
    )
    differing = sorted(
        {
            name
            for run_ in runs
            for name in reference
            if not _same(reference[name], run_["plans"][name])
        }
    )
    for workers in (1, 2):
        mine = [r for r in runs if r["workers"] == workers]
        record.update(common.timings(f"workers_{workers}_wall", [r["wall_s"] for r in mine]))
        work = [sum(v or 0.0 for v in r["problem_seconds"].values()) for r in mine]
        record[f"workers_{workers}_sum_of_problem_seconds_median_s"] = statistics.median(work)
    # What the second worker does not win back: pool start-up (worker processes, imports,
    # numba cache loads) and the imbalance of the last problems, beyond half the work.
    record["workers_2_overhead_median_s"] = (
        record["workers_2_wall_median_s"]
        - record["workers_2_sum_of_problem_seconds_median_s"] / 2.0
    )
    w1, w2 = record["workers_1_wall_median_s"], record["workers_2_wall_median_s"]
    record["speedup_median"] = w1 / w2
    record["speedup_min"] = record["workers_1_wall_min_s"] / record["workers_2_wall_max_s"]
    record["speedup_max"] = record["workers_1_wall_max_s"] / record["workers_2_wall_min_s"]
    # Parallel efficiency: speed-up over the number of workers (1.0 = perfect).
    record["parallel_efficiency"] = record["speedup_median"] / 2.0
    record["identical"] = identical
    record["differing_problems"] = differing
    record["statuses"] = runs[0]["statuses"]
    record["all_converged"] = all(s == "converged" for r in runs for s in r["statuses"].values())
    record["pass_faster_with_2_workers"] = bool(w2 < w1)
    capacities = [r["parallel_capacity_before"] for r in runs if r["workers"] == 2]
    record["parallel_capacity_before_workers_2_runs"] = capacities
    # The speed-up two workers can reach when the machine lends them only this many cores.
    record["speedup_bound_from_capacity"] = statistics.median(capacities)
    record["acceptance"] = (
        "a 12-problem batch with --workers 2 finishes in less wall time than with "
        "--workers 1 on this 2-core machine, and with identical numbers: "
        + ("PASS" if (w2 < w1 and identical) else "FAIL")
    )
    record["runs"] = [{k: v for k, v in r.items() if k != "plans"} for r in runs]
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    return [
        ("12-problem batch, workers=1", common.cell(record, "workers_1_wall"), ""),
        ("12-problem batch, workers=2 (loky)", common.cell(record, "workers_2_wall"),
         f"speed-up {record['speedup_median']:.2f}x, identical={record['identical']}"),
    ]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.batch",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--repeats", type=int, default=None, help="runs per worker count (2)")
    parser.add_argument("--quick", action="store_true", help="one run per worker count")
    parser.add_argument("--out", type=Path, default=common.OUT_DIR, help="JSON folder")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    if load > 0.5 * (os.cpu_count() or 1):
        common.log(f"warning: load average {load:.2f}; timings will be noisy")
    record = run(quick=args.quick, out_dir=args.out, repeats=args.repeats)
    for what, value, note in rows(record):
        print(f"{what:<36} {value:<28} {note}")
    print(record["acceptance"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
