"""The study table (`motionuq table`): one row per result file or sweep point, as CSV or JSON.

Columns, in order (units those of the result file; empty in CSV, null in JSON, where a
value does not apply):

    file, point            the result file; the sweep point's index (empty for a plan file)
    name, kind, formulation, controller, mode
                           the problem's name, `system.kind`, formulation, controller
                           kind (`none`), `constraints.mode` (`deterministic` without
                           uncertainty)
    status                 the result's status
    weight, epsilon        a sweep point's weight on effort, its bound eps [m]
    objective_TERM         every objective term the files hold (objective_total first;
                           `weight` and `epsilon`, a sweep's, are their own columns).
                           objective_total is the plan's own objective as solved, so
                           empty for a sweep point: the effort anchor solves raw effort,
                           the other points a sum normalised by the anchors (or effort
                           under a bound); compare the points by their terms
    max_violation          the largest constraint violation on the grid (<= 0 feasible)
    terminal_error_mean_x, _y, _z, terminal_error_std_x, _y, _z
                           the terminal tip error's mean and std [m] (z empty: planar)
    certify_systems, certify_random_systems, certify_share, certify_low, certify_high
                           when certified (a `certify` group): every system checked (the
                           random ones and the support grid's), the random ones n_r, the
                           share of the random systems breaking a constraint and its 95 %
                           Clopper-Pearson interval (share x n_r systems broke one)
    wall_seconds, iterations
                           the solve's wall time [s] and SLSQP iterations
    overrides              the `--set` overrides applied (CSV: joined by "; ")
    seed, problem_sha256   the problem's seed and the SHA-256 of its resolved YAML; for a
                           sweep point, of the point's resolved YAML followed by the line
                           `# pareto point: method M, weight W[, epsilon E]` (repr floats):
                           what that point solved, one hash a point
    message                the result's message

The rows are built from the records alone (`motionuq.records`), so a batch and a sweep
write the table of what they just solved without reading their files back.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from motionuq.output.atomic import write_text
from motionuq.records import ParetoRecord, PlanRecord

__all__ = ["TABLE_FORMATS", "TableRow", "record_rows", "table_text", "write_table"]

TABLE_FORMATS = ("csv", "json")
OVERRIDE_PREFIX = "# override: "  # how `motionuq.spec.dump` records an override
_AXES = ("x", "y", "z")
NOT_TERMS = ("weight", "epsilon")  # a sweep point's objective entries that are no term


@dataclass(frozen=True)
class TableRow:
    """One row of the study table (module docstring for every column)."""

    file: str
    point: int | None
    name: str
    kind: str
    formulation: str
    controller: str
    mode: str
    status: str
    weight: float | None
    epsilon: float | None
    objective: dict[str, float]
    max_violation: float | None
    terminal_error_mean: tuple[float, ...]
    terminal_error_std: tuple[float, ...]
    certify_systems: int | None
    certify_random_systems: int | None
    certify_share: float | None
    certify_low: float | None
    certify_high: float | None
    wall_seconds: float | None
    iterations: int | None
    overrides: tuple[str, ...]
    seed: int | None
    problem_sha256: str
    message: str


def _problem_fields(problem_yaml: str) -> dict[str, Any]:
    """name, kind, formulation, controller, mode and seed read from the resolved YAML."""
    try:
        data = yaml.safe_load(problem_yaml) or {}
    except yaml.YAMLError:
        data = {}
    data = data if isinstance(data, dict) else {}
    system = data.get("system") or {}
    controller = data.get("controller") or {}
    uncertain = bool((data.get("uncertainty") or {}).get("parameters"))
    return {
        "name": str(data.get("name", "")),
        "kind": str(system.get("kind", "planar-serial")),
        "formulation": str(data.get("formulation", "forward")),
        "controller": str(controller.get("kind", "none")) if controller else "none",
        "mode": str((data.get("constraints") or {}).get("mode", "sigma"))
        if uncertain else "deterministic",
        "seed": (data.get("numerics") or {}).get("seed"),
    }  # fmt: skip


def _overrides(record: PlanRecord, problem_yaml: str) -> tuple[str, ...]:
    """The record's `overrides` attribute, else the overrides the resolved YAML's header
    names (every file keeps them there: `motionuq.spec.dump`)."""
    stored = record.attrs.get("overrides")
    if stored:
        return tuple(str(s) for s in stored)
    return tuple(
        line.removeprefix(OVERRIDE_PREFIX)
        for line in problem_yaml.splitlines()
        if line.startswith(OVERRIDE_PREFIX)
    )


def _number(value: Any) -> float | None:
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def point_hash(problem_yaml: str, method: str, weight: float, epsilon: float | None) -> str:
    """SHA-256 of a sweep point's problem: its resolved YAML and the line of the point's
    own settings (module docstring), so points of other weights hash apart."""
    line = f"# pareto point: method {method}, weight {float(weight)!r}"
    if epsilon is not None and math.isfinite(epsilon):
        line += f", epsilon {float(epsilon)!r}"
    return hashlib.sha256(f"{problem_yaml}{line}\n".encode()).hexdigest()


def plan_row(
    record: PlanRecord,
    file: str,
    point: int | None = None,
    weight: float | None = None,
    epsilon: float | None = None,
    sha256: str | None = None,
) -> TableRow:
    """The row of one plan record (a result file's, or a sweep point's: `point` its index,
    `sha256` its `point_hash`)."""
    problem = _problem_fields(record.problem_yaml)
    certify = record.sections.get("certify") or {}
    iterations = record.timing.get("iterations")
    seed = record.attrs.get("seed", problem["seed"])
    sha = sha256 or record.attrs.get("problem_sha256") or hashlib.sha256(
        record.problem_yaml.encode()
    ).hexdigest()
    objective = {str(k): float(v) for k, v in record.objective.items() if k not in NOT_TERMS}
    if point is not None:
        objective.pop("total", None)  # the point's own objective: not comparable (docstring)
    return TableRow(
        file=file,
        point=point,
        name=problem["name"],
        kind=problem["kind"],
        formulation=problem["formulation"],
        controller=problem["controller"],
        mode=problem["mode"],
        status=record.status,
        weight=_number(weight),
        epsilon=_number(epsilon),
        objective=objective,
        max_violation=_number(record.constraints.get("max_violation")),
        terminal_error_mean=tuple(float(v) for v in record.terminal_error_mean),
        terminal_error_std=tuple(float(v) for v in record.terminal_error_std),
        certify_systems=int(certify["systems"]) if "systems" in certify else None,
        certify_random_systems=int(certify["random_systems"])
        if "random_systems" in certify else None,
        certify_share=_number(certify.get("share_violating_random")),
        certify_low=_number(certify.get("share_violating_random_low")),
        certify_high=_number(certify.get("share_violating_random_high")),
        wall_seconds=_number(record.timing.get("wall_seconds")),
        iterations=None if iterations is None else int(iterations),
        overrides=_overrides(record, record.problem_yaml),
        seed=None if seed is None else int(seed),
        problem_sha256=str(sha),
        message=record.message,
    )


def record_rows(record: PlanRecord | ParetoRecord, file: str | os.PathLike[str]) -> list[TableRow]:
    """The rows of a result file's record: one for a plan, one per solved sweep point."""
    file = str(file)
    if isinstance(record, PlanRecord):
        return [plan_row(record, file)]
    return [
        plan_row(p.plan, file, index, p.weight if record.method == "weighted" else None,
                 p.epsilon, point_hash(p.plan.problem_yaml, record.method, p.weight, p.epsilon))
        for index, p in sorted(record.points.items())
    ]  # fmt: skip


