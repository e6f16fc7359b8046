"""Result files (SPEC "Result file (HDF5)"): write and read the records of `motionuq.records`.

This is the only module that imports h5py. Every write is atomic (`motionuq.output.atomic`):
the file is built under ``.NAME.h5.tmp-<pid>-<random>`` in the same folder and renamed
onto ``NAME.h5``, so the final name only ever holds a complete file — the earlier one or
the new one — even if the process is killed.

Layout of a plan file (``kind = "plan"``)::

    /                 attrs format_version, motionuq_version, kind, problem_yaml, status,
                            message, created, and every entry of ``record.attrs``
    /solution         control_points (n_ctrl, n), knots (n_ctrl + degree + 1,); attr degree
    /time (n_t,)   /torque (n_t, n)   /torque_stats/mean, /torque_stats/std (n_t, n)
    (only when the torques are uncertain: the inverse formulation)
    /stats            q_mean, q_std, qd_mean, qd_std (n_t, n); tip_mean, tip_std
                      (n_t, n_dim); terminal_error_mean, terminal_error_std (n_dim,);
                      wall_mean, wall_std (n_t, n_wall); obstacle_mean, obstacle_std
                      (n_t, n_bodies, n_obs) (n_dim = 2 planar, 3 spatial; a planar arm's
                      walls and bodies are its n links, a spatial robot's its n_pts
                      collision spheres, times the half-spaces for the walls)
    /gpc              multi_indices (n_b, n_p), nodes (n_cp, n_p), weights (n_cp,),
                      coefficients (n_b, n_t, n_states), loo_error (n_t, n_states);
                      attrs paths, distributions, condition_number
    /objective, /constraints, /timing      attrs only, one a dict entry
    /NAME             one group a entry of ``record.sections``

A Pareto sweep file (``kind = "pareto"``) has the root attrs (with ``weights`` and
``method``, ``weighted`` or ``epsilon``, instead of status and message; a file without
``method`` is a weighted sweep) and one group a solved point, ``/points/000``,
``/points/001``, ..., with attrs weight, epsilon (the bound [m] on the terminal std norm
of an epsilon point, NaN otherwise; NaN when absent), effort, terminal_variance,
terminal_error_std (n_dim,), status, message and that point's plan in the plan layout above
(without the file-level attrs).

Values of attribute dicts (``attrs``, ``objective``, ``constraints``, ``timing`` and the
non-array entries of sections) are stored natively when they are str, bool, int, float
(or numpy scalars) or non-empty homogeneous lists/tuples of str, of bool, of int or of
float; they come back as Python scalars and lists. Everything else JSON can hold (None,
dicts, empty, mixed or nested lists) is stored as a string ``"json:<JSON text>"`` and
decoded on read; a str that itself starts with ``json:`` is stored that way too, so it
comes back unchanged. Anything else (an arbitrary object, an ndarray outside a section)
is a TypeError naming the key.

Sections follow one rule: **every numpy ndarray is a dataset** (whatever its size,
0-d included, so it comes back as an ndarray of the same dtype and shape), a nested dict
is a subgroup, and every other value is an attribute under the rules above. Insertion
order is kept within attributes and within datasets/subgroups (HDF5 keeps the two apart,
so a section dict reads back with its attributes first).
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from motionuq.errors import ResultFileError
from motionuq.output.atomic import atomic_path

# The Pareto summary rows are text and live in `report`; motionuq/cli.py still takes them
# from here (drop this line once it imports them from `report`).
from motionuq.output.report import PARETO_SUMMARY_COLUMNS, pareto_summary_rows  # noqa: F401
from motionuq.records import GpcRecord, ParetoPoint, ParetoRecord, PlanRecord
from motionuq.version import RESULT_FORMAT_VERSION, __version__

__all__ = [
    "read_any",
    "read_pareto",
    "read_plan",
    "update_sections",
    "write_pareto",
    "write_pareto_point",
    "write_plan",
]

KIND_PLAN = "plan"
KIND_PARETO = "pareto"
JSON_PREFIX = "json:"

# Root attributes every result file carries; the plan attrs that the layout itself sets.
_FILE_ATTRS = ("format_version", "motionuq_version", "kind")
_PLAN_ATTRS = ("problem_yaml", "status", "message", "created")
_POINT_ATTRS = ("weight", "epsilon", "effort", "terminal_variance", "terminal_error_std")
_RESERVED_PLAN_ATTRS = frozenset(_FILE_ATTRS + _PLAN_ATTRS + _POINT_ATTRS)
_RESERVED_PARETO_ATTRS = frozenset((*_FILE_ATTRS, "problem_yaml", "weights", "method"))
DEFAULT_SWEEP_METHOD = "weighted"  # the method of a sweep file without a `method` attr

_STATS = (
    "q_mean",
    "q_std",
    "qd_mean",
    "qd_std",
    "tip_mean",
    "tip_std",
    "terminal_error_mean",
    "terminal_error_std",
    "wall_mean",
    "wall_std",
    "obstacle_mean",
    "obstacle_std",
)
_GPC_ARRAYS = ("multi_indices", "nodes", "weights", "coefficients", "loo_error")
_ATTR_GROUPS = ("objective", "constraints", "timing")
# Top-level names of the plan layout; a section may not take one of them.
_RESERVED_GROUPS = frozenset(
    ("solution", "time", "torque", "torque_stats", "stats", "gpc", "points", *_ATTR_GROUPS)
)

# --------------------------------------------------------------------------- atomic writes


@contextlib.contextmanager
def _atomic_file(path: Path) -> Iterator[h5py.File]:
    """An h5py file open for writing under a temporary name next to `path` (`atomic_path`).

    On normal exit the file is closed, fsynced and renamed onto `path`; on an exception
    the temporary file is removed and the exception propagates, leaving `path` untouched.
    """
    with atomic_path(path) as tmp, h5py.File(tmp, "x", track_order=True) as h5:
        yield h5


# --------------------------------------------------------------------------- attributes


def _check_name(key: object, where: str) -> str:
    if not isinstance(key, str) or not key or "/" in key or key in (".", ".."):
        raise ValueError(f"{where}: invalid name {key!r} (a non-empty str without '/')")
    return key


def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _as_json(value: object, where: str) -> str:
    try:
        return JSON_PREFIX + json.dumps(value, default=_json_default)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{where}: cannot store value of type {type(value).__name__}: {exc}"
        ) from None


def _is_real(x: object) -> bool:
    is_bool = isinstance(x, (bool, np.bool_))
    return isinstance(x, (int, float, np.integer, np.floating)) and not is_bool


def _encode_attr(value: object, where: str) -> Any:
    """The value h5py stores for `value` (module docstring: native, or ``json:`` text)."""
    if isinstance(value, str):
        return _as_json(value, where) if value.startswith(JSON_PREFIX) else value
    if isinstance(value, (bool, int, float, np.bool_, np.integer, np.floating)):
        return value
    if isinstance(value, (list, tuple)) and value:
        if all(isinstance(x, str) for x in value) and not any(
            x.startswith(JSON_PREFIX) for x in value
        ):
            return np.array(value, dtype=h5py.string_dtype())
        if all(isinstance(x, (bool, np.bool_)) for x in value):
            return np.array(value, dtype=bool)
        if all(_is_real(x) for x in value):
            kinds = {np.asarray(x).dtype.kind for x in value}
            if kinds == {"i"} or kinds == {"f"}:
                return np.array(value)
    if value is None or isinstance(value, (dict, list, tuple)):
        return _as_json(value, where)
    if isinstance(value, np.ndarray):
        raise TypeError(f"{where}: numpy arrays are stored only in sections (as datasets)")
    raise TypeError(f"{where}: cannot store value of type {type(value).__name__} in HDF5")


def _decode_attr(value: Any) -> Any:
    if isinstance(value, bytes):
        value = value.decode("utf-8")
    if isinstance(value, str):
        return json.loads(value[len(JSON_PREFIX) :]) if value.startswith(JSON_PREFIX) else value
    if isinstance(value, np.ndarray):
        return [_decode_attr(x) for x in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _write_attrs(node: h5py.Group, values: Mapping[str, Any], where: str) -> None:
    for key, value in values.items():
        _check_name(key, where)
        node.attrs[key] = _encode_attr(value, f"{where}.{key}")


def _read_attrs(node: h5py.Group, skip: frozenset[str] = frozenset()) -> dict[str, Any]:
    return {k: _decode_attr(v) for k, v in node.attrs.items() if k not in skip}


# --------------------------------------------------------------------------- sections


def _write_dataset(node: h5py.Group, name: str, value: Any) -> None:
    array = np.asarray(value)
    if array.dtype.kind == "U":
        # numpy's fixed-width unicode has no HDF5 type: store variable-length UTF-8 and
        # mark the dataset so it is read back as a unicode array.
        ds = node.create_dataset(name, data=array.astype(object), dtype=h5py.string_dtype())
        ds.attrs["motionuq_dtype"] = array.dtype.str
    else:
        node.create_dataset(name, data=array)


def _read_dataset(ds: h5py.Dataset) -> NDArray:
    unicode = ds.attrs.get("motionuq_dtype")
    if unicode is not None:
        return np.asarray(ds.asstr()[...], dtype=str).astype(unicode)
    return ds[...]


def _write_section(node: h5py.Group, content: Mapping[str, Any], where: str) -> None:
    if not isinstance(content, Mapping):
        raise TypeError(f"{where}: a section is a dict, not {type(content).__name__}")
    for key, value in content.items():
        _check_name(key, where)
        if isinstance(value, np.ndarray):
            _write_dataset(node, key, value)
        elif isinstance(value, Mapping):
            _write_section(node.create_group(key, track_order=True), value, f"{where}.{key}")
        else:
            node.attrs[key] = _encode_attr(value, f"{where}.{key}")


def _read_section(node: h5py.Group) -> dict[str, Any]:
    content: dict[str, Any] = _read_attrs(node)
    for key, child in node.items():
        if isinstance(child, h5py.Group):
            content[key] = _read_section(child)
        else:
            content[key] = _read_dataset(child)
    return content


def _write_sections(node: h5py.Group, sections: Mapping[str, Any]) -> None:
    for name, content in sections.items():
        _check_name(name, "sections")
        if name in _RESERVED_GROUPS:
            raise ValueError(
                f"sections: {name!r} is a group of the result layout; reserved: "
                f"{sorted(_RESERVED_GROUPS)}"
            )
        if name in node:
            del node[name]
        _write_section(node.create_group(name, track_order=True), content, f"sections.{name}")


# --------------------------------------------------------------------------- plan layout


def _now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _write_file_attrs(h5: h5py.File, kind: str) -> None:
    h5.attrs["format_version"] = int(RESULT_FORMAT_VERSION)
    h5.attrs["motionuq_version"] = __version__
    h5.attrs["kind"] = kind


def _write_plan_layout(node: h5py.Group, record: PlanRecord) -> None:
    """The plan layout (module docstring) inside `node`: a file root or a Pareto point."""
    clash = sorted(_RESERVED_PLAN_ATTRS.intersection(record.attrs))
    if clash:
        raise ValueError(f"attrs: {clash} are set by the result layout and cannot be attrs")
    node.attrs["problem_yaml"] = str(record.problem_yaml)
    node.attrs["status"] = str(record.status)
    node.attrs["message"] = str(record.message)
    node.attrs["created"] = record.created or _now()
    _write_attrs(node, record.attrs, "attrs")

    solution = node.create_group("solution", track_order=True)
    _write_dataset(solution, "control_points", record.control_points)
    _write_dataset(solution, "knots", record.knots)
    solution.attrs["degree"] = int(record.degree)
    _write_dataset(node, "time", record.time)
    _write_dataset(node, "torque", record.torque)
    if record.torque_mean is not None:
        torque_stats = node.create_group("torque_stats", track_order=True)
        _write_dataset(torque_stats, "mean", record.torque_mean)
        _write_dataset(torque_stats, "std", record.torque_std)

    stats = node.create_group("stats", track_order=True)
    for name in _STATS:
        _write_dataset(stats, name, getattr(record, name))

    gpc = node.create_group("gpc", track_order=True)
    for name in _GPC_ARRAYS:
        _write_dataset(gpc, name, getattr(record.gpc, name))
    gpc.attrs["paths"] = _encode_attr([str(p) for p in record.gpc.paths], "gpc.paths")
    gpc.attrs["distributions"] = _encode_attr(
        [str(d) for d in record.gpc.distributions], "gpc.distributions"
    )
    gpc.attrs["condition_number"] = float(record.gpc.condition_number)

    for name in _ATTR_GROUPS:
        _write_attrs(node.create_group(name, track_order=True), getattr(record, name), name)
    _write_sections(node, record.sections)


class _Reader:
    """Reads required parts of one file, raising ResultFileError that names file and path."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, message: str) -> ResultFileError:
        return ResultFileError(f"{self.path}: {message}")

    def group(self, node: h5py.Group, name: str) -> h5py.Group:
        child = node.get(name)
        if not isinstance(child, h5py.Group):
            raise self.fail(f"missing group {_join(node, name)}; incomplete or not a plan file")
        return child

    def array(self, node: h5py.Group, name: str) -> NDArray:
        child = node.get(name)
        if not isinstance(child, h5py.Dataset):
            raise self.fail(f"missing dataset {_join(node, name)}; incomplete or not a plan file")
        return _read_dataset(child)

    def attr(self, node: h5py.Group, name: str) -> Any:
        if name not in node.attrs:
            raise self.fail(f"missing attribute {name!r} of {node.name}")
        return _decode_attr(node.attrs[name])


