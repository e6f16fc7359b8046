"""Load, validate and dump problem files.

``load_problem(path)`` reads YAML (with line numbers), applies ``key.path=value`` overrides,
checks every key and value and returns a resolved, frozen ``Problem``; ``dump_problem``
writes it back as YAML text that loads to an equal problem.

Validation collects every error it can: each field is checked on its own, cross-field checks
(list lengths per joint, control points vs time points, start pose vs obstacles, basis
size) run when the fields they need are valid. The raised SpecError is the first error in
file order; ``error.errors`` holds all of them.
"""

from __future__ import annotations

import difflib
import math
import re
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from motionuq.errors import SpecError
from motionuq.models.planar.kinematics import joint_positions
from motionuq.spec import model
from motionuq.spec.expr import is_number, parse_number
from motionuq.spec.model import (
    Circle,
    Collocation,
    Constraints,
    Controls,
    Environment,
    Link,
    Numerics,
    Objective,
    Problem,
    Solver,
    System,
    Task,
    Truncation,
    UncertainParameter,
    Uncertainty,
    Wall,
)
from motionuq.spec.yaml_source import KeyPath, YamlDocument, format_path, load_yaml, load_yaml_value

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")
"""A problem name is a result file stem: letters, digits, '.', '_', '-'; at most 100."""
DEFAULT_NAME = "problem"
"""Name of a problem without ``name:`` read from a string."""
MIN_NORMAL_NORM = 1e-12
"""Smallest accepted length of a wall normal before normalising."""
UNIT_NORMAL_TOLERANCE = 1e-15
"""A wall normal whose length is within this of 1 is taken as given (not re-normalised)."""
POSE_TOLERANCE = 1e-9
"""Slack [m] of the start/target pose checks (a joint exactly on the wall is inside)."""

TOP_KEYS = (
    "name", "system", "task", "controls", "environment", "objective",
    "constraints", "solver", "numerics", "uncertainty",
)  # fmt: skip
SYSTEM_KEYS = ("kind", "gravity", "links", "payload_mass", "joint_damping")
LINK_KEYS = ("length", "mass", "com", "inertia")
TASK_KEYS = ("duration", "q0", "qd0", "qf", "qdf", "time_points")
CONTROLS_KEYS = ("degree", "control_points", "torque_limits", "initial")
ENVIRONMENT_KEYS = ("wall", "obstacles")
WALL_KEYS = ("point", "normal")
CIRCLE_KEYS = ("shape", "center", "radius")
OBJECTIVE_KEYS = ("effort", "terminal_variance", "terminal_mean_error", "power")
CONSTRAINTS_KEYS = ("sigma_factor", "mode", "coverage", "terminal")
SOLVER_KEYS = ("max_iterations", "tolerance", "warm_start", "starts")
NUMERICS_KEYS = ("method", "max_step", "seed")
UNCERTAINTY_KEYS = ("order", "collocation", "parameters", "truncation")
COLLOCATION_KEYS = ("factor", "rule")
TRUNCATION_KEYS = ("q_norm", "max_interaction")

_MISSING: Any = object()
_FAILED: Any = object()


