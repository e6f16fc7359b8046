"""Exported trajectories (`motionuq export`): a `SampledPlan` as CSV, JSON or NPZ, and back.

Every format carries the `ExportHeader` (status, problem SHA-256, robot, rate, limits,
gains of a closed loop, whether the export was forced) and the samples; floats are
written as the shortest text that reads back to the same float (Python's repr), so a
CSV or JSON export holds the same numbers as the NPZ one.

- **CSV**: the first line ``# motionuq export 1``, then one ``# key: <JSON value>`` line
  per header field, then a row of column names, ``time_from_start`` [s] and per joint
  ``JOINT.position`` [rad], then every ``JOINT.velocity`` [rad/s], ``JOINT.acceleration``
  [rad/s^2] and ``JOINT.effort`` [N m], and one row per sample
  (``pandas.read_csv(path, comment="#")`` reads it).
- **JSON**: the layout of ROS 2 ``trajectory_msgs/msg/JointTrajectory`` (``header``,
  ``joint_names``, ``points`` with ``positions``, ``velocities``, ``accelerations``,
  ``effort``, ``time_from_start: {sec, nanosec}``) and one more key, ``motionuq``, the
  export header (drop it to have the message alone). ``time_from_start`` is the sample
  time rounded to the nearest nanosecond (``sec`` whole seconds, ``0 <= nanosec < 1e9``);
  the exact time of sample k is `export_times`' (k / rate_hz, the last duration_s), which
  `read_export` recovers after checking that the rounded times agree with it within a
  nanosecond.
- **NPZ**: arrays ``time_from_start`` (n_k,), ``positions``, ``velocities``,
  ``accelerations``, ``effort`` (n_k, n), ``joint_names`` (n,), ``kp``, ``kd`` (n,) of a
  closed loop, and ``header``, the export header as JSON text (a 0-d string array:
  ``np.load(path)`` needs no pickle).

The times (`export_times`) are t_k = k / rate [s], computed as that one division (the
float nearest k / rate: 1.499, not k × (t_f / N) = 1.4989999999999999), and the last
sample exactly t_f; the CSV prints them as Python's repr, the shortest text of that float,
and the JSON nanoseconds are its nearest whole nanosecond.

Every write is atomic (`motionuq.output.atomic`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motionuq.errors import SpecError
from motionuq.output.atomic import atomic_path, write_text
from motionuq.records import ExportHeader, SampledPlan

__all__ = ["EXPORT_FORMATS", "export_times", "is_export", "read_export", "write_export"]

EXPORT_FORMATS = ("csv", "json", "npz")
EXPORT_FORMAT_VERSION = 1
CSV_MARKER = "# motionuq export"
_FIELDS = ("positions", "velocities", "accelerations", "effort")
_CSV_COLUMNS = ("position", "velocity", "acceleration", "effort")  # one per field, per joint
NANOSECONDS = 1_000_000_000
TIME_ROUNDING = 1e-9  # [s] JSON times are whole nanoseconds (module docstring)
OLDER_TIMES = 4 * float(np.finfo(float).eps)  # k t_f / N of older exports vs k / rate: rounding


def export_times(rate: float, duration: float, n: int) -> NDArray:
    """The n + 1 sample times t_k = k / rate (k = 0..n-1) and t_n = duration [s] (n + 1,)
    of an export at `rate` [Hz] over `duration` [s] = n / rate (module docstring)."""
    times = np.arange(n + 1) / float(rate)
    times[-1] = float(duration)
    return times


def _json_value(value: Any) -> Any:
    """JSON-ready: tuples as lists, non-finite floats as None (strict JSON has no inf)."""
    if isinstance(value, tuple | list):
        return [_json_value(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def header_dict(header: ExportHeader) -> dict[str, Any]:
    """The header as an ordered JSON-ready dict, led by the format's name and version."""
    fields = {f.name: _json_value(getattr(header, f.name)) for f in dataclasses.fields(header)}
    return {"format": "motionuq export", "format_version": EXPORT_FORMAT_VERSION, **fields}