def _join(node: h5py.Group, name: str) -> str:
    return f"{node.name.rstrip('/')}/{name}"


def _read_plan_layout(reader: _Reader, node: h5py.Group) -> PlanRecord:
    solution = reader.group(node, "solution")
    stats = reader.group(node, "stats")
    gpc_node = reader.group(node, "gpc")
    gpc = GpcRecord(
        **{name: reader.array(gpc_node, name) for name in _GPC_ARRAYS},
        paths=tuple(reader.attr(gpc_node, "paths")),
        distributions=tuple(reader.attr(gpc_node, "distributions")),
        condition_number=float(reader.attr(gpc_node, "condition_number")),
    )
    sections = {
        name: _read_section(child)
        for name, child in node.items()
        if name not in _RESERVED_GROUPS and isinstance(child, h5py.Group)
    }
    torque_stats = node.get("torque_stats")
    uncertain_torque = {}
    if isinstance(torque_stats, h5py.Group):
        uncertain_torque = {
            "torque_mean": reader.array(torque_stats, "mean"),
            "torque_std": reader.array(torque_stats, "std"),
        }
    try:
        return PlanRecord(
            problem_yaml=reader.attr(node, "problem_yaml"),
            status=reader.attr(node, "status"),
            message=reader.attr(node, "message"),
            control_points=reader.array(solution, "control_points"),
            knots=reader.array(solution, "knots"),
            degree=int(reader.attr(solution, "degree")),
            time=reader.array(node, "time"),
            torque=reader.array(node, "torque"),
            **{name: reader.array(stats, name) for name in _STATS},
            gpc=gpc,
            objective=_read_attrs(reader.group(node, "objective")),
            constraints=_read_attrs(reader.group(node, "constraints")),
            timing=_read_attrs(reader.group(node, "timing")),
            attrs=_read_attrs(node, _RESERVED_PLAN_ATTRS),
            sections=sections,
            created=reader.attr(node, "created"),
            **uncertain_torque,
        )
    except ValueError as exc:  # PlanRecord rejects an unknown status
        raise reader.fail(f"{node.name}: {exc}") from None


