"""The problem file's checks of a URDF robot, and its uncertain parameter paths.

The spec reads a ``system`` section of ``kind: urdf`` into its record and hands it here (by
attribute: robot, urdf, joints, locked, end_effector, payload, collision) through the kind's
row of `motionuq.models.MODEL_KINDS`:

- ``check_system(system)``: what only the robot can tell, as (key path, message) pairs the
  spec reports with their lines: no such robot or file, a joint or frame the URDF lacks, a
  planned joint that is not revolute (with position limits) or not on one chain from the
  base, a locked joint outside its limits, a collision sphere on an unknown frame. A value
  the spec found in error is left out of the record (``locked`` or ``end_effector`` None,
  ``collision`` empty) and not checked, so that the planned joints still are;
- ``derive_system(system)``: what the resolved problem takes from the URDF (only after
  ``check_system`` found nothing): the file of a named robot, every other joint's locked
  value (default 0), the collision spheres when the file gives none (`description.
  sphere_cover` of the links the planned joints move), the planned joints' position,
  velocity and effort limits and the masses of the links they move;
- ``parse_path(path)``: the one parser of the kind's uncertain parameter paths.

A planned joint must be revolute with finite position limits (a continuous joint has none,
a prismatic one is not a rotation); "one chain": each planned joint's parent, up the tree
through locked joints only, is the previous planned joint (the first one's ancestors are
all locked). Every joint that is neither planned nor fixed is locked, at the value
``system.locked`` gives or 0, which must lie inside its URDF limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motionuq.models.urdf import description
from motionuq.models.urdf.description import JointInfo, RobotDescription

SYSTEM = ("system",)
LIMIT_SLACK = 1e-12
"""Slack [rad or m] of the limit checks (a value on its limit is inside)."""

Issue = tuple[tuple[str | int, ...], str]
"""(key path, message): one error of the problem file."""


def urdf_path(system: Any) -> tuple[Path | None, Issue | None]:
    """The URDF file of a system record (its ``urdf``, or the file of its ``robot``), or the
    issue that there is none."""
    if system.robot is not None:
        try:
            return description.robot_urdf(system.robot), None
        except ValueError as error:
            return None, ((*SYSTEM, "robot"), str(error))
    path = Path(system.urdf)
    if not path.is_file():
        return None, ((*SYSTEM, "urdf"), f"no such URDF file: {path}")
    return path, None


def _source_key(system: Any) -> tuple[str, ...]:
    return (*SYSTEM, "robot" if system.robot is not None else "urdf")


def _robot(system: Any) -> tuple[RobotDescription | None, list[Issue]]:
    path, issue = urdf_path(system)
    if issue is not None:
        return None, [issue]
    try:
        return description.describe(path), []
    except ValueError as error:
        return None, [(_source_key(system), str(error))]


def _names(names: Any, limit: int = 12) -> str:
    names = list(names)
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def check_system(system: Any) -> list[Issue]:
    """Every robot-dependent error of a read ``system`` record (see the module docstring);
    an empty list when it is fine."""
    robot, issues = _robot(system)
    if robot is None:
        return issues
    planned = list(system.joints)
    for i, name in enumerate(planned):
        issue = _planned_issue(robot, name)
        if issue is not None:
            issues.append(((*SYSTEM, "joints", i), issue))
    if not issues:  # every planned joint is a revolute joint of the URDF: the chain
        for i in range(len(planned)):
            issue = _chain_issue(robot, planned, i)
            if issue is not None:
                issues.append(((*SYSTEM, "joints", i), issue))
    given = dict(system.locked or ())
    for name, value in system.locked or ():
        issue = _locked_issue(robot, planned, name, value)
        if issue is not None:
            issues.append(((*SYSTEM, "locked", name), issue))
    for joint in robot.moving_joints if system.locked is not None else ():
        if joint.name not in planned and joint.name not in given:  # locked at 0 by default
            issue = _default_lock_issue(system, joint)
            if issue is not None:
                issues.append(issue)
    frames = set(robot.frames)
    links = _names(link.name for link in robot.links)
    for at, frame in _frames(system):
        if frame not in frames:
            issues.append((at, f"the URDF has no frame {frame!r}; its links: {links}"))
    if system.collision is None and not issues:
        try:
            description.sphere_cover(robot.path)
        except ValueError as error:
            issues.append((_source_key(system), str(error)))
    return issues


def _inside(value: float, lower: float, upper: float) -> bool:
    return lower - LIMIT_SLACK <= value <= upper + LIMIT_SLACK


def _default_lock_issue(system: Any, joint: JointInfo) -> Issue | None:
    """Why a joint the file neither plans nor locks cannot be locked at 0, or None."""
    if joint.nq not in (1, 2):
        message = (
            f"joint {joint.name!r} is {joint.type}: motionuq plans fixed-base chains of "
            "one-degree-of-freedom joints"
        )
        return _source_key(system), message
    if not _inside(0.0, joint.lower, joint.upper):
        message = (
            f"joint {joint.name!r} is locked at 0 by default, outside its URDF limits "
            f"[{joint.lower:.6g}, {joint.upper:.6g}]; give its value in system.locked"
        )
        return (*SYSTEM, "locked"), message
    return None


def _planned_issue(robot: RobotDescription, name: str) -> str | None:
    """Why joint ``name`` cannot be planned (not in the URDF, not revolute), or None."""
    joint = robot.joint(name)
    if joint is None:
        return f"the URDF has no joint {name!r}; its joints: " + _names(
            j.name for j in robot.moving_joints
        )
    if joint.type != "revolute":
        why = {
            "continuous": "continuous (no position limits)",
            "prismatic": "prismatic (a sliding joint)",
        }.get(joint.type, joint.type)
        return (
            f"joint {name!r} is {why}; a planned joint must be revolute with position "
            "limits (lock it in system.locked)"
        )
    if not joint.lower < joint.upper:
        return (
            f"joint {name!r} has no position range in the URDF (lower {joint.lower:g} >= "
            f"upper {joint.upper:g})"
        )
    return None


def _locked_issue(
    robot: RobotDescription, planned: list[str], name: str, value: float
) -> str | None:
    """Why joint ``name`` cannot be locked at ``value``, or None."""
    joint = robot.joint(name)
    if joint is None:
        return f"the URDF has no joint {name!r}; its joints: " + _names(
            j.name for j in robot.moving_joints
        )
    if name in planned:
        return f"joint {name!r} is planned (system.joints): it cannot also be locked"
    if joint.type == "fixed":
        return f"joint {name!r} is fixed in the URDF: there is nothing to lock"
    if joint.nq not in (1, 2):
        return f"joint {name!r} is {joint.type}: only joints of one degree of freedom lock"
    if not _inside(value, joint.lower, joint.upper):
        return (
            f"{value:.6g} is outside the URDF limits of {name!r} [{joint.lower:.6g}, "
            f"{joint.upper:.6g}]"
        )
    return None


def _chain_issue(robot: RobotDescription, planned: list[str], i: int) -> str | None:
    """Why planned joint i is not on one chain after joint i - 1, or None."""
    name = planned[i]
    for ancestor in robot.ancestors(name):
        if i > 0 and ancestor == planned[i - 1]:
            return None
        if ancestor in planned[i + 1 :]:
            return (
                f"joint {name!r} lies below planned joint {ancestor!r}, listed after it: "
                "list the planned joints from the base to the tip"
            )
        if ancestor in planned:
            return (
                f"joint {name!r} is not below the previous planned joint {planned[i - 1]!r} "
                f"(its way to the base meets {ancestor!r} first): the planned joints must be "
                "consecutive joints of one chain (only locked or fixed joints between)"
            )
    if i == 0:
        return None
    return (
        f"joint {name!r} is not below the previous planned joint {planned[i - 1]!r}: the "
        "planned joints must form one chain from the base"
    )


def _frames(system: Any) -> list[tuple[tuple[str | int, ...], str]]:
    """(key path, frame name) of every frame the record names."""
    frames: list[tuple[tuple[str | int, ...], str]] = []
    if system.end_effector is not None:
        frames.append(((*SYSTEM, "end_effector", "frame"), system.end_effector.frame))
    if system.payload.frame is not None:
        frames.append(((*SYSTEM, "payload", "frame"), system.payload.frame))
    for i, sphere in enumerate(system.collision or ()):
        frames.append(((*SYSTEM, "collision", i, "frame"), sphere.frame))
    return frames


def derive_system(system: Any) -> dict[str, Any]:
    """What the resolved record takes from the URDF (`check_system` found nothing):

    ``urdf`` (str, the absolute file), ``locked`` ((name, value) of every joint neither
    planned nor fixed, in the URDF's order, 0 by default), ``collision`` ((frame, centre
    (3,), radius) triples: the file's, or the cover of the links the planned joints move),
    ``position_limits`` ((lower, upper) [rad] per planned joint), ``velocity_limits``
    [rad/s] and ``effort_limits`` [N m] per planned joint (inf when the URDF gives none),
    ``link_masses`` ((name, mass [kg]) of every link the planned joints move).
    """
    robot, issues = _robot(system)
    if robot is None:
        raise ValueError(issues[0][1])
    planned = tuple(system.joints)
    given = dict(system.locked)
    locked = tuple(
        (joint.name, float(given.get(joint.name, 0.0)))
        for joint in robot.moving_joints
        if joint.name not in planned
    )
    moved = robot.moved_by(planned)
    moved_links = [link for link in robot.links if link.joint in moved]
    if system.collision is None:
        moved_frames = {link.name for link in moved_links}
        collision = tuple(
            sphere for sphere in description.sphere_cover(robot.path)
            if sphere[0] in moved_frames
        )  # fmt: skip
    else:
        collision = tuple(
            (sphere.frame, tuple(sphere.center), sphere.radius) for sphere in system.collision
        )
    joints = [robot.joint(name) for name in planned]
    return {
        "urdf": str(robot.path),
        "locked": locked,
        "collision": collision,
        "position_limits": tuple((joint.lower, joint.upper) for joint in joints if joint),
        "velocity_limits": tuple(joint.velocity for joint in joints if joint),
        "effort_limits": tuple(joint.effort for joint in joints if joint),
        "link_masses": tuple((link.name, link.mass) for link in moved_links),
    }


# ------------------------------------------------------------------ uncertain parameter paths

JOINT_KEYS = ("joint_damping", "q0", "qd0")
"""Per-joint vectors whose entries ``NAME.I`` are parameters [N m s/rad, rad, rad/s]."""

_VALID = (
    "valid paths: payload.mass, payload.com.I (I = 0, 1, 2), links.NAME.mass (NAME a link "
    f"the planned joints move), {', '.join(f'{key}.I' for key in JOINT_KEYS)}"
)


@dataclass(frozen=True)
class UrdfParameterPath:
    """A parsed path of a URDF robot's parameter.

    key: ``payload_mass`` [kg], ``payload_com`` [m] (``axis`` 0..2 of the payload's centre
    of mass in its frame), ``mass`` [kg] of the link ``link`` (its rotational inertia scales
    with it), or one of JOINT_KEYS with the planned joint's ``index``.
    """

    key: str
    index: int | None = None
    link: str | None = None
    axis: int | None = None

    @property
    def is_link(self) -> bool:
        """True for ``links.NAME.mass``."""
        return self.link is not None


def _decimal(text: str, path: str) -> int:
    if not (text.isdecimal() and text.isascii()):
        raise ValueError(f"not a parameter path: {path!r}; {_VALID}")
    if str(int(text)) != text:
        raise ValueError(f"write the index of {path!r} without leading zeros")
    return int(text)


def parse_path(path: str) -> UrdfParameterPath:
    """``payload.mass`` -> ("payload_mass"), ``payload.com.2`` -> ("payload_com", axis=2),
    ``links.panda_link7.mass`` -> ("mass", link="panda_link7"), ``q0.3`` -> ("q0", 3).
    ValueError, naming the valid forms, otherwise. Joint indices and link names are checked
    against the robot by the spec, not here."""
    if path == "payload.mass":
        return UrdfParameterPath("payload_mass")
    parts = path.split(".")
    if path.startswith("payload.com.") and len(parts) == 3:
        axis = _decimal(parts[2], path)
        if axis > 2:
            raise ValueError(f"{path!r}: the payload's centre of mass has axes 0, 1, 2")
        return UrdfParameterPath("payload_com", axis=axis)
    if path.startswith("links.") and path.endswith(".mass") and len(path) > len("links..mass"):
        return UrdfParameterPath("mass", link=path[len("links.") : -len(".mass")])
    if parts[0] in JOINT_KEYS and len(parts) == 2:
        return UrdfParameterPath(parts[0], index=_decimal(parts[1], path))
    if path.startswith("links.") and len(parts) >= 3:
        raise ValueError(f"links have one parameter, mass ({path!r}); {_VALID}")
    raise ValueError(f"not a parameter path: {path!r}; {_VALID}")