def _header_of(values: dict[str, Any], path: Path) -> ExportHeader:
    names = [f.name for f in dataclasses.fields(ExportHeader)]
    missing = [name for name in names if name not in values]
    if missing:
        raise SpecError(f"not a motionuq export: header lacks {missing}", file=str(path))
    version = values.get("format_version")
    if version != EXPORT_FORMAT_VERSION:
        raise SpecError(
            f"export format version {version!r}; this motionuq reads version "
            f"{EXPORT_FORMAT_VERSION}",
            file=str(path),
        )

    def tuples(value: Any) -> Any:
        return tuple(value) if isinstance(value, list) else value

    return ExportHeader(**{name: tuples(values[name]) for name in names})


def csv_columns(joint_names: tuple[str, ...]) -> list[str]:
    """The CSV column names: time_from_start, then JOINT.position for every joint, ...."""
    return ["time_from_start"] + [f"{j}.{c}" for c in _CSV_COLUMNS for j in joint_names]


def _csv_text(plan: SampledPlan) -> str:
    lines = [f"{CSV_MARKER} {EXPORT_FORMAT_VERSION}"]
    for key, value in header_dict(plan.header).items():
        if key not in ("format", "format_version"):
            lines.append(f"# {key}: {json.dumps(value)}")
    lines.append(",".join(csv_columns(plan.joint_names)))
    table = np.column_stack([plan.time, *(getattr(plan, f) for f in _FIELDS)])
    lines.extend(",".join(map(repr, row)) for row in table.tolist())
    return "\n".join(lines) + "\n"


def time_from_start(times: NDArray) -> list[dict[str, int]]:
    """ROS ``builtin_interfaces/Duration`` of every time [s]: {sec, nanosec}, rounded to
    the nearest nanosecond."""
    out = []
    for t in np.asarray(times, dtype=float).tolist():
        sec, nanosec = divmod(round(t * NANOSECONDS), NANOSECONDS)
        out.append({"sec": int(sec), "nanosec": int(nanosec)})
    return out


def _json_document(plan: SampledPlan) -> dict[str, Any]:
    columns = [getattr(plan, f).tolist() for f in _FIELDS]
    stamps = time_from_start(plan.time)
    points = [
        {**{f: column[k] for f, column in zip(_FIELDS, columns, strict=True)},
         "time_from_start": stamps[k]}
        for k in range(len(plan.time))
    ]  # fmt: skip
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(plan.joint_names),
        "points": points,
        "motionuq": header_dict(plan.header),
    }


def write_export(path: str | os.PathLike[str], plan: SampledPlan, fmt: str) -> Path:
    """Write the plan at `path` in format `fmt` (csv, json, npz) atomically; returns it."""
    path = Path(path)
    if fmt == "csv":
        return write_text(path, _csv_text(plan))
    if fmt == "json":
        return write_text(path, json.dumps(_json_document(plan), allow_nan=False) + "\n")
    if fmt == "npz":
        arrays: dict[str, NDArray] = {
            "time_from_start": plan.time,
            **{f: getattr(plan, f) for f in _FIELDS},
            "joint_names": np.array(plan.joint_names, dtype=str),
            "header": np.array(json.dumps(header_dict(plan.header), allow_nan=False)),
        }
        if plan.header.kp is not None:
            arrays["kp"] = np.array(plan.header.kp, dtype=float)
            arrays["kd"] = np.array(plan.header.kd, dtype=float)
        with atomic_path(path) as tmp, open(tmp, "xb") as handle:
            np.savez(handle, **arrays)
        return path
    raise SpecError(f"unknown format {fmt!r}; valid: {', '.join(EXPORT_FORMATS)}",
                    key_path="--format")  # fmt: skip


# --------------------------------------------------------------------------- reading


def is_export(path: Path) -> bool:
    """Whether `path` is a file `write_export` wrote (by its suffix and first bytes)."""
    suffix = path.suffix.lower()
    if not path.is_file():
        return False
    if suffix in (".json", ".npz"):
        return True
    if suffix == ".csv":
        with open(path, encoding="utf-8", errors="replace") as handle:
            return handle.readline().startswith(CSV_MARKER)
    return False


