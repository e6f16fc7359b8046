"""``system``: the arm. For ``kind: planar-serial`` (the default): gravity [m/s^2] along
-y, payload_mass [kg], joint_damping [N m s/rad] per joint, and ``links``: length [m], mass
[kg], com [m] from the proximal joint, inertia [kg m^2] about the centre of mass.

For ``kind: urdf`` (`read_urdf_system`): a robot of example-robot-data (``robot``) or a URDF
file relative to the problem file (``urdf``), the planned ``joints`` (base to tip), the
``locked`` values of other joints [rad or m], the ``end_effector`` (frame, offset [m]),
gravity (3,) [m/s^2], the ``payload`` (mass [kg], com [m], frame, inertia [kg m^2]),
joint_damping [N m s/rad] per planned joint and the ``collision`` spheres (frame, center [m],
radius [m]). This module reads what the file says; what only the robot can tell (names,
limits, the chain, the derived collision spheres) comes from the kind's ``check_system``
and ``derive_system`` in motionuq.models.MODEL_KINDS.
"""

from __future__ import annotations

import math
import types
from pathlib import Path
from typing import Any

import numpy as np

from motionuq import models
from motionuq.errors import SpecError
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
from motionuq.spec.roots import N_JOINTS
from motionuq.spec.schema import (
    DEFAULT_SPATIAL_GRAVITY,
    DEFAULT_SYSTEM_KIND,
    MAX_MAGNITUDE,
    MIN_LINK_LENGTH,
    SYSTEM_KINDS,
    URDF_KIND,
    CollisionSphere,
    EndEffector,
    Link,
    Payload,
    System,
    UrdfSystem,
)
from motionuq.spec.yaml_source import KeyPath

SYSTEM_KEYS = ("kind", "gravity", "links", "payload_mass", "joint_damping")
LINK_KEYS = ("length", "mass", "com", "inertia")
URDF_SYSTEM_KEYS = (
    "kind", "robot", "urdf", "joints", "locked", "end_effector", "gravity", "payload",
    "joint_damping", "collision",
)  # fmt: skip
END_EFFECTOR_KEYS = ("frame", "offset")
PAYLOAD_KEYS = ("mass", "com", "frame", "inertia")
COLLISION_KEYS = ("frame", "center", "radius")
URDF_TORQUE_LIMITS = "urdf"
"""``controls.torque_limits: urdf``: the URDF's effort limits of the planned joints."""
SYMMETRY_TOLERANCE = 1e-9
"""Relative tolerance of the payload inertia's symmetry and positive semi-definiteness."""


def count_links(raw: Any) -> int | None:
    """Number of joints of a raw ``system`` mapping (its links, or a URDF robot's planned
    joints), None when it has no list of them."""
    if isinstance(raw, dict) and raw.get("kind") == URDF_KIND:
        joints = raw.get("joints")
        return len(joints) if isinstance(joints, list) and joints else None
    if isinstance(raw, dict) and isinstance(raw.get("links"), list) and raw["links"]:
        return len(raw["links"])
    return None


def peek_kind(raw: Any) -> str | None:
    """The kind of a raw ``system`` mapping (the default when it names none), None when it
    is not a mapping or names an unknown kind (`read_system` reports it)."""
    if not isinstance(raw, dict):
        return None
    kind = raw.get("kind", DEFAULT_SYSTEM_KIND)
    return kind if isinstance(kind, str) and kind in SYSTEM_KINDS else None


