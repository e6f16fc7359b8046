"""``environment``: an optional ``wall`` (point [m], normal pointing into the allowed side,
normalised on load) and ``obstacles`` (circles: center [m], radius [m])."""

from __future__ import annotations

import math
from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, describe, mapping, number, vector
from motionuq.spec.schema import OBSTACLE_SHAPES, Circle, Environment, Wall
from motionuq.spec.yaml_source import KeyPath

ENVIRONMENT_KEYS = ("wall", "obstacles")
WALL_KEYS = ("point", "normal")
CIRCLE_KEYS = ("shape", "center", "radius")

MIN_NORMAL_NORM = 1e-12
"""Smallest accepted length of a wall normal before normalising."""
UNIT_NORMAL_TOLERANCE = 1e-15
"""A wall normal whose length is within this of 1 is taken as given (not re-normalised)."""


def read_environment(r: Reader, path: KeyPath, raw: Any) -> Environment:
    raw = mapping(r, path, raw, ENVIRONMENT_KEYS)
    wall = r.optional(raw, "wall", None, read_wall, path)
    obstacles = r.optional(raw, "obstacles", (), read_obstacles, path)
    if r.failed(wall, obstacles):
        raise Failed
    return Environment(wall=wall, obstacles=obstacles)


def read_wall(r: Reader, path: KeyPath, raw: Any) -> Wall | None:
    if raw is None:
        return None
    raw = mapping(r, path, raw, WALL_KEYS, WALL_KEYS, null_is_empty=False)
    point = r.attempt(vector, (*path, "point"), raw["point"], 2, "x, y in m")
    normal = r.attempt(vector, (*path, "normal"), raw["normal"], 2,
                       "direction pointing into the allowed side")
    if r.failed(point, normal):
        raise Failed
    norm = math.hypot(*normal)
    if not norm > MIN_NORMAL_NORM:
        raise r.error((*path, "normal"), "the normal must not be zero")
    # A normal already of unit length is kept bit for bit, so that normalising is
    # idempotent and a dumped problem loads back equal.
    if abs(norm - 1.0) <= UNIT_NORMAL_TOLERANCE:
        return Wall(point=point, normal=normal)
    unit = (normal[0] / norm, normal[1] / norm)
    return Wall(point=point, normal=unit)


def read_obstacles(r: Reader, path: KeyPath, raw: Any) -> tuple[Circle, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise r.error(path, f"expected a list of obstacles, found {describe(raw)}")
    circles = [r.attempt(read_obstacle, (*path, i), item) for i, item in enumerate(raw)]
    if r.failed(*circles):
        raise Failed
    return tuple(circles)


def read_obstacle(r: Reader, path: KeyPath, raw: Any) -> Circle:
    raw = mapping(r, path, raw, CIRCLE_KEYS, ("shape",), null_is_empty=False)
    choice(r, (*path, "shape"), raw["shape"], OBSTACLE_SHAPES)
    missing = [key for key in ("center", "radius") if key not in raw]
    if missing:
        also = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise r.error((*path, missing[0]), f"required key of a circle is missing{also}")
    center = r.attempt(vector, (*path, "center"), raw["center"], 2, "x, y in m")
    radius = r.attempt(number, (*path, "radius"), raw["radius"], gt=0.0, what="radius [m]")
    if r.failed(center, radius):
        raise Failed
    return Circle(center=center, radius=radius)
