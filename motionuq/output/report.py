"""Plain-text tables, summary rows and JSON-ready summaries of records (strings only, no I/O).

Every number shown goes through `number`: floats with 6 significant digits (``.6g``)
unless a caller asks for other digits, integers and bools as they are, arrays as
``[a, b, ...]``, None as ``-`` in summary rows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from motionuq.records import ParetoRecord, PlanRecord

LOO_WARNING = 0.1  # pooled LOO above this: the surrogate errs by ~30 % of the spread

PARETO_SUMMARY_COLUMNS = (
    "index",
    "weight",
    "effort",
    "terminal variance",
    "terminal error std [m]",
    "status",
)
# An epsilon sweep's table: lambda_k (the file's weights), the bound eps_k on the terminal
# std norm ("-" at the anchors, which have none) and the norm itself beside it.
PARETO_EPSILON_SUMMARY_COLUMNS = (
    "index",
    "lambda",
    "eps [m]",
    "effort",
    "terminal variance",
    "terminal error std [m]",
    "std norm [m]",
    "status",
)


def pareto_summary_columns(record: ParetoRecord) -> tuple[str, ...]:
    """The column names of `pareto_summary_rows` for the record's sweep method."""
    if record.method == "epsilon":
        return PARETO_EPSILON_SUMMARY_COLUMNS
    return PARETO_SUMMARY_COLUMNS


# --------------------------------------------------------------------------- numbers


def number(value: Any, digits: int = 6, *, missing: str = "-") -> str:
    """The text of one value: a float (numpy or not) with `digits` significant digits
    (``format(x, ".6g")``), an int or bool as itself, an ndarray as ``[a, b, ...]`` of
    its entries, None as `missing`, anything else as ``str(value)``."""
    if value is None:
        return missing
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return format(float(value), f".{digits}g")
    if isinstance(value, np.ndarray):
        return "[" + ", ".join(number(v, digits, missing=missing) for v in value.ravel()) + "]"
    return str(value)


def _count(value: Any) -> str:
    """Counters may arrive as floats; show them as integers when they are whole."""
    if isinstance(value, float | np.floating) and math.isfinite(value) and value.is_integer():
        return str(int(value))
    return number(value)


def _vector(values: Any) -> str:
    """``(a, b, ...)`` of the entries of `values`, each as a float."""
    return "(" + ", ".join(number(float(v)) for v in np.ravel(values)) + ")"


def _cell(value: object) -> str:
    """A value in a table cell: `number`, with None shown as "None" (as tables show it)."""
    return number(value, missing="None")


# --------------------------------------------------------------------------- summary rows


def summary_rows(record: PlanRecord) -> list[tuple[str, str]]:
    """(label, value) rows of the key facts of a plan, for ``motionuq show``."""
    rows = [("status", record.status), ("message", record.message)]
    terms = dict(record.objective)
    if "total" in terms:
        rows.append(("objective total", number(terms.pop("total"))))
    rows += [(f"objective {name}", number(value)) for name, value in terms.items()]
    rows += [
        ("max violation", number(record.constraints.get("max_violation"))),
        ("terminal error mean [m]", _vector(record.terminal_error_mean)),
        ("terminal error std [m]", _vector(record.terminal_error_std)),
        ("iterations", _count(record.timing.get("iterations"))),
        ("function evaluations", _count(record.timing.get("function_evaluations"))),
        ("gradient evaluations", _count(record.timing.get("gradient_evaluations"))),
        ("wall time [s]", number(record.timing.get("wall_seconds"))),
    ]
    return rows


def pareto_summary_rows(record: ParetoRecord) -> list[tuple[str, ...]]:
    """One row a planned point (columns `pareto_summary_columns(record)`: those of
    `PARETO_SUMMARY_COLUMNS`, or of `PARETO_EPSILON_SUMMARY_COLUMNS` for an epsilon
    sweep); unsolved ones 'pending'."""
    if record.method == "epsilon":
        return _pareto_epsilon_rows(record)
    weights = np.asarray(record.weights, dtype=float)
    rows = []
    for index in sorted(set(range(weights.size)) | set(record.points)):
        point = record.points.get(index)
        if point is None:
            weight = number(float(weights[index])) if index < weights.size else "-"
            rows.append((str(index), weight, "-", "-", "-", "pending"))
            continue
        rows.append(
            (
                str(index),
                number(point.weight),
                number(point.effort),
                number(point.terminal_variance),
                _vector(point.plan.terminal_error_std),
                point.plan.status,
            )
        )
    return rows