def _describe(value: Any) -> str:
    """How a wrong value reads in a message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return repr(text)
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping" if value else "an empty mapping"
    if is_number(value):
        return repr(value)
    return f"a {type(value).__name__}"


def _fmt(value: float) -> str:
    return f"{value:.6g}"


class _Validator:
    """Checks a YamlDocument and builds a Problem, collecting errors."""

    def __init__(self, document: YamlDocument) -> None:
        self.doc = document
        self.errors: list[SpecError] = []

    # -- error handling -------------------------------------------------------------------

    def error(self, path: KeyPath, message: str) -> SpecError:
        return self.doc.error(path, message)

    def attempt(self, function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """function(*args, **kwargs), or _FAILED after recording its SpecError."""
        try:
            return function(*args, **kwargs)
        except _Failed:
            return _FAILED
        except SpecError as error:
            self.errors.append(error)
            return _FAILED

    @staticmethod
    def failed(*values: Any) -> bool:
        return any(value is _FAILED for value in values)

    # -- readers: each raises a located SpecError -------------------------------------------

    def mapping(
        self,
        path: KeyPath,
        raw: Any,
        allowed: Sequence[str],
        required: Sequence[str] = (),
        *,
        null_is_empty: bool = True,
    ) -> dict[str, Any]:
        """``raw`` as a mapping; unknown keys are recorded (with a near miss), missing
        required keys raise."""
        if raw is None and null_is_empty:
            raw = {}
        if not isinstance(raw, dict):
            raise self.error(path, f"expected a mapping with keys {', '.join(allowed)}; "
                                   f"found {_describe(raw)}")
        for key in raw:
            if key not in allowed:
                self.errors.append(self.error((*path, key), self.unknown_key(key, allowed)))
        missing = [key for key in required if key not in raw]
        if missing:
            also = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
            raise self.error((*path, missing[0]), f"required key is missing{also}")
        return raw

    @staticmethod
    def unknown_key(key: str, allowed: Iterable[str]) -> str:
        allowed = list(allowed)
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
        if close:
            return f"unknown key {key!r}; did you mean {close[0]!r}?"
        return f"unknown key {key!r}; valid keys: {', '.join(allowed)}"

    def number(
        self,
        path: KeyPath,
        raw: Any,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        allow_inf: bool = False,
        what: str = "",
    ) -> float:
        """A finite number (or an expression of numbers and pi) within the given bounds."""
        if allow_inf and isinstance(raw, float) and math.isinf(raw):
            value = raw
        else:
            if raw is None or isinstance(raw, (list, dict)):
                raise self.error(path, f"expected a number, found {_describe(raw)}")
            try:
                value = parse_number(raw)
            except SpecError as error:
                raise self.error(path, error.message) from None
        if math.isfinite(value) and abs(value) > model.MAX_MAGNITUDE:
            hint = "; write .inf for no limit" if allow_inf else ""
            raise self.error(path, f"must be at most {model.MAX_MAGNITUDE:g} in magnitude, "
                                   f"found {_fmt(value)}{hint}")
        self.bounds(path, value, gt=gt, ge=ge, lt=lt, le=le, what=what)
        return value

    def bounds(
        self,
        path: KeyPath,
        value: float,
        *,
        gt: float | None = None,
        ge: float | None = None,
        lt: float | None = None,
        le: float | None = None,
        what: str = "",
    ) -> None:
        label = f" ({what})" if what else ""
        for bound, holds, sign in (
            (gt, lambda b: value > b, ">"),
            (ge, lambda b: value >= b, ">="),
            (lt, lambda b: value < b, "<"),
            (le, lambda b: value <= b, "<="),
        ):
            if bound is not None and not holds(bound):
                raise self.error(path, f"must be {sign} {_fmt(bound)}{label}, found {_fmt(value)}")

    def integer(
        self, path: KeyPath, raw: Any, *, ge: int | None = None, what: str = ""
    ) -> int:
        """An integer (integral floats and expressions are accepted) >= ge."""
        if isinstance(raw, int) and not isinstance(raw, bool):
            value = raw
        else:
            if raw is None or isinstance(raw, (list, dict)):
                raise self.error(path, f"expected an integer, found {_describe(raw)}")
            try:
                number = parse_number(raw)
            except SpecError as error:
                raise self.error(path, error.message.replace("a number", "an integer")) from None
            if not number.is_integer():
                raise self.error(path, f"expected an integer, found {_describe(raw)}")
            value = int(number)
        if ge is not None and value < ge:
            label = f" ({what})" if what else ""
            raise self.error(path, f"must be >= {ge}{label}, found {value}")
        return value

    def choice(self, path: KeyPath, raw: Any, choices: Sequence[str]) -> str:
        """One of ``choices``; the error lists them."""
        if not isinstance(raw, str):
            raise self.error(path, f"expected one of {', '.join(choices)}; found {_describe(raw)}")
        if raw not in choices:
            close = difflib.get_close_matches(raw, choices, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise self.error(path, f"unknown value {raw!r}{hint} (valid: {', '.join(choices)})")
        return raw

    def vector(
        self, path: KeyPath, raw: Any, n: int, what: str, **bounds: Any
    ) -> tuple[float, ...]:
        """A list of exactly n numbers; ``bounds`` as for number()."""
        if not isinstance(raw, list):
            raise self.error(path, f"expected a list of {n} numbers ({what}), "
                                   f"found {_describe(raw)}")
        if len(raw) != n:
            raise self.error(path, f"expected {n} values ({what}), found {len(raw)}")
        values = [self.attempt(self.number, (*path, i), item, **bounds)
                  for i, item in enumerate(raw)]
        if self.failed(*values):
            raise _Failed
        return tuple(values)

    def optional(self, raw: dict[str, Any], key: str, default: Any, reader: Callable[..., Any],
                 path: KeyPath, *args: Any, **kwargs: Any) -> Any:
        """reader(path + (key,), raw[key], ...) or ``default`` if the key is absent; _FAILED on
        a recorded error."""
        if key not in raw:
            return default
        return self.attempt(reader, (*path, key), raw[key], *args, **kwargs)

    # -- sections ---------------------------------------------------------------------------

    def problem(self, overrides: tuple[str, ...]) -> Problem:
        data = self.mapping((), self.doc.data, TOP_KEYS, ("system", "task"))
        name = self.optional(data, "name", self.default_name(), self.name, ())
        system = self.attempt(self.system, ("system",), data["system"])
        n_joints = self.count_links(data["system"])
        task = self.attempt(self.task, ("task",), data["task"], n_joints)
        time_points = self.time_points(data["task"])
        controls = self.attempt(self.controls, ("controls",), data.get("controls"), n_joints,
                                time_points)
        environment = self.attempt(self.environment, ("environment",), data.get("environment"))
        uncertainty = self.attempt(self.uncertainty, ("uncertainty",), data.get("uncertainty"),
                                   system)
        objective = self.attempt(self.objective, ("objective",), data.get("objective"),
                                 uncertainty)
        constraints = self.attempt(self.constraints, ("constraints",), data.get("constraints"))
        solver = self.attempt(self.solver, ("solver",), data.get("solver"))
        numerics = self.attempt(self.numerics, ("numerics",), data.get("numerics"))
        if not self.failed(system, task, environment):
            for key in ("q0", "qf"):
                self.attempt(self.check_pose, ("task", key), getattr(task, key), system,
                             environment)
        if not self.failed(system, task, uncertainty):
            self.attempt(self.check_size, system, task, uncertainty)
        sections = (name, system, task, controls, environment, uncertainty, objective,
                    constraints, solver, numerics)
        if self.failed(*sections) and not self.errors:  # pragma: no cover - a safety net
            self.errors.append(self.error((), "invalid problem"))
        if self.errors:
            raise _Failed
        return Problem(
            name=name, system=system, task=task, controls=controls, environment=environment,
            objective=objective, constraints=constraints, solver=solver, numerics=numerics,
            uncertainty=uncertainty, source=self.doc.source, overrides=overrides,
        )

    def raise_errors(self) -> None:
        if not self.errors:
            return
        # The first error in file order leads; errors from overrides (no line) come last.
        ordered = sorted(self.errors, key=lambda e: (e.line is None, e.line or 0))
        first = ordered[0]
        first.errors = tuple(ordered)  # type: ignore[attr-defined]
        raise first

    def default_name(self) -> str:
        source = self.doc.source
        if source.startswith("<"):
            return DEFAULT_NAME
        stem = Path(source).stem
        return stem if NAME_PATTERN.match(stem) else DEFAULT_NAME

    def name(self, path: KeyPath, raw: Any) -> str:
        if not isinstance(raw, str):
            hint = "; quote it" if is_number(raw) or isinstance(raw, bool) else ""
            raise self.error(path, f"expected a string (the result file stem), "
                                   f"found {_describe(raw)}{hint}")
        if not NAME_PATTERN.match(raw):
            raise self.error(path, f"{raw[:40]!r} is not a valid file stem (letters, digits, "
                                   "'.', '_', '-'; starting with a letter or digit; at most 100)")
        return raw

    @staticmethod
    def count_links(raw: Any) -> int | None:
        if isinstance(raw, dict) and isinstance(raw.get("links"), list) and raw["links"]:
            return len(raw["links"])
        return None

    def time_points(self, raw_task: Any) -> int | None:
        if not isinstance(raw_task, dict):
            return None
        value = raw_task.get("time_points", Task.__dataclass_fields__["time_points"].default)
        try:
            return self.integer(("task", "time_points"), value, ge=2)
        except SpecError:
            return None  # reported by task()

    def system(self, path: KeyPath, raw: Any) -> System:
        raw = self.mapping(path, raw, SYSTEM_KEYS, ("links",), null_is_empty=False)
        kind = self.optional(raw, "kind", "planar-serial", self.choice, path, model.SYSTEM_KINDS)
        gravity = self.optional(raw, "gravity", 9.81, self.number, path, ge=0.0,
                                what="gravity [m/s^2] along -y")
        payload = self.optional(raw, "payload_mass", 0.0, self.number, path, ge=0.0,
                                what="payload mass [kg]")
        links = self.attempt(self.links, (*path, "links"), raw["links"])
        damping = _FAILED
        if not self.failed(links):
            damping = self.optional(raw, "joint_damping", None, self.vector, path, len(links),
                                    "one per joint, N m s/rad", ge=0.0)
        elif "joint_damping" in raw:
            n = self.count_links(raw)
            if n is not None:
                self.optional(raw, "joint_damping", None, self.vector, path, n,
                              "one per joint, N m s/rad", ge=0.0)
        if self.failed(kind, gravity, payload, links, damping):
            raise _Failed
        return System(kind=kind, gravity=gravity, links=links, payload_mass=payload,
                      joint_damping=damping)

    def links(self, path: KeyPath, raw: Any) -> tuple[Link, ...]:
        if not isinstance(raw, list) or not raw:
            raise self.error(path, "expected a non-empty list of links "
                                   f"({{length: ..., mass: ...}}), found {_describe(raw)}")
        links = [self.attempt(self.link, (*path, i), item) for i, item in enumerate(raw)]
        if self.failed(*links):
            raise _Failed
        return tuple(links)

    def link(self, path: KeyPath, raw: Any) -> Link:
        raw = self.mapping(path, raw, LINK_KEYS, ("length", "mass"), null_is_empty=False)
        length = self.attempt(self.number, (*path, "length"), raw["length"],
                              ge=model.MIN_LINK_LENGTH, what="link length [m]")
        mass = self.attempt(self.number, (*path, "mass"), raw["mass"], gt=0.0,
                            what="link mass [kg]")
        com = self.optional(raw, "com", None, self.number, path, ge=0.0,
                            what="centre of mass [m] from the proximal joint")
        inertia = self.optional(raw, "inertia", None, self.number, path, gt=0.0,
                                what="inertia about the centre of mass [kg m^2]")
        if self.failed(length, mass, com, inertia):
            raise _Failed
        if inertia is None and mass * length**2 / 12.0 > model.MAX_MAGNITUDE:
            raise self.error((*path, "mass"), f"the derived inertia m l^2 / 12 = "
                             f"{_fmt(mass * length**2 / 12.0)} kg m^2 would exceed "
                             f"{model.MAX_MAGNITUDE:g}; give a smaller mass or length")
        if com is not None and com > length:
            raise self.error((*path, "com"), f"must be <= the link length {_fmt(length)} m "
                                              f"(centre of mass on the link), found {_fmt(com)}")
        return Link(length=length, mass=mass, com=com, inertia=inertia)

    def task(self, path: KeyPath, raw: Any, n_joints: int | None) -> Task:
        raw = self.mapping(path, raw, TASK_KEYS, ("duration", "q0", "qf"), null_is_empty=False)
        duration = self.attempt(self.number, (*path, "duration"), raw["duration"], gt=0.0,
                                what="duration [s]")
        time_points = self.optional(raw, "time_points", 101, self.integer, path, ge=2,
                                    what="time grid points")
        values: dict[str, Any] = {}
        units = {"q0": "rad", "qf": "rad", "qd0": "rad/s", "qdf": "rad/s"}
        for key in ("q0", "qd0", "qf", "qdf"):
            if n_joints is None:
                values[key] = _FAILED  # reported with the links
            else:
                values[key] = self.optional(raw, key, None, self.vector, path, n_joints,
                                            f"one per joint, {units[key]}")
        if self.failed(duration, time_points, *values.values()):
            raise _Failed
        return Task(duration=duration, time_points=time_points, **values)

    def controls(
        self, path: KeyPath, raw: Any, n_joints: int | None, time_points: int | None
    ) -> Controls:
        raw = self.mapping(path, raw, CONTROLS_KEYS)
        degree = self.optional(raw, "degree", 3, self.integer, path, ge=1,
                               what="B-spline degree")
        n_ctrl = self.optional(raw, "control_points", 12, self.integer, path, ge=1,
                               what="control points per joint")
        if not self.failed(degree, n_ctrl) and degree >= n_ctrl:
            at = path + (("degree",) if "degree" in raw else ("control_points",))
            self.errors.append(self.error(
                at, f"degree {degree} needs more control points than {n_ctrl} (degree < "
                    "control_points)"))
            n_ctrl = _FAILED
        if not self.failed(n_ctrl) and time_points is not None and n_ctrl > time_points:
            self.errors.append(self.error(
                (*path, "control_points"),
                f"{n_ctrl} control points are more than the {time_points} time points "
                "(task.time_points); the torques would not be determined by the grid"))
            n_ctrl = _FAILED
        if n_joints is None:
            raise _Failed
        limits = self.optional(raw, "torque_limits", ((-math.inf, math.inf),) * n_joints,
                               self.torque_limits, path, n_joints)
        initial = None
        if not self.failed(n_ctrl):
            initial = self.optional(raw, "initial", None, self.initial, path, n_ctrl, n_joints)
        if self.failed(degree, n_ctrl, limits, initial):
            raise _Failed
        if initial is not None:
            self.check_initial((*path, "initial"), initial, limits)
        return Controls(degree=degree, control_points=n_ctrl, torque_limits=limits,
                        initial=initial)

    def torque_limits(
        self, path: KeyPath, raw: Any, n_joints: int
    ) -> tuple[tuple[float, float], ...]:
        shape = (f"a pair [low, high] for every joint or one pair per joint "
                 f"({n_joints} pairs), N m")
        if not isinstance(raw, list):
            raise self.error(path, f"expected {shape}; found {_describe(raw)}")
        if len(raw) == 2 and not any(isinstance(item, list) for item in raw):
            return (self.pair(path, raw),) * n_joints
        if not all(isinstance(item, list) for item in raw):
            raise self.error(path, f"expected {shape}; found a list mixing numbers and lists")
        if len(raw) != n_joints:
            raise self.error(path, f"expected {n_joints} pairs (one per joint), found "
                                   f"{len(raw)}")
        pairs = [self.attempt(self.pair, (*path, i), item) for i, item in enumerate(raw)]
        if self.failed(*pairs):
            raise _Failed
        return tuple(pairs)

    def pair(self, path: KeyPath, raw: Any) -> tuple[float, float]:
        if not isinstance(raw, list) or len(raw) != 2:
            found = f"{len(raw)} values" if isinstance(raw, list) else _describe(raw)
            raise self.error(path, f"expected a pair [low, high] of torques [N m], found {found}")
        low = self.attempt(self.number, (*path, 0), raw[0], allow_inf=True)
        high = self.attempt(self.number, (*path, 1), raw[1], allow_inf=True)
        if self.failed(low, high):
            raise _Failed
        if not low < high:
            raise self.error(path, f"inverted bounds: low {_fmt(low)} must be < high {_fmt(high)}")
        return (low, high)

    def initial(
        self, path: KeyPath, raw: Any, n_ctrl: int, n_joints: int
    ) -> tuple[tuple[float, ...], ...] | None:
        if raw is None:
            return None
        if not isinstance(raw, list):
            raise self.error(path, f"expected {n_ctrl} rows of {n_joints} torques "
                                   f"(control_points x n_joints), found {_describe(raw)}")
        if len(raw) != n_ctrl:
            raise self.error(path, f"expected {n_ctrl} rows (control_points x n_joints = "
                                   f"{n_ctrl} x {n_joints}), found {len(raw)}")
        rows = [self.attempt(self.vector, (*path, i), row, n_joints, "one torque per joint")
                for i, row in enumerate(raw)]
        if self.failed(*rows):
            raise _Failed
        return tuple(rows)

    def check_initial(
        self, path: KeyPath, initial: tuple[tuple[float, ...], ...],
        limits: tuple[tuple[float, float], ...],
    ) -> None:
        for i, row in enumerate(initial):
            for j, value in enumerate(row):
                low, high = limits[j]
                if not low <= value <= high:
                    self.errors.append(self.error(
                        (*path, i, j),
                        f"initial control point {_fmt(value)} outside torque_limits of joint "
                        f"{j} [{_fmt(low)}, {_fmt(high)}]"))

    def environment(self, path: KeyPath, raw: Any) -> Environment:
        raw = self.mapping(path, raw, ENVIRONMENT_KEYS)
        wall = self.optional(raw, "wall", None, self.wall, path)
        obstacles = self.optional(raw, "obstacles", (), self.obstacles, path)
        if self.failed(wall, obstacles):
            raise _Failed
        return Environment(wall=wall, obstacles=obstacles)

    def wall(self, path: KeyPath, raw: Any) -> Wall | None:
        if raw is None:
            return None
        raw = self.mapping(path, raw, WALL_KEYS, WALL_KEYS, null_is_empty=False)
        point = self.attempt(self.vector, (*path, "point"), raw["point"], 2, "x, y in m")
        normal = self.attempt(self.vector, (*path, "normal"), raw["normal"], 2,
                              "direction pointing into the allowed side")
        if self.failed(point, normal):
            raise _Failed
        norm = math.hypot(*normal)
        if not norm > MIN_NORMAL_NORM:
            raise self.error((*path, "normal"), "the normal must not be zero")
        # A normal already of unit length is kept bit for bit, so that normalising is
        # idempotent and a dumped problem loads back equal.
        if abs(norm - 1.0) <= UNIT_NORMAL_TOLERANCE:
            return Wall(point=point, normal=normal)
        unit = (normal[0] / norm, normal[1] / norm)
        return Wall(point=point, normal=unit)

    def obstacles(self, path: KeyPath, raw: Any) -> tuple[Circle, ...]:
        if raw is None:
            return ()
        if not isinstance(raw, list):
            raise self.error(path, f"expected a list of obstacles, found {_describe(raw)}")
        circles = [self.attempt(self.obstacle, (*path, i), item) for i, item in enumerate(raw)]
        if self.failed(*circles):
            raise _Failed
        return tuple(circles)

    def obstacle(self, path: KeyPath, raw: Any) -> Circle:
        raw = self.mapping(path, raw, CIRCLE_KEYS, ("shape",), null_is_empty=False)
        self.choice((*path, "shape"), raw["shape"], model.OBSTACLE_SHAPES)
        missing = [key for key in ("center", "radius") if key not in raw]
        if missing:
            also = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
            raise self.error((*path, missing[0]), f"required key of a circle is missing{also}")
        center = self.attempt(self.vector, (*path, "center"), raw["center"], 2, "x, y in m")
        radius = self.attempt(self.number, (*path, "radius"), raw["radius"], gt=0.0,
                              what="radius [m]")
        if self.failed(center, radius):
            raise _Failed
        return Circle(center=center, radius=radius)

    def objective(self, path: KeyPath, raw: Any, uncertainty: Any) -> Objective:
        raw = self.mapping(path, raw, OBJECTIVE_KEYS)
        defaults = Objective()
        weights = {key: self.optional(raw, key, getattr(defaults, key), self.number, path,
                                      ge=0.0, what="a weight")
                   for key in OBJECTIVE_KEYS}
        if self.failed(*weights.values()):
            raise _Failed
        if not any(weights.values()):
            raise self.error(path, "all objective weights are zero; give at least one "
                                   f"positive weight ({', '.join(OBJECTIVE_KEYS)})")
        statistical = ("terminal_variance",)
        if uncertainty is None and not any(
            value for key, value in weights.items() if key not in statistical
        ):
            raise self.error(
                (*path, "terminal_variance"),
                "a deterministic problem has zero terminal variance; add an 'uncertainty' "
                "section or weight another term")
        return Objective(**weights)

    def constraints(self, path: KeyPath, raw: Any) -> Constraints:
        raw = self.mapping(path, raw, CONSTRAINTS_KEYS)
        defaults = Constraints()
        sigma = self.optional(raw, "sigma_factor", defaults.sigma_factor, self.number, path,
                              ge=0.0, what="k in mean - k std")
        mode = self.optional(raw, "mode", defaults.mode, self.choice, path,
                             model.CONSTRAINT_MODES)
        coverage = self.optional(raw, "coverage", defaults.coverage, self.number, path, gt=0.0,
                                 lt=1.0, what="a probability")
        terminal = self.optional(raw, "terminal", defaults.terminal, self.choice, path,
                                 model.TERMINAL_MODES)
        if self.failed(sigma, mode, coverage, terminal):
            raise _Failed
        return Constraints(sigma_factor=sigma, mode=mode, coverage=coverage, terminal=terminal)

    def solver(self, path: KeyPath, raw: Any) -> Solver:
        raw = self.mapping(path, raw, SOLVER_KEYS)
        defaults = Solver()
        iterations = self.optional(raw, "max_iterations", defaults.max_iterations,
                                   self.integer, path, ge=1)
        tolerance = self.optional(raw, "tolerance", defaults.tolerance, self.number, path,
                                  gt=0.0)
        warm = self.optional(raw, "warm_start", defaults.warm_start, self.choice, path,
                             model.WARM_STARTS)
        starts = self.optional(raw, "starts", defaults.starts, self.integer, path, ge=1)
        if self.failed(iterations, tolerance, warm, starts):
            raise _Failed
        return Solver(max_iterations=iterations, tolerance=tolerance, warm_start=warm,
                      starts=starts)

    def numerics(self, path: KeyPath, raw: Any) -> Numerics:
        raw = self.mapping(path, raw, NUMERICS_KEYS)
        method = self.optional(raw, "method", model.DEFAULT_METHOD, self.choice, path,
                               model.INTEGRATION_METHODS)
        max_step = model.DEFAULT_MAX_STEP
        if raw.get("max_step") is not None:
            max_step = self.optional(raw, "max_step", None, self.number, path, gt=0.0,
                                     what="largest step [s], or null")
        seed = self.optional(raw, "seed", 0, self.integer, path, ge=0)
        if self.failed(method, max_step, seed):
            raise _Failed
        return Numerics(method=method, max_step=max_step, seed=seed)

    # -- uncertainty --------------------------------------------------------------------------

    def uncertainty(self, path: KeyPath, raw: Any, system: Any) -> Uncertainty | None:
        if raw is None:
            return None
        raw = self.mapping(path, raw, UNCERTAINTY_KEYS, ("parameters",), null_is_empty=False)
        order = self.optional(raw, "order", 5, self.integer, path, ge=0,
                              what="polynomial order")
        collocation = self.optional(raw, "collocation", Collocation(), self.collocation, path)
        truncation = self.optional(raw, "truncation", Truncation(), self.truncation, path)
        parameters = self.attempt(self.parameters, (*path, "parameters"), raw["parameters"],
                                  system)
        if self.failed(order, collocation, truncation, parameters):
            raise _Failed
        return Uncertainty(order=order, collocation=collocation, parameters=parameters,
                           truncation=truncation)

    def collocation(self, path: KeyPath, raw: Any) -> Collocation:
        raw = self.mapping(path, raw, COLLOCATION_KEYS)
        factor = self.optional(raw, "factor", 3.0, self.number, path, ge=1.0,
                               what="n_cp / n_b")
        rules = (model.DEFAULT_COLLOCATION_RULE, *model.COLLOCATION_RULES)
        rule = self.optional(raw, "rule", model.DEFAULT_COLLOCATION_RULE, self.choice, path,
                             rules)
        if self.failed(factor, rule):
            raise _Failed
        return Collocation(factor=factor, rule=rule)

    def truncation(self, path: KeyPath, raw: Any) -> Truncation:
        raw = self.mapping(path, raw, TRUNCATION_KEYS)
        q_norm = self.optional(raw, "q_norm", 1.0, self.number, path, gt=0.0, le=1.0,
                               what="q-norm of the multi-indices")
        max_interaction = None
        if raw.get("max_interaction") is not None:
            max_interaction = self.optional(raw, "max_interaction", None, self.integer, path,
                                            ge=1, what="non-zero entries per multi-index")
        if self.failed(q_norm, max_interaction):
            raise _Failed
        return Truncation(q_norm=q_norm, max_interaction=max_interaction)

    def parameters(
        self, path: KeyPath, raw: Any, system: Any
    ) -> tuple[UncertainParameter, ...]:
        if not isinstance(raw, dict) or not raw:
            raise self.error(path, "expected a mapping of parameter paths to distributions "
                                   "(payload_mass: {distribution: uniform, low: 0.5, high: "
                                   f"1.5}}), found {_describe(raw)}; leave out 'uncertainty' "
                                   "for a deterministic problem")
        parameters = [self.attempt(self.parameter, (*path, key), key, value, system)
                      for key, value in raw.items()]
        if self.failed(*parameters):
            raise _Failed
        return tuple(parameters)

    def parameter(self, path: KeyPath, key: str, raw: Any, system: Any) -> UncertainParameter:
        try:
            head, index, link_field = model.split_parameter_path(key)
        except ValueError as error:
            raise self.error(path, str(error)) from None
        if index is not None and not self.failed(system) and index >= system.n_joints:
            raise self.error(path, f"index {index} out of range: the arm has "
                                   f"{system.n_joints} joints (valid 0..{system.n_joints - 1})")
        if not isinstance(raw, dict) or "distribution" not in raw:
            raise self.error(path, "expected a mapping with 'distribution' (one of "
                                   f"{', '.join(model.DISTRIBUTIONS)}) and its parameters, "
                                   f"found {_describe(raw)}")
        distribution = self.choice((*path, "distribution"), raw["distribution"],
                                   tuple(model.DISTRIBUTIONS))
        names = model.DISTRIBUTIONS[distribution]
        defaults = model.DISTRIBUTION_DEFAULTS.get(distribution, {})
        required = [name for name in names if name not in defaults]
        self.mapping(path, raw, ("distribution", *names), required)
        params = {name: self.attempt(self.number, (*path, name), raw[name])
                  if name in raw else float(defaults[name]) for name in names}
        if self.failed(*params.values()):
            raise _Failed
        self.check_distribution(path, distribution, params)
        if not self.failed(system):
            self.check_support(path, head, index, link_field, distribution, params, system)
        return UncertainParameter(path=key, distribution=distribution, params=params,
                                  line=self.doc.line(path))

    def check_distribution(self, path: KeyPath, distribution: str,
                           params: dict[str, float]) -> None:
        positive = {"normal": ("std",), "beta": ("alpha", "beta"), "gamma": ("shape", "scale")}
        for name in positive.get(distribution, ()):
            self.bounds((*path, name), params[name], gt=0.0, what=f"{distribution} {name}")
        if "low" in params:
            low, high = params["low"], params["high"]
            if not low < high:
                raise self.error((*path, "low"), f"inverted bounds: low {_fmt(low)} must be "
                                                  f"< high {_fmt(high)}")
            if not math.isfinite(high - low):
                raise self.error((*path, "low"), "the interval [low, high] is too wide")

    def check_support(
        self, path: KeyPath, head: str, index: int | None, link_field: str | None,
        distribution: str, params: dict[str, float], system: System,
    ) -> None:
        """Refuse a distribution with more than NONPHYSICAL_PROBABILITY outside the physical
        range of its parameter."""
        if head == "links":
            name = str(link_field)
            if link_field == "com" and index is not None:
                low, high, text = 0.0, system.links[index].length, "outside [0, length]"
            elif link_field == "length":
                low, high, text = model.MIN_LINK_LENGTH, math.inf, f"< {model.MIN_LINK_LENGTH:g} m"
            else:
                low, high, text = 0.0, math.inf, "<= 0"
        elif head in ("payload_mass", "gravity", "joint_damping"):
            name, low, high, text = head, 0.0, math.inf, "< 0"
        else:
            return  # initial angles and velocities may take any value
        frozen = _scipy_distribution(distribution, params)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            outside = float(frozen.cdf(low)) + float(frozen.sf(high))
        if not math.isfinite(outside):
            raise self.error(path, f"cannot evaluate the {distribution} distribution")
        if outside > model.NONPHYSICAL_PROBABILITY:
            shown = ", ".join(f"{k}={_fmt(v)}" for k, v in params.items())
            raise self.error(
                path,
                f"{distribution}({shown}) puts probability {outside:.3g} on non-physical "
                f"values ({name.replace('_', ' ')} {text}); at most "
                f"{model.NONPHYSICAL_PROBABILITY:g} is allowed",
            )

    # -- cross checks -------------------------------------------------------------------------

    def check_pose(self, path: KeyPath, q: tuple[float, ...], system: System,
                   environment: Environment) -> None:
        """A start or target pose (nominal lengths) must clear the obstacles and the wall."""
        which = "start" if path[-1] == "q0" else "target"
        positions = joint_positions(np.asarray(q), np.asarray(system.lengths))
        for k, circle in enumerate(environment.obstacles):
            center = np.asarray(circle.center)
            for i in range(system.n_joints):
                distance = _segment_distance(center, positions[i], positions[i + 1])
                if distance < circle.radius - POSE_TOLERANCE:
                    raise self.error(
                        path,
                        f"the {which} pose has link {i} inside obstacle {k} (distance "
                        f"{_fmt(distance)} m from the center < radius {_fmt(circle.radius)} m)",
                    )
        wall = environment.wall
        if wall is not None:
            signed = (positions - np.asarray(wall.point)) @ np.asarray(wall.normal)
            for i, distance in enumerate(signed):
                if distance < -POSE_TOLERANCE:
                    joint = ("the tip" if i == system.n_joints
                             else "joint 0 (the base)" if i == 0 else f"joint {i}")
                    raise self.error(
                        path,
                        f"the {which} pose has {joint} outside the wall's half-plane "
                        f"({_fmt(-distance)} m behind the wall)",
                    )

    def check_size(self, system: System, task: Task, uncertainty: Uncertainty | None) -> None:
        """Refuse problems whose propagation would exceed MAX_PROPAGATION_ELEMENTS."""
        per_sample = task.time_points * 2 * system.n_joints
        if uncertainty is None:
            if per_sample > model.MAX_PROPAGATION_ELEMENTS:
                raise self.error(("task", "time_points"), "too many time points: "
                                 f"{per_sample:.3g} state values > "
                                 f"{model.MAX_PROPAGATION_ELEMENTS:.3g}")
            return
        n_p = uncertainty.n_parameters
        factor = uncertainty.collocation.factor

        def elements(order: int) -> int:
            n_b = model.total_degree_basis_size(n_p, order)
            return n_b * model.collocation_size(n_b, factor) * per_sample

        if elements(uncertainty.order) <= model.MAX_PROPAGATION_ELEMENTS:
            return
        n_b = model.total_degree_basis_size(n_p, uncertainty.order)
        # elements() grows with the order: bisect for the highest order that fits.
        low, high = -1, uncertainty.order  # elements(high) is too large
        while high - low > 1:
            middle = (low + high) // 2
            if elements(middle) <= model.MAX_PROPAGATION_ELEMENTS:
                low = middle
            else:
                high = middle
        hint = (f"lower uncertainty.order to {low} or less" if low >= 0
                else "use fewer uncertain parameters, time points or a smaller factor")
        raise self.error(
            ("uncertainty", "order"),
            f"basis too large: n_b = {n_b:.4g} terms x n_cp = "
            f"{model.collocation_size(n_b, factor):.4g} points x {task.time_points} time "
            f"points x {2 * system.n_joints} states = {elements(uncertainty.order):.3g} values "
            f"> {model.MAX_PROPAGATION_ELEMENTS:.3g}; {hint}",
        )


class _Failed(SpecError):
    """Raised by a reader whose errors were already recorded; not itself reported."""

    def __init__(self) -> None:
        super().__init__("(errors recorded)")


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance [m] from ``point`` to the segment a-b (a != b)."""
    direction = b - a
    squared = float(np.dot(direction, direction))
    if squared == 0.0:  # a point (cannot happen for links >= MIN_LINK_LENGTH; kept safe)
        return float(np.linalg.norm(a - point))
    t = float(np.clip(np.dot(point - a, direction) / squared, 0.0, 1.0))
    return float(np.linalg.norm(a + t * direction - point))


