"""`reproduce`: `make reproduce-paper`'s computing part, timed, and its numbers compared.

Runs `motionuq.commands.reproduce.run` (every design, the Monte Carlo checks, the
certifications, the Pareto sweep, 2 workers) into a temporary folder and records its
`compute_seconds` as the summary prints it (`computing part of this run`), the wall
seconds around the call, and whether every number of the summary equals the committed
results/reference/summary.md (`numbers_unchanged`): the two texts are compared line by
line after `comparable_lines` drops what a run's machine and speed set (the header's
machine, versions and seconds, the solve-time column of the three-ways table, the sweep's
seconds, the section of times). Issue 20's target: compute <= 25 s with every number
unchanged (`benchmarks.targets`). Not run with `--quick` (a minute).
"""

from __future__ import annotations

import re
import tempfile
import time
from pathlib import Path

from benchmarks import common

NAME = "reproduce"
ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "results" / "reference" / "summary.md"
WORKERS = 2
_COMPUTE = re.compile(r"computing part of this run: ([0-9.]+) s")
_SWEEP_SECONDS = re.compile(r"^(## Pareto sweep \(\d+ points, \d+ workers), [0-9.]+ s\)$")
_TIMES_SECTION = "## Times beside the paper"
_THREE_WAYS_HEADER = "| form | status |"


def comparable_lines(summary: str) -> list[str]:
    """The lines of a summary.md that hold the run's numbers: the header's bullet lines
    (machine, versions, set-up and compute seconds) and the section of times dropped, the
    three-ways table's last column (its solve seconds) cut, the sweep's seconds cut from
    its heading; blank lines dropped."""
    kept: list[str] = []
    in_header = True
    in_three_ways = False
    for line in summary.splitlines():
        if line.startswith("## "):
            in_header = False
        if line.startswith(_TIMES_SECTION):
            break  # the last section: seconds only
        if (in_header and line.startswith("- ")) or not line.strip():
            continue
        if line.startswith(_THREE_WAYS_HEADER):
            in_three_ways = True
        elif not line.startswith("|"):
            in_three_ways = False
        if in_three_ways:
            line = "|".join(line.split("|")[:-2]) + "|"  # drop "solve [s]" (and the edge)
        line = _SWEEP_SECONDS.sub(r"\1)", line)
        kept.append(line)
    return kept


def differences(summary: str, reference: str) -> list[str]:
    """The comparable lines (`comparable_lines`) of summary that differ from reference's,
    as `ours: ... / reference: ...` pairs (empty: every number unchanged)."""
    ours, theirs = comparable_lines(summary), comparable_lines(reference)
    found = [f"ours: {a} / reference: {b}" for a, b in zip(ours, theirs, strict=False) if a != b]
    if len(ours) != len(theirs):
        found.append(f"{len(ours)} comparable lines against the reference's {len(theirs)}")
    return found


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/reproduce.json`, return the record (one run; quick: none,
    the record says it was skipped)."""
    from motionuq.commands import reproduce

    record = common.machine()
    record["benchmark"] = NAME
    record["workers"] = WORKERS
    if quick:
        why = "--quick (the reproduction takes about a minute)"
        return common.skipped(NAME, record, why, out_dir)
    with tempfile.TemporaryDirectory(prefix="motionuq-reproduce-") as folder:
        common.log(f"{NAME}: make reproduce-paper's computing part ({WORKERS} workers)")
        start = time.perf_counter()
        summary_path = reproduce.run(Path(folder), workers=WORKERS)
        wall = time.perf_counter() - start
        summary = summary_path.read_text()
    found = _COMPUTE.search(summary)
    if found is None:
        raise RuntimeError("summary.md has no 'computing part of this run' line")
    changed = differences(summary, REFERENCE.read_text())
    record.update(common.timings("compute", [float(found.group(1))]))
    record.update(common.timings("wall", [wall]))
    record["reference"] = str(REFERENCE.relative_to(ROOT))
    record["numbers_unchanged"] = not changed
    record["numbers_changed"] = changed[:20]
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    if "skipped" in record:
        return [("make reproduce-paper, compute", "-", f"skipped: {record['skipped']}")]
    unchanged = "every number as results/reference/summary.md" if record[
        "numbers_unchanged"] else f"CHANGED: {record['numbers_changed'][:2]}"  # fmt: skip
    return [("make reproduce-paper, compute", common.cell(record, "compute"), unchanged)]