def _pareto_epsilon_rows(record: ParetoRecord) -> list[tuple[str, ...]]:
    weights = np.asarray(record.weights, dtype=float)
    rows: list[tuple[str, ...]] = []
    for index in sorted(set(range(weights.size)) | set(record.points)):
        point = record.points.get(index)
        if point is None:
            weight = number(float(weights[index])) if index < weights.size else "-"
            rows.append((str(index), weight, "-", "-", "-", "-", "-", "pending"))
            continue
        std = np.asarray(point.plan.terminal_error_std, dtype=float)
        rows.append(
            (
                str(index),
                number(point.weight),
                "-" if math.isnan(point.epsilon) else number(point.epsilon),
                number(point.effort),
                number(point.terminal_variance),
                _vector(std),
                number(float(np.linalg.norm(std))),
                point.plan.status,
            )
        )
    return rows


# --------------------------------------------------------------------------- tables


def table(rows: Sequence[Sequence[object]], headers: Sequence[str] | None = None) -> str:
    """Left-aligned text table of rows (cells formatted with 6 significant digits)."""
    cells = [[_cell(c) for c in row] for row in rows]
    if headers:
        cells.insert(0, list(headers))
    if not cells:
        return ""
    widths = [max(len(row[i]) for row in cells if i < len(row)) for i in range(len(cells[0]))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=False)).rstrip() for row in cells
    ]
    if headers:
        lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def plan_summary(record: PlanRecord) -> str:
    """The summary table of a plan (every objective term, violation, terminal error,
    counters, times), with certification and Monte Carlo sections when present."""
    rows = list(summary_rows(record))
    timing = record.timing
    for key in ("deterministic_seconds", "uncertain_seconds", "propagations", "starts_tried"):
        if key in timing:
            rows.append((key.replace("_", " "), _cell(timing[key])))
    joint = record.constraints.get("joint_violation")
    if joint is not None and math.isfinite(float(joint)):  # the arm has joint limits
        rows.append(("joint limit violation", f"{_cell(joint)} rad or rad/s"))
    hard = hard_limit_text(record.sections.get("certify"))
    if hard is not None:
        rows.append(("beyond a hard limit (certify)", hard))
    attrs = record.attrs
    replay = attrs.get("replay_state_error")
    if replay is not None and float(replay) > 0:  # 0: nothing integrated
        # The replay of the planned systems on the true dynamics (planning.record).
        rows.append(("true-dynamics replay error", f"{_cell(replay)} rad or rad/s"))
    if not attrs.get("deterministic", True):
        rows.append(
            (
                "gPC basis",
                f"n_b = {attrs.get('n_b')}, n_cp = {attrs.get('n_cp')}, "
                f"cond = {_cell(record.gpc.condition_number)}",
            )
        )
        rows.append(("max LOO error (states)", _cell(attrs.get("max_loo_error", float("nan")))))
    selection = record.sections.get("order_selection")
    if selection:  # order: auto
        tried = ", ".join(
            f"{order}: {_cell(estimate)}"
            for order, estimate in zip(selection["orders"], selection["estimates"], strict=True)
        )
        rows.append(
            (
                f"order (auto, tolerance {_cell(selection['tolerance'])})",
                f"{selection['chosen_order']} ({'met' if selection['met'] else 'not met'}); "
                f"estimates by order {tried}",
            )
        )
    if "formulation" in attrs:
        controller = str(attrs.get("controller", "none"))
        text = str(attrs["formulation"])
        rows.append(("formulation", text if controller == "none" else
                     f"{text}, closed loop ({controller} tracking of the planned path)"))
    target = record.sections.get("task")
    if target and "qf_from_target" in target:  # qf resolved from task.target
        residual = f"{_cell(target['target_residual'])} m"
        if target.get("target_orientation_residual") is not None:
            residual += f", {_cell(target['target_orientation_residual'])} rad"
        seed = target.get("target_seed")
        found = "target.qf given" if seed is None else f"seed {seed} of {target['target_seeds']}"
        rows.append(("qf from target [rad]",
                     f"[{', '.join(_cell(v) for v in target['qf_from_target'])}] ({found}; "
                     f"residual {residual})"))
    if record.torque_mean is not None:
        mean, std = np.asarray(record.torque_mean), np.asarray(record.torque_std)
        low, high = mean - std, mean + std
        for j in range(mean.shape[1]):
            rows.append(
                (
                    f"torque {j + 1} mean -+ std range [N m]",
                    f"[{_cell(float(np.min(low[:, j])))}, {_cell(float(np.max(high[:, j])))}]"
                    f"; max std {_cell(float(np.max(std[:, j])))}",
                )
            )
    out = [table(rows)]
    warnings = loo_warnings(record)
    if warnings:
        out.append("\n".join(f"warning: {w}" for w in warnings))
    if "certify" in record.sections:
        out.append("certification (true dynamics):\n" + certify_table(record.sections["certify"]))
    if "monte_carlo" in record.sections:
        out.append("gPC vs Monte Carlo:\n" + monte_carlo_table(record.sections["monte_carlo"]))
    return "\n\n".join(out)