# --------------------------------------------------------------------------- reading files


@contextlib.contextmanager
def _open_result(
    path: str | os.PathLike[str], kind: str | None
) -> Iterator[tuple[h5py.File, _Reader]]:
    """Open a result file for reading, check its format version and (if given) its kind.

    A file that is missing, not HDF5, truncated or of another format version is a
    ResultFileError naming the file. Errors raised by the body are not translated; wrap
    reads in `_reading` for that.
    """
    path = Path(path)
    reader = _Reader(path)
    if not path.exists():
        raise reader.fail("no such result file")
    if path.is_dir():
        raise reader.fail("is a folder, not a result file")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        hint = "corrupt or truncated" if _has_hdf5_signature(path) else "not an HDF5 file"
        raise reader.fail(f"cannot open result file ({hint}: {exc})") from None
    with h5:
        with _reading(reader):
            if "format_version" not in h5.attrs:
                raise reader.fail("not a motionuq result file (no 'format_version' attribute)")
            version = _decode_attr(h5.attrs["format_version"])
            if version != RESULT_FORMAT_VERSION:
                raise reader.fail(
                    f"result format version {version}; this motionuq ({__version__}) reads "
                    f"format version {RESULT_FORMAT_VERSION}"
                )
            found = _decode_attr(h5.attrs.get("kind", ""))
            if kind is not None and found != kind:
                raise reader.fail(f"is a {found or 'unknown'!r} result file, expected {kind!r}")
        yield h5, reader