def _scipy_distribution(distribution: str, params: dict[str, float]) -> Any:
    """The scipy.stats frozen distribution of a spec distribution."""
    from scipy import stats  # imported here: it costs more than the rest of validation

    if distribution == "uniform":
        return stats.uniform(loc=params["low"], scale=params["high"] - params["low"])
    if distribution == "normal":
        return stats.norm(loc=params["mean"], scale=params["std"])
    if distribution == "beta":
        return stats.beta(params["alpha"], params["beta"], loc=params["low"],
                          scale=params["high"] - params["low"])
    if distribution == "gamma":
        return stats.gamma(params["shape"], loc=params["loc"], scale=params["scale"])
    raise KeyError(distribution)


# -- overrides ------------------------------------------------------------------------------

_DISTRIBUTION_KEYS = {"distribution"} | {n for names in model.DISTRIBUTIONS.values() for n in names}


def apply_overrides(document: YamlDocument, overrides: Sequence[str]) -> None:
    """Apply ``key.path=value`` texts (value parsed as YAML) to the document's raw data, in
    order. Unknown intermediate keys are created (the validation then names them and the
    override); list indices must exist."""
    for text in overrides:
        _apply_override(document, text)


def _apply_override(document: YamlDocument, text: str) -> None:
    source = document.source

    def fail(message: str, path: KeyPath = ()) -> SpecError:
        return SpecError(f"override {text!r}: {message}", key_path=format_path(path),
                         file=source)

    key_text, sep, value_text = text.partition("=")
    key_text = key_text.strip()
    parts = key_text.split(".")
    if not sep or not key_text or any(not part.strip() for part in parts):
        raise fail("expected KEY.PATH=VALUE, e.g. uncertainty.order=3")
    parts = [part.strip() for part in parts]
    try:
        value = load_yaml_value(value_text.strip(), source, tuple(parts))
    except SpecError as error:
        raise fail(f"bad value: {error.message}", tuple(parts)) from None

    node: Any = document.data
    path: KeyPath = ()
    i = 0
    while True:
        if isinstance(node, dict):
            remaining = parts[i:]
            # Keys may contain dots (uncertainty.parameters.links.1.length): prefer the longest
            # existing key, then a new parameter path, then one part.
            for j in range(len(remaining), 0, -1):
                if ".".join(remaining[:j]) in node:
                    break
            else:
                if path == ("uncertainty", "parameters"):
                    split = len(remaining) > 1 and remaining[-1] in _DISTRIBUTION_KEYS
                    j = len(remaining) - 1 if split else len(remaining)
                else:
                    j = 1
            key = ".".join(remaining[:j])
            i += j
            if i == len(parts):
                node[key] = value
                document.origins[(*path, key)] = text
                return
            if key not in node:
                node[key] = {}
                document.origins[(*path, key)] = text
            node, path = node[key], (*path, key)
        elif isinstance(node, list):
            part = parts[i]
            if not (part.isdecimal() and part.isascii()) or int(part) >= len(node):
                valid = f"0..{len(node) - 1}" if node else "none: the list is empty"
                raise fail(f"{format_path(path)} has no item {part!r} (valid indices: {valid})",
                           path)
            index = int(part)
            i += 1
            if i == len(parts):
                node[index] = value
                document.origins[(*path, index)] = text
                return
            node, path = node[index], (*path, index)
        else:
            raise fail(f"{format_path(path) or 'the document'} is {_describe(node)}, not a "
                       "mapping or list", path)


