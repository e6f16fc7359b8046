"""Issue 20's targets in one table: each target, the figure the issue was filed with, the
figure of this run, the old way measured beside it in the same run where it is still
selectable (RK4, scipy), whether the target is met, and the machine's load while it was
measured.

`benchmarks.run` prints the table after the benchmarks it ran and writes it as
`targets.json`; a target whose benchmark did not run (or skipped it: `--quick`) reads
"not run". Every figure is read from its benchmark's record of this run (`TARGETS`: the
benchmark and the key); none is typed in here except the issue's own "before" figures.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

NAME = "targets"


@dataclass(frozen=True)
class Target:
    """One target of issue 20: the figure `key` of benchmark `benchmark`'s record must be
    at most `limit` (kind "seconds": [s]; "relative": its absolute value) or true ("flag").
    `before` is the issue's figure when it was filed; `beside` the key of the same
    quantity by the old way in the same run (None: nothing older is selectable)."""

    part: int
    what: str
    benchmark: str
    key: str
    kind: Literal["seconds", "relative", "flag"]
    limit: float
    before: str
    beside: str | None = None
    beside_label: str = ""


TARGETS: tuple[Target, ...] = (
    Target(1, "Panda closed loop, value + gradient, 2 cores (implicit)", "urdf",
           "implicit_gradient_2_cores_median_s", "seconds", 0.08, "0.41 s (RK4)",
           "closed_loop_gradient_2_cores_median_s", "RK4"),
    Target(1, "Panda closed loop, solve, 2 cores (implicit)", "urdf",
           "implicit_solve_2_cores_median_s", "seconds", 10.0, "46.8 s (RK4)",
           "closed_loop_solve_2_cores_median_s", "RK4"),
    Target(1, "Panda closed loop, the same plan: effort implicit / RK4 - 1", "urdf",
           "implicit_effort_relative_to_rk4", "relative", 1e-3, "-"),
    Target(1, "panda-table.yaml worst-case closed loop, solve (--workers 2)", "panda_table",
           "solve_median_s", "seconds", 30.0, "not given (over 15 min before part 2)"),
    Target(1, "paper closed loop in reproduce, solve (its default: explicit)", "paper_loop",
           "explicit_solve_median_s", "seconds", 0.7, "2.23 s",
           "implicit_solve_median_s", "implicit"),
    Target(2, "certify, paper chance design (10,400 systems), 2 workers", "certify",
           "compiled_workers2_median_s", "seconds", 1.0, "10.5 s (scipy, 1 worker)",
           "scipy_workers2_median_s", "scipy"),
    Target(2, "certify, Panda closed loop (2,400 systems), 2 workers", "certify",
           "panda_certify_s", "seconds", 5.0, "not given",
           "panda_scipy_certify_2400_projected_s", "scipy, projected"),
    Target(2, "make reproduce-paper, compute", "reproduce", "compute_median_s", "seconds",
           25.0, "65 s"),
    Target(2, "make reproduce-paper, every number as results/reference/summary.md",
           "reproduce", "numbers_unchanged", "flag", 1.0, "-"),
    Target(3, "planar evaluation, value (paper uncertain problem)", "evaluation",
           "uncertain_value_median_s", "seconds", 0.006, "13.3 ms"),
    Target(3, "planar evaluation, value + gradient", "evaluation",
           "uncertain_gradient_median_s", "seconds", 0.012, "23.6 ms"),
    Target(3, "uncertain solve (uncertain-effort.yaml, warm start included)", "solve",
           "uncertain_total_median_s", "seconds", 0.5, "0.78 s"),
    Target(3, "terminal-variance solve", "solve", "terminal_variance_median_s", "seconds",
           2.0, "3.3 s"),
)  # fmt: skip


def _shown(value: Any, kind: str) -> str:
    if value is None:
        return "-"
    if kind == "flag":
        return "yes" if value else "no"
    if kind == "relative":
        return f"{value:+.2e}"
    return f"{value * 1e3:.1f} ms" if abs(value) < 1.0 else f"{value:.2f} s"


def _met(target: Target, value: Any) -> bool:
    if target.kind == "flag":
        return bool(value)
    if target.kind == "relative":
        return abs(value) <= target.limit
    return value <= target.limit


def _limit(entry: dict[str, Any]) -> str:
    """The target as text: `true`, `<= 0.001`, `<= 80 ms`, `<= 10 s`."""
    limit, kind = entry["limit"], entry["kind"]
    if kind == "flag":
        return "true"
    if kind == "relative":
        return f"<= {limit:g}"
    return f"<= {limit * 1e3:g} ms" if limit < 1.0 else f"<= {limit:g} s"


def _load(record: dict[str, Any]) -> str:
    """The 1-minute load average at the benchmark's start and end."""
    ends = [record.get(key) for key in ("load_average_start", "load_average_end")]
    return "-".join(f"{end[0]:.1f}" for end in ends if end)