@contextlib.contextmanager
def _reading(reader: _Reader) -> Iterator[None]:
    """Turn the errors h5py raises on a damaged file into a ResultFileError naming it."""
    try:
        yield
    except ResultFileError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        raise reader.fail(f"cannot read result file (corrupt or truncated?): {exc}") from None


def _has_hdf5_signature(path: Path) -> bool:
    try:
        return h5py.is_hdf5(path)
    except OSError:
        return False


def read_plan(path: str | os.PathLike[str]) -> PlanRecord:
    """The PlanRecord stored in a plan file; ResultFileError if it cannot be read."""
    with _open_result(path, KIND_PLAN) as (h5, reader), _reading(reader):
        return _read_plan_layout(reader, h5)


@dataclass(frozen=True)
class Solution:
    """A plan as another tool may write it: control points (n_ctrl, n_joints), the full
    knot vector (n_ctrl + degree + 1,) [s] and the degree (from the `degree` attribute of
    /solution, else len(knots) - n_ctrl - 1), and what a motionuq result file says of
    the problem (None in another tool's file): the root `formulation` attribute (a
    joint-path plan's) and the resolved problem's YAML."""

    control_points: NDArray
    knots: NDArray
    degree: int
    formulation: str | None = None
    problem_yaml: str | None = None