# -- public API -----------------------------------------------------------------------------


def load_problem_text(
    text: str, source: str = "<string>", overrides: Sequence[str] = ()
) -> Problem:
    """The Problem of YAML ``text``; ``source`` names it in messages. SpecError (with
    ``.errors``, every error found) if invalid."""
    document = load_yaml(text, source)
    overrides = tuple(overrides)
    apply_overrides(document, overrides)
    validator = _Validator(document)
    try:
        return validator.problem(overrides)
    except _Failed:
        pass
    except SpecError as error:  # a reader's error that stops the whole document
        validator.errors.append(error)
    validator.raise_errors()
    raise AssertionError("unreachable: raise_errors raised")  # pragma: no cover


def load_problem(path: str | Path, overrides: Sequence[str] = ()) -> Problem:
    """The Problem of the YAML file at ``path`` with ``overrides`` (``key.path=value``)
    applied. SpecError if the file cannot be read or is invalid."""
    source = str(path)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise SpecError("no such file", file=source) from None
    except IsADirectoryError:
        raise SpecError("is a directory, not a problem file", file=source) from None
    except OSError as error:
        raise SpecError(f"cannot read: {error.strerror or error}", file=source) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise SpecError(f"not UTF-8 text (byte {error.start})", file=source,
                        line=line) from None
    return load_problem_text(text, source=source, overrides=overrides)