def read_system(r: Reader, path: KeyPath, raw: Any) -> System | UrdfSystem:
    if isinstance(raw, dict) and raw.get("kind") == URDF_KIND:
        return read_urdf_system(r, path, raw)
    if isinstance(raw, dict) and "kind" in raw:
        # An unknown kind decides which keys are valid: report it alone.
        choice(r, (*path, "kind"), raw["kind"], SYSTEM_KINDS)
    raw = mapping(r, path, raw, SYSTEM_KEYS, ("links",), null_is_empty=False)
    kind = r.optional(raw, "kind", "planar-serial", choice, path, SYSTEM_KINDS)
    gravity = r.optional(raw, "gravity", 9.81, number, path, ge=0.0,
                         what="gravity [m/s^2] along -y")
    payload = r.optional(raw, "payload_mass", 0.0, number, path, ge=0.0,
                         what="payload mass [kg]")
    links = r.attempt(read_links, (*path, "links"), raw["links"])
    damping = FAILED
    n = count_links(raw)
    if n is not None:  # the raw count: its errors are dropped if a link is in error
        damping = r.optional(raw, "joint_damping", None, vector, path, n,
                             "one per joint, N m s/rad", follows=N_JOINTS, ge=0.0)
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


# ---------------------------------------------------------------------- kind: urdf


def read_urdf_system(r: Reader, path: KeyPath, raw: dict[str, Any]) -> UrdfSystem:
    """A ``kind: urdf`` system: the file's values, checked against the robot and completed
    from it by the kind's hooks. Also resolves ``controls.torque_limits: urdf``
    (`resolve_torque_limits`)."""
    try:
        return _read_urdf_system(r, path, raw)
    except SpecError:  # Failed (recorded) or a missing key
        resolve_torque_limits(r, None)
        raise


def _read_urdf_system(r: Reader, path: KeyPath, raw: dict[str, Any]) -> UrdfSystem:
    raw = mapping(r, path, raw, URDF_SYSTEM_KEYS, ("joints", "end_effector"),
                  null_is_empty=False)
    source = r.attempt(read_urdf_source, path, raw)
    joints = r.attempt(read_joints, (*path, "joints"), raw["joints"])
    locked = r.optional(raw, "locked", (), read_locked, path)
    end_effector = r.attempt(read_end_effector, (*path, "end_effector"), raw["end_effector"])
    gravity = r.optional(raw, "gravity", DEFAULT_SPATIAL_GRAVITY, vector, path, 3,
                         "x, y, z in m/s^2")
    payload = r.optional(raw, "payload", Payload(), read_payload, path)
    damping = FAILED
    n = count_links(raw)
    if n is not None:
        damping = r.optional(raw, "joint_damping", None, vector, path, n,
                             "one per planned joint, N m s/rad", follows=N_JOINTS, ge=0.0)
    collision = r.optional(raw, "collision", None, read_collision, path)
    if r.failed(source, joints):
        raise Failed
    robot, urdf = source
    kind = models.kind(URDF_KIND)
    # The file's values, before the robot fills in the rest; what is in error is left out
    # (None: not checked), so that the robot still checks the joints, which other keys
    # are read against (motionuq.spec.roots).
    read = types.SimpleNamespace(
        robot=robot, urdf=urdf, joints=joints, locked=None if r.failed(locked) else locked,
        end_effector=None if r.failed(end_effector) else end_effector,
        payload=Payload() if r.failed(payload) else payload,
        collision=() if r.failed(collision) else collision,
    )
    issues = kind.check_system(read) if kind.check_system is not None else []
    for at, message in issues:
        r.note(at, message)
    if issues or r.failed(locked, end_effector, gravity, payload, damping, collision):
        raise Failed
    derived = kind.derive_system(read) if kind.derive_system is not None else {}
    system = UrdfSystem(
        robot=robot,
        urdf=derived.get("urdf", urdf),
        joints=joints,
        locked=tuple((name, float(value)) for name, value in derived.get("locked", locked)),
        end_effector=end_effector,
        gravity=gravity,
        payload=payload,
        joint_damping=damping,
        collision=tuple(
            CollisionSphere(frame=frame, center=tuple(map(float, center)), radius=float(radius))
            for frame, center, radius in derived.get("collision", collision or ())
        ),
        position_limits=tuple(tuple(map(float, pair)) for pair in
                              derived.get("position_limits", ())),
        velocity_limits=tuple(map(float, derived.get("velocity_limits", ()))),
        effort_limits=tuple(map(float, derived.get("effort_limits", ()))),
        link_masses=tuple((name, float(mass)) for name, mass in derived.get("link_masses", ())),
    )
    resolve_torque_limits(r, system)
    return system