def read_solution(path: str | os.PathLike[str]) -> Solution:
    """The /solution of any HDF5 file holding at least /solution/control_points and
    /solution/knots (SPEC's layout; a complete motionuq result file is one);
    ResultFileError naming the file and the missing dataset otherwise."""
    path = Path(path)
    reader = _Reader(path)
    if not path.exists():
        raise reader.fail("no such plan file")
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        hint = "corrupt or truncated" if _has_hdf5_signature(path) else "not an HDF5 file"
        raise reader.fail(f"cannot open plan file ({hint}: {exc})") from None
    with h5, _reading(reader):
        for name in ("solution/control_points", "solution/knots"):
            if name not in h5:
                raise reader.fail(f"missing dataset /{name} (a plan file needs "
                                  "/solution/control_points and /solution/knots)")
        points = np.asarray(h5["solution/control_points"][()], dtype=float)
        knots = np.asarray(h5["solution/knots"][()], dtype=float)
        if points.ndim == 1:
            points = points[:, None]
        if points.ndim != 2 or knots.ndim != 1:
            raise reader.fail(f"/solution/control_points must be (n_ctrl, n_joints) and "
                              f"/solution/knots a vector; found {points.shape}, {knots.shape}")
        degree = h5["solution"].attrs.get("degree", len(knots) - points.shape[0] - 1)
        formulation, problem_yaml = (
            None if name not in h5.attrs else str(_decode_attr(h5.attrs[name]))
            for name in ("formulation", "problem_yaml")
        )
    return Solution(points, knots, int(_decode_attr(degree)), formulation, problem_yaml)


