"""``system``: the arm. kind, gravity [m/s^2] along -y, payload_mass [kg],
joint_damping [N m s/rad] per joint, and ``links``: length [m], mass [kg], com [m] from the
proximal joint, inertia [kg m^2] about the centre of mass."""

from __future__ import annotations

from typing import Any

from motionuq.spec.readers import (
    FAILED,
    Failed,
    Reader,
    choice,
    describe,
    fmt,
    mapping,
    number,
    vector,
)
from motionuq.spec.schema import MAX_MAGNITUDE, MIN_LINK_LENGTH, SYSTEM_KINDS, Link, System
from motionuq.spec.yaml_source import KeyPath

SYSTEM_KEYS = ("kind", "gravity", "links", "payload_mass", "joint_damping")
LINK_KEYS = ("length", "mass", "com", "inertia")


def count_links(raw: Any) -> int | None:
    """Number of links of a raw ``system`` mapping, None when it has no list of them."""
    if isinstance(raw, dict) and isinstance(raw.get("links"), list) and raw["links"]:
        return len(raw["links"])
    return None


def read_system(r: Reader, path: KeyPath, raw: Any) -> System:
    raw = mapping(r, path, raw, SYSTEM_KEYS, ("links",), null_is_empty=False)
    kind = r.optional(raw, "kind", "planar-serial", choice, path, SYSTEM_KINDS)
    gravity = r.optional(raw, "gravity", 9.81, number, path, ge=0.0,
                         what="gravity [m/s^2] along -y")
    payload = r.optional(raw, "payload_mass", 0.0, number, path, ge=0.0,
                         what="payload mass [kg]")
    links = r.attempt(read_links, (*path, "links"), raw["links"])
    damping = FAILED
    if not r.failed(links):
        damping = r.optional(raw, "joint_damping", None, vector, path, len(links),
                             "one per joint, N m s/rad", ge=0.0)
    elif "joint_damping" in raw:
        n = count_links(raw)
        if n is not None:
            r.optional(raw, "joint_damping", None, vector, path, n,
                       "one per joint, N m s/rad", ge=0.0)
    if r.failed(kind, gravity, payload, links, damping):
        raise Failed
    return System(kind=kind, gravity=gravity, links=links, payload_mass=payload,
                  joint_damping=damping)


def read_links(r: Reader, path: KeyPath, raw: Any) -> tuple[Link, ...]:
    if not isinstance(raw, list) or not raw:
        raise r.error(path, "expected a non-empty list of links "
                            f"({{length: ..., mass: ...}}), found {describe(raw)}")
    links = [r.attempt(read_link, (*path, i), item) for i, item in enumerate(raw)]
    if r.failed(*links):
        raise Failed
    return tuple(links)


def read_link(r: Reader, path: KeyPath, raw: Any) -> Link:
    raw = mapping(r, path, raw, LINK_KEYS, ("length", "mass"), null_is_empty=False)
    length = r.attempt(number, (*path, "length"), raw["length"], ge=MIN_LINK_LENGTH,
                       what="link length [m]")
    mass = r.attempt(number, (*path, "mass"), raw["mass"], gt=0.0, what="link mass [kg]")
    com = r.optional(raw, "com", None, number, path, ge=0.0,
                     what="centre of mass [m] from the proximal joint")
    inertia = r.optional(raw, "inertia", None, number, path, gt=0.0,
                         what="inertia about the centre of mass [kg m^2]")
    if r.failed(length, mass, com, inertia):
        raise Failed
    if inertia is None and mass * length**2 / 12.0 > MAX_MAGNITUDE:
        raise r.error((*path, "mass"), f"the derived inertia m l^2 / 12 = "
                      f"{fmt(mass * length**2 / 12.0)} kg m^2 would exceed "
                      f"{MAX_MAGNITUDE:g}; give a smaller mass or length")
    if com is not None and com > length:
        raise r.error((*path, "com"), f"must be <= the link length {fmt(length)} m "
                                       f"(centre of mass on the link), found {fmt(com)}")
    return Link(length=length, mass=mass, com=com, inertia=inertia)