def hard_limit_text(result: Mapping[str, Any] | None) -> str | None:
    """The share of certified systems beyond a hard limit (a joint position or velocity
    limit, any joint, any time of certify's check grid, by more than its resolution) in
    words, from a `certify` section; None without one or without joint limits."""
    if result is None:
        return None
    excess = float(result.get("joint_limit_violation", -math.inf))
    if not math.isfinite(excess):
        return None
    share = float(result["share_joint_limit_exceeding"])
    systems = int(result["systems"])
    beyond = round(share * systems)
    if bool(result.get("stopped_early", False)):
        return (f"{beyond} of the first {systems} systems checked (share {_cell(share)}; the "
                f"check stopped at the first chunk with one); largest excess {_cell(excess)} "
                "rad or rad/s")  # fmt: skip
    return (f"{beyond} of {systems} systems (share {_cell(share)}); largest excess "
            f"{_cell(excess)} rad or rad/s")


def loo_warnings(record: PlanRecord) -> list[str]:
    """Warnings about the leave-one-out error of the fit."""
    attrs = record.attrs
    if attrs.get("deterministic", True):
        return []
    messages = []
    if not attrs.get("loo_reliable", True):
        messages.append(
            "n_cp is too close to n_b for the leave-one-out error to mean anything "
            "(raise uncertainty.collocation.factor)"
        )
    loo = float(attrs.get("max_loo_error", 0.0))
    if loo > LOO_WARNING:
        messages.append(
            f"the largest leave-one-out error of the state fits is {loo:.3g} "
            f"(> {LOO_WARNING:g}): raise uncertainty.order for trustworthy statistics"
        )
    return messages


def tip_table(record: PlanRecord, n_rows: int = 6) -> str:
    """Tip mean and std [m] of every workspace coordinate (x, y, and z for a spatial
    robot) at a few evenly spread grid times."""
    index = np.unique(np.linspace(0, len(record.time) - 1, n_rows).round().astype(int))
    mean, std = np.asarray(record.tip_mean), np.asarray(record.tip_std)
    axes = "xyz"[: mean.shape[1]]
    rows = [
        (record.time[i], *(v for d in range(len(axes)) for v in (mean[i, d], std[i, d])))
        for i in index
    ]
    headers = ["t [s]"]
    for axis in axes:
        headers += [f"tip {axis} mean [m]", f"{axis} std [m]"]
    return table(rows, headers)


def monte_carlo_table(comparison: Mapping[str, Any]) -> str:
    """A `monte_carlo` section: `MonteCarloComparison.as_section()` or as read from a file."""
    rows = [
        ("samples (seed)", f"{comparison['n_samples']} ({comparison['seed']})"),
        ("tip mean: max |gPC - MC| [m]", comparison["tip_mean_max_error"]),
        ("tip mean: max MC standard error [m]", comparison["tip_mean_max_se"]),
        ("tip mean: max error / SE", comparison["tip_mean_max_error_in_se"]),
        ("tip std: max |gPC - MC| [m]", comparison["tip_std_max_error"]),
        ("tip std: max MC standard error [m]", comparison["tip_std_max_se"]),
        ("tip std: max error / SE", comparison["tip_std_max_error_in_se"]),
    ]
    torque = comparison.get("torque_mean_max_error_in_se")
    if torque is not None and math.isfinite(float(torque)):
        rows.append(("torque mean: max error / SE", torque))
        rows.append(("torque std: max error / SE", comparison["torque_std_max_error_in_se"]))
    return table(rows)


def certify_table(result: Mapping[str, Any]) -> str:
    """A `certify` section: `CertifyResult.as_section()` or as read from a file (an older
    file may lack the coverage keys: see `coverage_rows`). With joint limits (a URDF
    robot) the worst violation and the share beyond the tolerance also count the joints'
    excess, in rad or rad/s, and their labels say so."""
    joints = math.isfinite(float(result.get("joint_limit_violation", -math.inf)))
    units = " m (joint limits: rad or rad/s)" if joints else " m"
    rows = [
        (
            "systems (random + support grid)",
            f"{result['systems']} ({result['random_systems']} + {result['support_grid_systems']})",
        ),
        ("share breaking a constraint", result["share_violating"]),
        (
            f"share breaking by > {result['tolerance']:g}{units}",
            result["share_violating_beyond_tolerance"],
        ),
        ("worst violation [m; rad or rad/s]" if joints else "worst violation [m]",
         result["worst_violation"]),
        (
            "worst system",
            ", ".join(f"{k} = {v:.6g}" for k, v in _as_dict(result.get("worst_parameters")).items())
            or "-",
        ),
        ("torque limit excess [N m]", result["torque_violation"]),
        *(
            [("share exceeding a torque limit", result["share_torque_exceeding"])]
            if "share_torque_exceeding" in result
            else []
        ),
        *(
            [
                ("joint limit excess [rad or rad/s]", result["joint_limit_violation"]),
                ("share beyond a hard (joint) limit", result["share_joint_limit_exceeding"]),
            ]
            if joints
            else []
        ),
        ("terminal tip error mean [m]", np.asarray(result["terminal_error_mean"])),
        ("terminal tip error std [m]", np.asarray(result["terminal_error_std"])),
        ("terminal tip error max |e| [m]", result["terminal_error_max_norm"]),
    ]
    if "share_violating_random_high" in result:  # older files lack the interval
        low, high = result["share_violating_random_low"], result["share_violating_random_high"]
        rows.append(("random share breaking, 95 % CI", f"[{number(low)}, {number(high)}]"))
    probability = result.get("probability")
    if probability is not None and math.isfinite(float(probability)):
        holds = "holds" if result.get("probability_holds") else "not shown"
        rows.append((f"probability >= {float(probability):g}", holds))
    return table(rows + coverage_rows(result))