def scoreboard(records: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The targets judged on the records of one run (benchmark name -> its record): one
    entry per target (`TARGETS`, in order) with its figure, the old way's, the verdict
    ("met", "not met", "not run") and the load."""
    entries = []
    for target in TARGETS:
        record = records.get(target.benchmark)
        value = None if record is None else record.get(target.key)
        entry: dict[str, Any] = {
            "part": target.part, "what": target.what, "benchmark": target.benchmark,
            "key": target.key, "kind": target.kind, "limit": target.limit,
            "before": target.before, "now": value,
        }  # fmt: skip
        if value is None:
            entry["verdict"] = "not run"
        else:
            entry["verdict"] = "met" if _met(target, value) else "not met"
            entry["load"] = _load(record)
        if target.beside is not None and record is not None:
            entry["beside"] = record.get(target.beside)
            entry["beside_label"] = target.beside_label
        entries.append(entry)
    return {
        "benchmark": NAME,
        "met": sum(e["verdict"] == "met" for e in entries),
        "judged": sum(e["verdict"] != "not run" for e in entries),
        "targets": entries,
    }


def rows(record: dict[str, Any]) -> list[tuple[str, str, str]]:
    """Table rows: what, now, `target; before; beside; verdict; load`."""
    out = []
    for entry in record["targets"]:
        kind = entry["kind"]
        limit = _limit(entry)
        notes = [f"target {limit}: {entry['verdict'].upper()}", f"issue: {entry['before']}"]
        if entry.get("beside") is not None:
            notes.append(f"{entry['beside_label']} {_shown(entry['beside'], kind)}")
        if "load" in entry:
            notes.append(f"load {entry['load']}")
        out.append((f"{entry['part']}. {entry['what']}", _shown(entry["now"], kind),
                    "; ".join(notes)))  # fmt: skip
    out.append(("issue 20 targets met", f"{record['met']} of {record['judged']} judged", ""))
    return out


def markdown(board: dict[str, Any], records: dict[str, dict[str, Any]]) -> str:
    """The scoreboard `board` as a markdown table, headed by the commit and the time span
    of the benchmarks' records `records` (benchmark name -> its record) it was judged on."""
    commits = sorted({str(r.get("git_commit", "?"))[:7] for r in records.values()})
    stamps = sorted(str(r["timestamp"]) for r in records.values() if "timestamp" in r)
    dirty = any(r.get("git_dirty") for r in records.values())
    lines = [
        f"`make bench` at {', '.join(commits) or '?'}{' (uncommitted changes)' if dirty else ''}"
        f", {stamps[0] if stamps else '?'} to {stamps[-1] if stamps else '?'}: "
        f"{board['met']} of {board['judged']} judged targets met.",
        "",
        "| part | target | limit | issue (filed) | this run | old way, same run | verdict | load |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for entry in board["targets"]:
        kind = entry["kind"]
        limit = _limit(entry)
        now = _shown(entry["now"], kind)
        beside = ("-" if entry.get("beside") is None
                  else f"{entry['beside_label']}: {_shown(entry['beside'], kind)}")  # fmt: skip
        verdict = f"**{entry['verdict']}**" if entry["verdict"] == "met" else entry["verdict"]
        lines.append(f"| {entry['part']} | {entry['what']} | {limit} | {entry['before']} | "
                     f"{now} | {beside} | {verdict} | {entry.get('load', '-')} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print the targets judged on DIR's records (default benchmarks/out/) as markdown."""
    argv = sys.argv[1:] if argv is None else argv
    folder = Path(argv[0]) if argv else Path(__file__).resolve().parent / "out"
    records = {}
    for name in {t.benchmark for t in TARGETS}:
        path = folder / f"{name}.json"
        if path.exists():
            records[name] = json.loads(path.read_text())
    print(markdown(scoreboard(records), records), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