def resolve_torque_limits(r: Reader, system: UrdfSystem | None) -> None:
    """Replace ``controls.torque_limits: urdf`` in the raw document by the pairs [-e, e] of
    the planned joints' URDF effort limits e, before the controls are read (they are read
    after the system). ``system`` None: the system is invalid (reported), the limits are
    left unbounded so that the controls report nothing more. An effort limit the URDF lacks
    (none, 0 or inf) is an error at ``controls.torque_limits``."""
    controls = r.doc.data.get("controls")
    if not isinstance(controls, dict) or controls.get("torque_limits") != URDF_TORQUE_LIMITS:
        return
    at = ("controls", "torque_limits")
    unbounded = [-math.inf, math.inf]
    if system is None:
        controls["torque_limits"] = unbounded
        return
    missing = [name for name, effort in zip(system.joints, system.effort_limits, strict=True)
               if not 0.0 < effort < math.inf]
    if missing:
        r.note(at, f"urdf: the URDF gives no effort limit for {', '.join(missing)}; give "
                   "the limits as pairs [low, high]")
        controls["torque_limits"] = unbounded
        return
    controls["torque_limits"] = [[-effort, effort] for effort in system.effort_limits]


def _string(r: Reader, path: KeyPath, raw: Any, what: str) -> str:
    if not isinstance(raw, str) or not raw.strip():
        raise r.error(path, f"expected {what}, found {describe(raw)}")
    return raw


def read_urdf_source(r: Reader, path: KeyPath, raw: dict[str, Any]) -> tuple[str | None, str]:
    """(robot name or None, the URDF's absolute path; "" for a named robot, whose file the
    kind resolves): exactly one of ``robot`` and ``urdf``."""
    if "robot" in raw and "urdf" in raw:
        raise r.error((*path, "urdf"), "give either robot (a robot of example-robot-data) "
                                       "or urdf (a URDF file), not both")
    if "robot" in raw:
        return _string(r, (*path, "robot"), raw["robot"],
                       "a robot name of example-robot-data (panda, ur5, ...)"), ""
    if "urdf" not in raw:
        raise r.error(path, "give robot (a robot of example-robot-data, e.g. robot: panda) "
                            "or urdf (a URDF file, relative to the problem file)")
    text = _string(r, (*path, "urdf"), raw["urdf"], "a URDF file name")
    source = r.doc.source
    base = Path.cwd() if source.startswith("<") else Path(source).parent
    return None, str((base / Path(text).expanduser()).resolve())


def read_joints(r: Reader, path: KeyPath, raw: Any) -> tuple[str, ...]:
    if not isinstance(raw, list) or not raw:
        raise r.error(path, "expected a non-empty list of joint names of the URDF (the "
                            f"planned joints, base to tip), found {describe(raw)}")
    names = [r.attempt(_string, (*path, i), name, "a joint name")
             for i, name in enumerate(raw)]
    if r.failed(*names):
        raise Failed
    twice = False
    for i, name in enumerate(names):
        if name in names[:i]:
            r.note((*path, i), f"joint {name!r} is listed twice (also at "
                               f"{'.'.join(map(str, path))}.{names.index(name)})")
            twice = True
    if twice:  # not a list of joints to check against the robot (nor out of its chain)
        raise Failed
    return tuple(names)


def read_locked(r: Reader, path: KeyPath, raw: Any) -> tuple[tuple[str, float], ...]:
    if raw is None:
        return ()
    if not isinstance(raw, dict):
        raise r.error(path, "expected a mapping of joint names to their fixed values (rad "
                            f"or m), found {describe(raw)}")
    values = {name: r.attempt(number, (*path, name), value) for name, value in raw.items()}
    if r.failed(*values.values()):
        raise Failed
    return tuple(values.items())


