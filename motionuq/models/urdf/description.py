"""What a URDF says about a robot: its joints, frames and links, and a sphere cover of its
collision geometry. Read with Pinocchio (``pin``); robots of ``example-robot-data`` by name.

``robot_urdf(name)`` is the URDF of a robot of example-robot-data (``panda``, ``ur5``, ...;
``ROBOTS``). ``describe(path)`` reads a URDF into a `RobotDescription` (cached per file and
modification time): every joint with its type, parent joint and limits, every frame name and
every link with its mass. ``sphere_cover(path)`` covers the URDF's collision geometry by
spheres fixed to frames.

Units: lengths [m], masses [kg], angles [rad], joint velocities [rad/s or m/s], efforts
[N m or N]. Pinocchio merges the links joined by fixed joints into one body, so the mass of
each link is read from its own ``<inertial>`` element instead.

The sphere cover (``sphere_cover``). Every collision element of the URDF becomes a few
spheres in the coordinates of its link's frame (the body frame Pinocchio names after the
link); each element is covered entirely (every point of it lies in one of its spheres),
which makes the cover conservative, never tight:

- a sphere is itself;
- a box is cut along its longest edge into k = ceil(longest / second longest half edge)
  equal slices (at most MAX_SPHERES_PER_ELEMENT), each covered by the sphere through its
  corners;
- a cylinder (or a cone, as the cylinder around it) of radius rho and half length h is cut
  along its axis into k = ceil(h / rho) slices (capped the same way), each covered by the
  sphere through its rim, radius sqrt(rho^2 + (h/k)^2); a capsule gets the same spheres
  plus one of radius rho at each end of its axis;
- a mesh (or any other shape) is replaced by the bounding box of its vertices in the link
  frame's axes (of its local bounding box's corners for a shape without vertices), covered
  as a box.
"""

from __future__ import annotations

import functools
import importlib.metadata
import math
import sys
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROBOTS: dict[str, str] = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "iiwa": "iiwa_description/urdf/iiwa14.urdf",
    "gen3": "kinova_description/urdf/gen3.urdf",
}
"""Robot name -> its URDF under example-robot-data's ``robots/`` folder. Only those whose file
is installed are offered (``robot_names``). ``kinova`` is the Jaco 2 (j2s6s200): its joints
1, 4 and 6 are continuous, so they can only be locked, not planned."""

MAX_SPHERES_PER_ELEMENT = 6
"""Most spheres covering one collision element (a long thin element gets fewer, larger
spheres rather than more)."""

JOINT_TYPES = {
    "RX": "revolute", "RY": "revolute", "RZ": "revolute", "RevoluteUnaligned": "revolute",
    "RUBX": "continuous", "RUBY": "continuous", "RUBZ": "continuous",
    "RevoluteUnboundedUnaligned": "continuous",
    "PX": "prismatic", "PY": "prismatic", "PZ": "prismatic", "PrismaticUnaligned": "prismatic",
    "HX": "helical", "HY": "helical", "HZ": "helical", "HelicalUnaligned": "helical",
    "FreeFlyer": "floating", "Planar": "planar", "Spherical": "spherical",
    "SphericalZYX": "spherical", "Translation": "translation", "Universal": "universal",
}  # fmt: skip
"""Pinocchio joint model (``JointModel*``) -> URDF-style joint type; others read "other"."""


@dataclass(frozen=True)
class JointInfo:
    """One joint of a URDF.

    type: ``revolute``, ``continuous``, ``prismatic``, ``fixed`` (or ``floating``,
    ``planar``, ``spherical``, ``helical``, ...); parent: the nearest non-fixed joint up the
    tree (None at the base); lower, upper: position limits [rad or m] (-inf, inf for a
    continuous joint); velocity [rad/s or m/s] and effort [N m or N] limits (inf when the
    URDF gives none); nq: configuration size (1 for revolute and prismatic, 2 for
    continuous, 0 for fixed); index: Pinocchio's joint id (None for a fixed joint).
    """

    name: str
    type: str
    parent: str | None
    lower: float
    upper: float
    velocity: float
    effort: float
    nq: int
    index: int | None


