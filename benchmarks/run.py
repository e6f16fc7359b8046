"""Run the benchmarks: `python -m benchmarks.run [--quick] [--out DIR] [NAME...]`.

Runs every benchmark (or those named) in order, writes one JSON file each under
benchmarks/out/ (or --out) and prints a compact table. `--quick` uses fewer repeats,
skips the port's uncertain solve (minutes), most of the scaling solves, the panda-table
solve and the paper reproduction. Last, the table of issue 20's targets
(`benchmarks.targets`), judged on this run's records, written as targets.json. The whole
set takes about 30 minutes (scaling ~6, batch ~2, port ~8, panda_table ~4); see
benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import benchmarks  # noqa: F401  (sets OPENBLAS_NUM_THREADS before numpy is imported)
from benchmarks import (
    batch,
    certify,
    common,
    evaluation,
    formulations,
    panda_table,
    paper_loop,
    port,
    propagation,
    reproduce_paper,
    scaling,
    solve,
    targets,
    urdf,
    world,
)

BENCHMARKS = {
    "propagation": propagation,
    "evaluation": evaluation,
    "solve": solve,
    "formulations": formulations,
    "port": port,
    "scaling": scaling,
    "batch": batch,
    "urdf": urdf,
    "world": world,
    "certify": certify,
    "paper_loop": paper_loop,
    "panda_table": panda_table,
    "reproduce": reproduce_paper,
}


def table(rows: list[tuple[str, str, str]]) -> str:
    widths = [max(len(row[i]) for row in rows) for i in range(2)]
    return "\n".join(
        f"{what:<{widths[0]}}  {value:<{widths[1]}}  {note}".rstrip() for what, value, note in rows
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__)
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"any of {list(BENCHMARKS)}")
    parser.add_argument("--quick", action="store_true", help="fewer repeats, no uncertain port")
    parser.add_argument("--out", type=Path, default=common.OUT_DIR, help="JSON folder")
    args = parser.parse_args(argv)
    unknown = [name for name in args.names if name not in BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmark(s) {unknown}; valid: {list(BENCHMARKS)}")
    names = args.names or list(BENCHMARKS)
    load = os.getloadavg()[0]
    if load > 0.5 * (os.cpu_count() or 1):
        common.log(f"warning: load average {load:.2f}; timings will be noisy")
    rows: list[tuple[str, str, str]] = []
    records = {}
    for name in names:
        module = BENCHMARKS[name]
        records[name] = record = module.run(quick=args.quick, out_dir=args.out)
        record.setdefault("load_average_end", list(os.getloadavg()))  # as its JSON
        rows.append((f"[{name}]", "median (min-max)", f"-> {args.out / (name + '.json')}"))
        rows += module.rows(record)
    scores = targets.scoreboard(records)
    common.write(targets.NAME, scores, args.out)
    rows.append(("[issue 20 targets]", "this run", f"-> {args.out / 'targets.json'}"))
    rows += targets.rows(scores)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