def _objective_terms(rows: list[TableRow]) -> list[str]:
    """Every objective term of the rows, `total` first, then in first-seen order."""
    terms: dict[str, None] = {"total": None}
    for row in rows:
        terms.update(dict.fromkeys(row.objective))
    return list(terms)


def row_dict(row: TableRow, terms: list[str]) -> dict[str, Any]:
    """The row as an ordered dict of the table's columns (module docstring)."""
    out: dict[str, Any] = {
        "file": row.file, "point": row.point, "name": row.name, "kind": row.kind,
        "formulation": row.formulation, "controller": row.controller, "mode": row.mode,
        "status": row.status, "weight": row.weight, "epsilon": row.epsilon,
    }  # fmt: skip
    for term in terms:
        out[f"objective_{term}"] = _number(row.objective.get(term))
    out["max_violation"] = row.max_violation
    for name in ("terminal_error_mean", "terminal_error_std"):
        values = getattr(row, name)
        for i, axis in enumerate(_AXES):
            out[f"{name}_{axis}"] = _number(values[i]) if i < len(values) else None
    out.update(
        certify_systems=row.certify_systems,
        certify_random_systems=row.certify_random_systems, certify_share=row.certify_share,
        certify_low=row.certify_low, certify_high=row.certify_high,
        wall_seconds=row.wall_seconds, iterations=row.iterations,
        overrides=list(row.overrides), seed=row.seed, problem_sha256=row.problem_sha256,
        message=row.message,
    )  # fmt: skip
    return out


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list):
        return "; ".join(value)
    if isinstance(value, float):
        return repr(value)
    return str(value)


def table_text(rows: list[TableRow], fmt: str = "csv") -> str:
    """The table of the rows as CSV (a header row, then one line a row) or JSON (a list
    of objects, one a row)."""
    terms = _objective_terms(rows)
    dicts = [row_dict(row, terms) for row in rows]
    if fmt == "json":
        return json.dumps(dicts, indent=2, allow_nan=False) + "\n"
    if fmt != "csv":
        raise ValueError(f"unknown table format {fmt!r}; valid: {TABLE_FORMATS}")
    columns = list(row_dict(rows[0], terms)) if rows else ["file"]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for values in dicts:
        writer.writerow([_csv_cell(values[c]) for c in columns])
    return buffer.getvalue()


def write_table(path: str | os.PathLike[str], rows: list[TableRow], fmt: str = "csv") -> Path:
    """Write the table atomically at `path`; returns the path."""
    return write_text(path, table_text(rows, fmt))