@dataclass(frozen=True)
class LinkInfo:
    """One link: its mass [kg] (0 without ``<inertial>``) and the non-fixed joint that moves
    it (None for the links fixed to the base)."""

    name: str
    mass: float
    joint: str | None


@dataclass(frozen=True)
class RobotDescription:
    """A URDF read by Pinocchio: joints (the non-fixed ones in Pinocchio's order, base to
    tip along each branch, then the fixed ones), frame names and links."""

    path: Path
    name: str
    joints: tuple[JointInfo, ...]
    frames: tuple[str, ...]
    links: tuple[LinkInfo, ...]

    def joint(self, name: str) -> JointInfo | None:
        """The joint called ``name``, None if the URDF has none."""
        return next((joint for joint in self.joints if joint.name == name), None)

    @property
    def moving_joints(self) -> tuple[JointInfo, ...]:
        """The non-fixed joints, in Pinocchio's order."""
        return tuple(joint for joint in self.joints if joint.type != "fixed")

    def ancestors(self, name: str) -> tuple[str, ...]:
        """The non-fixed joints from ``name``'s parent up to the base, nearest first."""
        chain: list[str] = []
        joint = self.joint(name)
        while joint is not None and joint.parent is not None:
            chain.append(joint.parent)
            joint = self.joint(joint.parent)
        return tuple(chain)

    def moved_by(self, joints: tuple[str, ...] | list[str]) -> set[str]:
        """Names of the non-fixed joints that any of ``joints`` moves: the joints themselves
        and every joint below them in the tree."""
        planned = set(joints)
        return {
            joint.name
            for joint in self.moving_joints
            if joint.name in planned or planned & set(self.ancestors(joint.name))
        }


def data_dir() -> Path:
    """example-robot-data's folder (``.../share/example-robot-data``, holding ``robots/``):
    the package has no Python module in version 6, only files under cmeel's prefix.
    ValueError when it is not installed."""
    try:
        located = importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data"
        )
        folder = Path(str(located))
        if folder.is_dir():
            return folder
    except importlib.metadata.PackageNotFoundError:
        pass
    for entry in sys.path:
        folder = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data"
        if folder.is_dir():
            return folder
    raise ValueError(
        "example-robot-data is not installed (pip install example-robot-data); give the "
        "robot's file as system.urdf instead"
    )


def robot_names() -> tuple[str, ...]:
    """The names of ROBOTS whose URDF is installed (empty without example-robot-data)."""
    try:
        robots = data_dir() / "robots"
    except ValueError:
        return ()
    return tuple(name for name, relative in ROBOTS.items() if (robots / relative).is_file())


def robot_urdf(name: str) -> Path:
    """The URDF of a robot of example-robot-data (``panda`` ->
    ``.../robots/panda_description/urdf/panda.urdf``). ValueError listing the valid names."""
    names = robot_names()
    if name not in names:
        valid = ", ".join(names) if names else "none: example-robot-data is not installed"
        raise ValueError(f"no robot {name!r} in example-robot-data; valid: {valid}")
    return data_dir() / "robots" / ROBOTS[name]


def _pinocchio() -> Any:
    try:
        import pinocchio
    except ImportError:  # pragma: no cover - pin is installed with motionuq's urdf kind
        raise ValueError("system.kind: urdf needs Pinocchio (pip install pin)") from None
    return pinocchio