def read_end_effector(r: Reader, path: KeyPath, raw: Any) -> EndEffector:
    raw = mapping(r, path, raw, END_EFFECTOR_KEYS, ("frame",), null_is_empty=False)
    frame = r.attempt(_string, (*path, "frame"), raw["frame"], "a frame name of the URDF")
    offset = r.optional(raw, "offset", (0.0, 0.0, 0.0), vector, path, 3,
                        "x, y, z in m, in the frame")
    if r.failed(frame, offset):
        raise Failed
    return EndEffector(frame=frame, offset=offset)


def read_payload(r: Reader, path: KeyPath, raw: Any) -> Payload:
    if raw is None:
        return Payload()
    raw = mapping(r, path, raw, PAYLOAD_KEYS, ("mass",), null_is_empty=False)
    mass = r.attempt(number, (*path, "mass"), raw["mass"], ge=0.0, what="payload mass [kg]")
    com = r.optional(raw, "com", (0.0, 0.0, 0.0), vector, path, 3,
                     "x, y, z in m, in the payload's frame")
    frame = r.optional(raw, "frame", None, _string, path, "a frame name of the URDF")
    inertia = r.optional(raw, "inertia", None, read_inertia, path)
    if r.failed(mass, com, frame, inertia):
        raise Failed
    return Payload(mass=mass, com=com, frame=frame, inertia=inertia)


def read_inertia(r: Reader, path: KeyPath, raw: Any) -> tuple[tuple[float, ...], ...] | None:
    """A symmetric positive semi-definite 3 x 3 inertia [kg m^2], or null."""
    if raw is None:
        return None
    if not isinstance(raw, list) or len(raw) != 3:
        raise r.error(path, "expected 3 rows of 3 values (the payload's inertia about its "
                            f"centre of mass, kg m^2), found {describe(raw)}")
    rows = [r.attempt(vector, (*path, i), row, 3, "one row of the inertia, kg m^2")
            for i, row in enumerate(raw)]
    if r.failed(*rows):
        raise Failed
    matrix = np.array(rows, dtype=float)
    scale = max(1.0, float(np.max(np.abs(matrix))))
    if np.max(np.abs(matrix - matrix.T)) > SYMMETRY_TOLERANCE * scale:
        raise r.error(path, "the inertia must be symmetric")
    smallest = float(np.min(np.linalg.eigvalsh(matrix)))
    if smallest < -SYMMETRY_TOLERANCE * scale:
        raise r.error(path, f"the inertia must be positive semi-definite (smallest "
                            f"eigenvalue {fmt(smallest)} kg m^2)")
    return tuple(rows)


def read_collision(r: Reader, path: KeyPath, raw: Any) -> tuple[CollisionSphere, ...] | None:
    """The collision spheres; null (as when the key is left out): derive them from the
    URDF's collision geometry."""
    if raw is None:
        return None
    if not isinstance(raw, list):
        raise r.error(path, "expected a list of spheres ({frame: ..., center: [x, y, z], "
                            f"radius: ...}}), found {describe(raw)}")
    spheres = [r.attempt(read_sphere, (*path, i), item) for i, item in enumerate(raw)]
    if r.failed(*spheres):
        raise Failed
    return tuple(spheres)


def read_sphere(r: Reader, path: KeyPath, raw: Any) -> CollisionSphere:
    raw = mapping(r, path, raw, COLLISION_KEYS, COLLISION_KEYS, null_is_empty=False)
    frame = r.attempt(_string, (*path, "frame"), raw["frame"], "a frame name of the URDF")
    center = r.attempt(vector, (*path, "center"), raw["center"], 3,
                       "x, y, z in m, in the frame")
    radius = r.attempt(number, (*path, "radius"), raw["radius"], gt=0.0, what="radius [m]")
    if r.failed(frame, center, radius):
        raise Failed
    return CollisionSphere(frame=frame, center=center, radius=radius)