def read_pareto(path: str | os.PathLike[str]) -> ParetoRecord:
    """The ParetoRecord of a sweep file: one point a ``/points/NNN`` group solved so far."""
    with _open_result(path, KIND_PARETO) as (h5, reader), _reading(reader):
        return _read_pareto_file(h5, reader)


def read_any(path: str | os.PathLike[str]) -> PlanRecord | ParetoRecord:
    """A plan or a sweep record, by the file's ``kind`` attribute."""
    with _open_result(path, None) as (h5, reader), _reading(reader):
        kind = _decode_attr(h5.attrs.get("kind", ""))
        if kind == KIND_PLAN:
            return _read_plan_layout(reader, h5)
        if kind == KIND_PARETO:
            return _read_pareto_file(h5, reader)
        raise reader.fail(f"unknown result kind {kind!r}; valid: {[KIND_PLAN, KIND_PARETO]}")


def _read_pareto_file(h5: h5py.File, reader: _Reader) -> ParetoRecord:
    if "weights" not in h5.attrs:
        raise reader.fail("missing attribute 'weights' of /")
    points: dict[int, ParetoPoint] = {}
    for name, node in h5.get("points", {}).items():
        index = _point_index(reader, name)
        points[index] = ParetoPoint(
            index=index,
            weight=float(reader.attr(node, "weight")),
            plan=_read_plan_layout(reader, node),
            epsilon=float(_decode_attr(node.attrs.get("epsilon", np.nan))),
        )
    return ParetoRecord(
        problem_yaml=reader.attr(h5, "problem_yaml"),
        weights=np.asarray(h5.attrs["weights"], dtype=float),
        points=dict(sorted(points.items())),
        attrs=_read_attrs(h5, _RESERVED_PARETO_ATTRS),
        method=_sweep_method(h5),
    )


def _sweep_method(h5: h5py.File) -> str:
    return str(_decode_attr(h5.attrs.get("method", DEFAULT_SWEEP_METHOD)))


# --------------------------------------------------------------------------- writing files


def write_plan(path: str | os.PathLike[str], record: PlanRecord) -> Path:
    """Write `record` atomically as a plan file at `path`; returns the path.

    ``created`` is set to the current UTC time when ``record.created`` is empty (the
    record itself is not changed). Raises TypeError/ValueError for values that cannot be
    stored, leaving any earlier file at `path` as it was.
    """
    path = Path(path)
    with _atomic_file(path) as h5:
        _write_file_attrs(h5, KIND_PLAN)
        _write_plan_layout(h5, record)
    return path


def update_sections(
    path: str | os.PathLike[str], sections: Mapping[str, Mapping[str, Any]]
) -> Path:
    """Add or replace the named section groups of an existing plan file, atomically.

    Everything else in the file is kept. The file is rebuilt into a temporary copy
    (object by object, so replaced groups leave no dead space) and renamed over `path`.
    """
    path = Path(path)
    with _open_result(path, KIND_PLAN) as (src, reader), _atomic_file(path) as dst:
        with _reading(reader):
            _read_plan_layout(reader, src)  # refuse to carry an incomplete plan forward
            _copy_attrs(src, dst)
            for name, node in src.items():
                if name not in sections:
                    src.copy(node, dst, name=name)
        _write_sections(dst, sections)
    return path


def write_pareto(path: str | os.PathLike[str], record: ParetoRecord) -> Path:
    """Write a whole sweep file atomically; ``record.attrs['created']`` is kept if set."""
    path = Path(path)
    for index, point in record.points.items():
        if point.index != index:
            raise ValueError(f"points[{index}] has index {point.index}")
    with _atomic_file(path) as h5:
        _write_pareto_root(h5, record.problem_yaml, record.weights, record.attrs, record.method)
        points = h5.create_group("points", track_order=True)
        for index in sorted(record.points):
            _write_point(points, record.points[index])
    return path