def problem_to_data(problem: Problem) -> dict[str, Any]:
    """The resolved problem as plain data (the layout of a problem file, defaults filled)."""
    system = problem.system
    task = problem.task
    controls = problem.controls
    environment = problem.environment
    data: dict[str, Any] = {
        "name": problem.name,
        "system": {
            "kind": system.kind,
            "gravity": system.gravity,
            "links": [
                {"length": link.length, "mass": link.mass, "com": link.com,
                 "inertia": link.inertia}
                for link in system.links
            ],
            "payload_mass": system.payload_mass,
            "joint_damping": list(system.joint_damping),
        },
    }
    if problem.uncertainty is not None:
        uncertainty = problem.uncertainty
        data["uncertainty"] = {
            "order": uncertainty.order,
            "collocation": {"factor": uncertainty.collocation.factor,
                            "rule": uncertainty.collocation.rule},
            "parameters": {
                parameter.path: {"distribution": parameter.distribution, **parameter.params}
                for parameter in uncertainty.parameters
            },
            "truncation": {"q_norm": uncertainty.truncation.q_norm,
                           "max_interaction": uncertainty.truncation.max_interaction},
        }
    data["task"] = {
        "duration": task.duration, "q0": list(task.q0), "qd0": list(task.qd0),
        "qf": list(task.qf), "qdf": list(task.qdf), "time_points": task.time_points,
    }
    data["controls"] = {
        "degree": controls.degree,
        "control_points": controls.control_points,
        "torque_limits": [list(pair) for pair in controls.torque_limits],
        "initial": None if controls.initial is None else [list(r) for r in controls.initial],
    }
    wall = environment.wall
    data["environment"] = {
        "wall": None if wall is None else {"point": list(wall.point),
                                           "normal": list(wall.normal)},
        "obstacles": [{"shape": "circle", "center": list(c.center), "radius": c.radius}
                      for c in environment.obstacles],
    }
    data["objective"] = {key: getattr(problem.objective, key) for key in OBJECTIVE_KEYS}
    data["constraints"] = {key: getattr(problem.constraints, key) for key in CONSTRAINTS_KEYS}
    data["solver"] = {key: getattr(problem.solver, key) for key in SOLVER_KEYS}
    data["numerics"] = {key: getattr(problem.numerics, key) for key in NUMERICS_KEYS}
    return data


# libyaml's emitter when PyYAML has it (several times faster); the representer, and so the
# exact float text, is the same Python code in both.
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def dump_problem(problem: Problem) -> str:
    """The resolved problem as YAML text, every default filled in and floats exact (repr), so
    that ``load_problem_text(dump_problem(p)) == p``."""
    header = ["# motionuq resolved problem"]
    if problem.source:
        header.append(f"# source: {problem.source}")
    for override in problem.overrides:
        header.append(f"# override: {override}")
    body = yaml.dump(problem_to_data(problem), Dumper=_DUMPER, sort_keys=False,
                     default_flow_style=None, allow_unicode=True, width=100)
    return "\n".join(header) + "\n" + body
