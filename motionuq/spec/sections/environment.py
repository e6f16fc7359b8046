"""``environment``: what the arm must avoid. A planar problem: an optional ``wall`` (point
[m], normal pointing into the allowed side, normalised on load) and ``obstacles`` (circles:
center [m], radius [m]). A spatial problem (``system.kind: urdf``, z up): ``half_spaces``
(point (3,) [m], normal (3,) into the allowed side, normalised on load) and ``obstacles``
(spheres: center (3,) [m], radius [m]; boxes: center (3,) [m], size (3,) edge lengths [m],
optional rpy (3,) [rad]). A shape or key of the other dimension is an error naming it."""

from __future__ import annotations

import math
from typing import Any

from motionuq.spec.readers import Failed, Reader, choice, describe, mapping, number, vector
from motionuq.spec.schema import (
    OBSTACLE_SHAPES,
    SPATIAL_OBSTACLE_SHAPES,
    URDF_KIND,
    Box,
    Circle,
    Environment,
    HalfSpace,
    Sphere,
    Wall,
)
from motionuq.spec.yaml_source import KeyPath

ENVIRONMENT_KEYS = ("wall", "obstacles")
WALL_KEYS = ("point", "normal")
CIRCLE_KEYS = ("shape", "center", "radius")
SPATIAL_ENVIRONMENT_KEYS = ("half_spaces", "obstacles")
HALF_SPACE_KEYS = ("point", "normal")
SPHERE_KEYS = ("shape", "center", "radius")
BOX_KEYS = ("shape", "center", "size", "rpy")

MIN_NORMAL_NORM = 1e-12
"""Smallest accepted length of a wall normal before normalising."""
UNIT_NORMAL_TOLERANCE = 1e-15
"""A wall normal whose length is within this of 1 is taken as given (not re-normalised)."""


def read_environment(r: Reader, path: KeyPath, raw: Any, kind: str | None) -> Environment:
    """``kind``: the system's kind (``urdf``: a 3-D problem); None when it is in error (and
    reported): which keys and shapes are valid is then unknown, nothing is read."""
    if kind is None and raw is not None:
        raise Failed
    if kind == URDF_KIND:
        return read_spatial_environment(r, path, raw)
    if isinstance(raw, dict) and "half_spaces" in raw:
        r.note((*path, "half_spaces"), "half_spaces bound a 3-D robot (system.kind: urdf); a "
                                       "planar-serial problem takes a wall: {point: [x, y], "
                                       "normal: [nx, ny]}")
        raw = {key: value for key, value in raw.items() if key != "half_spaces"}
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
    if isinstance(raw, dict) and raw.get("shape") in SPATIAL_OBSTACLE_SHAPES:
        raise r.error((*path, "shape"), f"a {raw['shape']} is an obstacle of a 3-D robot "
                                        "(system.kind: urdf); a planar-serial problem takes: "
                                        f"{', '.join(OBSTACLE_SHAPES)}")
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


# ---------------------------------------------------------------- spatial (kind: urdf)


def read_spatial_environment(r: Reader, path: KeyPath, raw: Any) -> Environment:
    if isinstance(raw, dict) and "wall" in raw:
        r.note((*path, "wall"), "wall is the half-plane of a planar arm; a 3-D robot (system."
                                "kind: urdf) takes half_spaces: [{point: [x, y, z], normal: "
                                "[nx, ny, nz]}]")
        raw = {key: value for key, value in raw.items() if key != "wall"}
    raw = mapping(r, path, raw, SPATIAL_ENVIRONMENT_KEYS)
    half_spaces = r.optional(raw, "half_spaces", (), read_half_spaces, path)
    obstacles = r.optional(raw, "obstacles", (), read_spatial_obstacles, path)
    if r.failed(half_spaces, obstacles):
        raise Failed
    return Environment(half_spaces=half_spaces, obstacles=obstacles)


def read_half_spaces(r: Reader, path: KeyPath, raw: Any) -> tuple[HalfSpace, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise r.error(path, "expected a list of half-spaces ({point: [x, y, z], normal: "
                            f"[nx, ny, nz]}}), found {describe(raw)}")
    items = [r.attempt(read_half_space, (*path, i), item) for i, item in enumerate(raw)]
    if r.failed(*items):
        raise Failed
    return tuple(items)


def read_half_space(r: Reader, path: KeyPath, raw: Any) -> HalfSpace:
    raw = mapping(r, path, raw, HALF_SPACE_KEYS, HALF_SPACE_KEYS, null_is_empty=False)
    point = r.attempt(vector, (*path, "point"), raw["point"], 3, "x, y, z in m")
    normal = r.attempt(vector, (*path, "normal"), raw["normal"], 3,
                       "direction pointing into the allowed side")
    if r.failed(point, normal):
        raise Failed
    norm = math.sqrt(sum(component**2 for component in normal))
    if not norm > MIN_NORMAL_NORM:
        raise r.error((*path, "normal"), "the normal must not be zero")
    if abs(norm - 1.0) <= UNIT_NORMAL_TOLERANCE:  # kept bit for bit, as for the wall
        return HalfSpace(point=point, normal=normal)
    return HalfSpace(point=point, normal=tuple(component / norm for component in normal))


def read_spatial_obstacles(r: Reader, path: KeyPath, raw: Any) -> tuple[Sphere | Box, ...]:
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise r.error(path, f"expected a list of obstacles, found {describe(raw)}")
    items = [r.attempt(read_spatial_obstacle, (*path, i), item) for i, item in enumerate(raw)]
    if r.failed(*items):
        raise Failed
    return tuple(items)


def read_spatial_obstacle(r: Reader, path: KeyPath, raw: Any) -> Sphere | Box:
    if not isinstance(raw, dict) or "shape" not in raw:
        mapping(r, path, raw, BOX_KEYS, ("shape",), null_is_empty=False)  # raises
    if raw["shape"] in OBSTACLE_SHAPES:
        raise r.error((*path, "shape"), f"a {raw['shape']} is an obstacle of a planar arm; a "
                                        "3-D robot (system.kind: urdf) takes: "
                                        f"{', '.join(SPATIAL_OBSTACLE_SHAPES)}")
    shape = choice(r, (*path, "shape"), raw["shape"], SPATIAL_OBSTACLE_SHAPES)
    keys = SPHERE_KEYS if shape == "sphere" else BOX_KEYS
    required = ("center", "radius") if shape == "sphere" else ("center", "size")
    mapping(r, path, raw, keys, ("shape",), null_is_empty=False)
    missing = [key for key in required if key not in raw]
    if missing:
        also = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise r.error((*path, missing[0]), f"required key of a {shape} is missing{also}")
    center = r.attempt(vector, (*path, "center"), raw["center"], 3, "x, y, z in m")
    if shape == "sphere":
        radius = r.attempt(number, (*path, "radius"), raw["radius"], gt=0.0,
                           what="radius [m]")
        if r.failed(center, radius):
            raise Failed
        return Sphere(center=center, radius=radius)
    size = r.attempt(vector, (*path, "size"), raw["size"], 3,
                     "edge lengths along x, y, z in m", gt=0.0)
    rpy = r.optional(raw, "rpy", (0.0, 0.0, 0.0), vector, path, 3,
                     "roll, pitch, yaw in rad")
    if r.failed(center, size, rpy):
        raise Failed
    return Box(center=center, size=size, rpy=rpy)