def _share_text(value: object, empty: str) -> str:
    """A share [-] with 6 significant digits, or `empty` when it is missing or NaN."""
    if value is None or (isinstance(value, float | np.floating) and not math.isfinite(value)):
        return empty
    return _cell(value)


def coverage_rows(result: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Rows on the random systems inside / outside the worst case's coverage box (a
    certify summary without those keys, from an older motionuq, says so in one row)."""
    rows = []
    if "share_violating_random" in result:
        rows.append(
            (
                "share of random systems breaking a constraint",
                _cell(result["share_violating_random"]),
            )
        )
    if "share_random_outside" not in result:
        return [*rows, ("coverage box", "not recorded (older file: rerun motionuq certify)")]
    n_random = int(result["random_systems"])
    k = int(result["unbounded_inputs"])
    expected = float(result["expected_share_random_outside"])
    if k:
        box = f"holds probability {result['coverage']:g} of the {k} unbounded input(s)"
    elif int(result.get("support_grid_systems", 0)) == 0:
        box = "the nominal system only (no uncertain input)"
    else:
        box = "the whole support (every input bounded)"
    spread = math.sqrt(expected * (1.0 - expected) / n_random) if n_random else 0.0
    # The box is what worst-case constraints guarantee; a sigma-mode design never used it.
    mode = result.get("constraints_mode", "worst-case")
    label = "coverage box of the worst case" if mode == "worst-case" else (
        "central box (what worst-case mode would cover)"
    )
    rows += [
        (label, box),
        (
            "share of random systems outside that box",
            f"{_cell(result['share_random_outside'])} ({result['random_systems_outside']} of "
            f"{n_random}; expected {expected:.6g}"
            + (f" +- {spread:.2g} binomial std)" if k else ")"),
        ),
        (
            "share breaking, among those inside",
            _share_text(result["share_violating_random_inside"], "- (none inside)"),
        ),
        (
            "share breaking, among those outside",
            _share_text(result["share_violating_random_outside"], "- (none outside)"),
        ),
    ]
    return rows


def _as_dict(value: object) -> dict:
    if isinstance(value, dict):
        return value
    if isinstance(value, str):
        try:
            return json.loads(value)
        except ValueError:
            return {}
    return {}


def to_jsonable(value: object) -> object:
    """Numbers, arrays and nested dicts as JSON-ready Python objects (NaN/inf -> None)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plan_summary_dict(record: PlanRecord, path: str | None = None) -> dict:
    """The summary of a plan as a JSON-ready dict."""
    return to_jsonable(
        {
            "file": path,
            "status": record.status,
            "message": record.message,
            "objective": record.objective,
            "constraints": record.constraints,
            "terminal_error_mean": record.terminal_error_mean,
            "terminal_error_std": record.terminal_error_std,
            "timing": record.timing,
            "attrs": {k: v for k, v in record.attrs.items()},
            "sections": {k: v for k, v in record.sections.items()},
            "warnings": loo_warnings(record),
        }
    )


def batch_table(summary: dict) -> str:
    """One row a problem of a batch summary."""
    rows = []
    for item in summary["problems"]:
        objective = item.get("objective") or {}
        rows.append(
            (
                item["name"],
                item["status"] + (" (already solved)" if item.get("skipped") else ""),
                objective.get("effort", float("nan")),
                objective.get("terminal_variance", float("nan")),
                item.get("max_violation", float("nan")),
                item.get("wall_seconds", float("nan")),
            )
        )
    text = table(
        rows, ["problem", "status", "effort", "terminal variance", "max violation", "wall [s]"]
    )
    failures = [i for i in summary["problems"] if i["status"] == "failed"]
    notes = "".join(f"\n{i['name']}: {i['message']}" for i in failures)
    return text + notes + f"\nbatch wall time {summary['wall_seconds']:.3g} s"