def _exact_times(header: ExportHeader, times: NDArray, path: Path, slack: float) -> NDArray:
    """The export's grid (`export_times`) after checking the file's times agree with it
    within `slack` [s] (plus the rounding by which an older export's k t_f / N differs)."""
    n_k = int(header.samples)
    grid = export_times(float(header.rate_hz), float(header.duration_s), n_k - 1)
    slack += OLDER_TIMES * float(header.duration_s)
    if times.shape != grid.shape or np.max(np.abs(times - grid)) > slack:
        raise SpecError(
            f"time_from_start does not hold the {n_k} samples of rate {header.rate_hz} Hz "
            f"over {header.duration_s} s that the header states",
            file=str(path),
        )
    return grid


def _plan(header: ExportHeader, names: list[str], times: NDArray, columns: list[NDArray],
          path: Path, slack: float) -> SampledPlan:  # fmt: skip
    n = len(names)
    shapes = {np.shape(c) for c in columns}
    if shapes != {(len(times), n)} or not all(np.all(np.isfinite(c)) for c in columns):
        raise SpecError(f"the samples are not {len(times)} finite rows for {n} joints",
                        file=str(path))  # fmt: skip
    grid = _exact_times(header, np.asarray(times, dtype=float), path, slack)
    return SampledPlan(header, tuple(names), grid, *(np.asarray(c, float) for c in columns))


def read_export(path: str | os.PathLike[str]) -> SampledPlan:
    """The `SampledPlan` of an export file (CSV, JSON or NPZ, by its suffix); SpecError
    naming the file when it is not one `write_export` wrote."""
    path = Path(path)
    if not path.is_file():
        raise SpecError("no such export file", file=str(path))
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                header = _header_of(json.loads(str(data["header"][()])), path)
                names = [str(n) for n in data["joint_names"].tolist()]
                return _plan(header, names, data["time_from_start"],
                             [data[f] for f in _FIELDS], path, 0.0)  # fmt: skip
        if suffix == ".json":
            document = json.loads(path.read_text(encoding="utf-8"))
            header = _header_of(document["motionuq"], path)
            points = document["points"]
            times = np.array([p["time_from_start"]["sec"]
                              + p["time_from_start"]["nanosec"] / NANOSECONDS
                              for p in points])  # fmt: skip
            columns = [np.array([p[f] for p in points], dtype=float) for f in _FIELDS]
            # Rounded to the nanosecond, plus the rounding of sec + nanosec / 1e9.
            slack = TIME_ROUNDING + 4 * np.finfo(float).eps * float(header.duration_s)
            return _plan(header, document["joint_names"], times, columns, path, slack)
        return _read_csv(path)
    except SpecError:
        raise
    except (OSError, ValueError, KeyError, TypeError, IndexError) as error:
        raise SpecError(f"cannot read the export: {type(error).__name__}: {error}",
                        file=str(path)) from None  # fmt: skip


def _read_csv(path: Path) -> SampledPlan:
    values: dict[str, Any] = {}
    with open(path, encoding="utf-8") as handle:
        first = handle.readline()
        if not first.startswith(CSV_MARKER):
            raise SpecError(f"not a motionuq export (its first line is not {CSV_MARKER!r})",
                            file=str(path))  # fmt: skip
        values["format_version"] = int(first[len(CSV_MARKER):].strip())
        line = handle.readline()
        while line.startswith("#"):
            key, _, text = line[1:].partition(":")
            values[key.strip()] = json.loads(text)
            line = handle.readline()
        columns = line.strip().split(",")
        data = np.loadtxt(handle, delimiter=",", ndmin=2)
    header = _header_of(values, path)
    n = (len(columns) - 1) // len(_CSV_COLUMNS)
    names = [c.removesuffix(".position") for c in columns[1 : 1 + n]]
    if columns != csv_columns(tuple(names)) or data.shape[1] != len(columns):
        raise SpecError("the column names are not those of a motionuq export", file=str(path))
    blocks = [data[:, 1 + i * n : 1 + (i + 1) * n] for i in range(len(_CSV_COLUMNS))]
    return _plan(header, names, data[:, 0], blocks, path, 0.0)