def write_pareto_point(
    path: str | os.PathLike[str],
    point: ParetoPoint,
    problem_yaml: str,
    weights: NDArray | list[float] | tuple[float, ...],
    method: str = DEFAULT_SWEEP_METHOD,
) -> Path:
    """Add (or replace) one solved point of a sweep file, atomically.

    Creates the file if it does not exist. Otherwise the file is rebuilt under a temporary
    name with its earlier points and the new one and then renamed over `path`, so an
    interruption leaves the earlier points intact. A file that holds a sweep of another
    problem, other weights or another method is a ResultFileError (it is not overwritten).
    Meant for one writing process: two processes adding points at once could each miss
    the other's.
    """
    path = Path(path)
    weights = np.asarray(weights, dtype=float)
    if not path.exists():
        with _atomic_file(path) as h5:
            _write_pareto_root(h5, problem_yaml, weights, {}, method)
            _write_point(h5.create_group("points", track_order=True), point)
        return path
    with _open_result(path, KIND_PARETO) as (src, reader), _atomic_file(path) as dst:
        with _reading(reader):
            if _decode_attr(src.attrs.get("problem_yaml")) != problem_yaml:
                raise reader.fail("holds a sweep of another problem; remove it or write elsewhere")
            old_weights = np.asarray(src.attrs.get("weights"), dtype=float)
            if old_weights.shape != weights.shape or not np.array_equal(old_weights, weights):
                raise reader.fail(
                    f"holds a sweep with weights {old_weights.tolist()}, not {weights.tolist()}"
                )
            if _sweep_method(src) != method:
                raise reader.fail(
                    f"holds a {_sweep_method(src)} sweep, not a {method} one; remove it or "
                    "write elsewhere"
                )
            _copy_attrs(src, dst)
            for name, node in src.items():
                if name != "points":
                    src.copy(node, dst, name=name)
            earlier = {
                _point_index(reader, name): node for name, node in src.get("points", {}).items()
            }
        points = dst.create_group("points", track_order=True)
        for index in sorted({*earlier, point.index}):
            if index == point.index:
                _write_point(points, point)
            else:
                with _reading(reader):
                    src.copy(earlier[index], points, name=_point_name(index))
    return path


def _point_name(index: int) -> str:
    return f"{int(index):03d}"


def _point_index(reader: _Reader, name: str) -> int:
    try:
        return int(name)
    except ValueError:
        raise reader.fail(f"unexpected group /points/{name} (not a point index)") from None


def _copy_attrs(src: h5py.Group, dst: h5py.Group) -> None:
    # Copy with the stored HDF5 type, so that e.g. string arrays stay string arrays.
    for key, value in src.attrs.items():
        dst.attrs.create(key, value, dtype=src.attrs.get_id(key).dtype)


def _write_pareto_root(
    h5: h5py.File, problem_yaml: str, weights: Any, attrs: Mapping[str, Any], method: str
) -> None:
    clash = sorted(_RESERVED_PARETO_ATTRS.intersection(attrs))
    if clash:
        raise ValueError(f"attrs: {clash} are set by the result layout and cannot be attrs")
    _write_file_attrs(h5, KIND_PARETO)
    h5.attrs["problem_yaml"] = str(problem_yaml)
    h5.attrs["weights"] = np.asarray(weights, dtype=float)
    h5.attrs["method"] = str(method)
    h5.attrs["created"] = _now()  # replaced below when attrs carries its own
    _write_attrs(h5, attrs, "attrs")


def _write_point(points: h5py.Group, point: ParetoPoint) -> None:
    node = points.create_group(_point_name(point.index), track_order=True)
    _write_plan_layout(node, point.plan)
    node.attrs["weight"] = float(point.weight)
    node.attrs["epsilon"] = float(point.epsilon)
    node.attrs["effort"] = point.effort
    node.attrs["terminal_variance"] = point.terminal_variance
    node.attrs["terminal_error_std"] = np.asarray(point.plan.terminal_error_std, dtype=float)