def _file(path: str | Path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no such URDF file: {path}")
    return path


def describe(path: str | Path) -> RobotDescription:
    """The joints, frames and links of the URDF at ``path`` (fixed base). ValueError if the
    file does not exist or is not a URDF Pinocchio can read."""
    path = _file(path)
    return _describe(str(path.resolve()), path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _describe(path: str, mtime_ns: int) -> RobotDescription:
    pin = _pinocchio()
    model = _model(path, mtime_ns)
    joints = []
    for index in range(1, model.njoints):
        joint = model.joints[index]
        kind = JOINT_TYPES.get(joint.shortname().removeprefix("JointModel"), "other")
        parent = model.parents[index]
        if kind == "continuous":
            lower, upper = -math.inf, math.inf
        elif joint.nq == 1:
            lower = float(model.lowerPositionLimit[joint.idx_q])
            upper = float(model.upperPositionLimit[joint.idx_q])
        else:
            lower, upper = -math.inf, math.inf
        velocity = float(model.velocityLimit[joint.idx_v]) if joint.nv == 1 else math.inf
        effort = float(model.effortLimit[joint.idx_v]) if joint.nv == 1 else math.inf
        joints.append(
            JointInfo(
                name=model.names[index], type=kind,
                parent=model.names[parent] if parent > 0 else None,
                lower=lower, upper=upper, velocity=velocity, effort=effort,
                nq=joint.nq, index=index,
            )
        )  # fmt: skip
    for frame in model.frames:
        if frame.type == pin.FrameType.FIXED_JOINT and frame.name != "universe":
            parent = frame.parentJoint
            joints.append(
                JointInfo(
                    name=frame.name, type="fixed",
                    parent=model.names[parent] if parent > 0 else None,
                    lower=0.0, upper=0.0, velocity=0.0, effort=0.0, nq=0, index=None,
                )
            )  # fmt: skip
    masses = _link_masses(Path(path))
    links = tuple(
        LinkInfo(
            name=frame.name,
            mass=masses.get(frame.name, 0.0),
            joint=model.names[frame.parentJoint] if frame.parentJoint > 0 else None,
        )
        for frame in model.frames
        if frame.type == pin.FrameType.BODY
    )
    return RobotDescription(
        path=Path(path),
        name=model.name,
        joints=tuple(joints),
        frames=tuple(frame.name for frame in model.frames),
        links=links,
    )


@functools.lru_cache(maxsize=16)
def _model(path: str, mtime_ns: int) -> Any:
    """Pinocchio's model of the URDF (fixed base); cached like `describe`."""
    pin = _pinocchio()
    try:
        return pin.buildModelFromUrdf(path)
    except (ValueError, RuntimeError) as error:
        raise ValueError(f"not a URDF Pinocchio can read: {path} ({error})") from None


def pinocchio_model(path: str | Path) -> Any:
    """Pinocchio's model (``pin.Model``, fixed base) of the URDF at ``path``, cached per file
    and modification time; do not modify it. ValueError as for `describe`."""
    path = _file(path)
    return _model(str(path.resolve()), path.stat().st_mtime_ns)


def _link_masses(path: Path) -> dict[str, float]:
    """Link name -> the mass [kg] of its ``<inertial>`` (links without one are left out)."""
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError) as error:
        raise ValueError(f"not a URDF Pinocchio can read: {path} ({error})") from None
    masses = {}
    for link in root.iter("link"):
        mass = link.find("inertial/mass")
        if mass is not None and link.get("name"):
            try:
                masses[link.get("name", "")] = float(mass.get("value", "0"))
            except ValueError:
                raise ValueError(
                    f"{path}: link {link.get('name')!r} has a mass that is not a number"
                ) from None
    return masses


CoverSphere = tuple[str, tuple[float, float, float], float]
"""(frame name, centre (3,) [m] in the frame's coordinates, radius [m])."""


def sphere_cover(path: str | Path) -> tuple[CoverSphere, ...]:
    """Spheres covering the URDF's collision geometry (see the module docstring), in the
    order of its collision elements. The meshes are looked up in example-robot-data (for
    ``package://example-robot-data/...``) and beside the URDF. ValueError if the URDF or a
    mesh cannot be loaded."""
    path = _file(path)
    return _sphere_cover(str(path.resolve()), path.stat().st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _sphere_cover(path: str, mtime_ns: int) -> tuple[CoverSphere, ...]:
    pin = _pinocchio()
    model = _model(path, mtime_ns)
    package_dirs = [str(Path(path).parent), str(Path(path).parent.parent)]
    try:
        package_dirs.insert(0, str(data_dir().parent))
    except ValueError:
        pass
    try:
        geometry = pin.buildGeomFromUrdf(
            model, path, pin.GeometryType.COLLISION, package_dirs=package_dirs
        )
    except (ValueError, RuntimeError) as error:
        raise ValueError(
            f"cannot load the collision geometry (meshes) of {path}: "
            f"{str(error).strip().rstrip('.')}; give the "
            "collision spheres explicitly (system.collision)"
        ) from None
    spheres: list[CoverSphere] = []
    for element in geometry.geometryObjects:
        frame = model.frames[element.parentFrame]
        # The element's placement is relative to its joint; the frame's too.
        to_frame = frame.placement.inverse() * element.placement
        rotation = np.asarray(to_frame.rotation)
        translation = np.asarray(to_frame.translation)
        for center, radius in _cover(element.geometry, rotation, translation):
            spheres.append(
                (frame.name, (float(center[0]), float(center[1]), float(center[2])), radius)
            )
    return tuple(spheres)


def _cover(shape: Any, rotation: NDArray, translation: NDArray) -> list[tuple[NDArray, float]]:
    """Spheres (centre in the frame, radius) covering one coal shape whose own coordinates
    map to the frame's by x -> rotation @ x + translation."""
    kind = type(shape).__name__
    if kind == "Sphere":
        return [(translation, float(shape.radius))]
    if kind == "Box":
        half = np.asarray(shape.halfSide, dtype=float)
        return _box_cover(translation, half, rotation)
    if kind in ("Cylinder", "Cone", "Capsule"):
        rho, h = float(shape.radius), float(shape.halfLength)
        axis = rotation[:, 2]
        k = _slices(h, rho)
        radius = math.sqrt(rho**2 + (h / k) ** 2)
        spheres = [(translation + axis * (-h + (2 * i + 1) * h / k), radius) for i in range(k)]
        if kind == "Capsule":
            spheres += [(translation - axis * h, rho), (translation + axis * h, rho)]
        return spheres
    if hasattr(shape, "vertices") and getattr(shape, "num_vertices", 0) > 0:
        points = np.asarray(shape.vertices(), dtype=float)
    else:
        shape.computeLocalAABB()
        low = np.asarray(shape.aabb_local.min_, dtype=float)
        high = np.asarray(shape.aabb_local.max_, dtype=float)
        points = np.array([[(low, high)[(c >> a) & 1][a] for a in range(3)] for c in range(8)])
    points = points @ rotation.T + translation  # in the frame's coordinates
    low, high = points.min(axis=0), points.max(axis=0)
    return _box_cover((low + high) / 2.0, (high - low) / 2.0, np.eye(3))


def _slices(long_half: float, short_half: float) -> int:
    """k = ceil(long / short), between 1 and MAX_SPHERES_PER_ELEMENT."""
    if short_half <= 0.0:
        return MAX_SPHERES_PER_ELEMENT if long_half > 0.0 else 1
    return max(1, min(MAX_SPHERES_PER_ELEMENT, math.ceil(long_half / short_half - 1e-9)))


def _box_cover(center: NDArray, half: NDArray, axes: NDArray) -> list[tuple[NDArray, float]]:
    """Spheres covering the box of half edges ``half`` (3,) along the columns of ``axes``
    (3, 3) around ``center`` (3,): slices along its longest edge."""
    order = np.argsort(half)[::-1]
    longest, second, third = (float(half[i]) for i in order)
    k = _slices(longest, second)
    radius = math.sqrt((longest / k) ** 2 + second**2 + third**2)
    axis = axes[:, order[0]]
    return [(center + axis * (-longest + (2 * i + 1) * longest / k), radius) for i in range(k)]
