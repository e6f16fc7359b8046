"""The roots of a problem file: values that other keys are read against, and the order in
which errors are reported.

A root is set by a few keys (the number of joints by ``system.joints`` or
``system.links``, the kind by ``system.kind``) and read by others (``task.q0`` must have
one value per joint; an uncertain parameter's path is one of the kind's). A check made
against a root names it (``Reader.error(..., follows=NAME)``). When an error lies at one of
the keys that set a root, the root is in doubt: that error is reported first, and the
errors of the checks made against it are dropped, since they are not errors of the file
but of a value that is itself wrong (a list of joints with a sliding joint in it still has
a length, but not the length the file means). A root whose value cannot be read at all
(no list of joints, an unknown kind) is not checked against (its readers get None).

``arrange(errors)`` orders and filters: first the errors at the keys that set a root, then
every other error, each group in file order (errors from overrides, which have no line,
last); the errors that follow from a root in doubt are returned apart.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from motionuq.errors import SpecError
from motionuq.spec.yaml_source import KeyPath

ANY = "*"
"""In a key pattern: any one mapping key or list index."""


@dataclass(frozen=True)
class Root:
    """A value other keys are read against. ``keys``: patterns of the key paths that set
    it (an error at one puts it in doubt; ANY matches one key or index, a pattern matches
    paths of its own length only); ``dependents``: the key paths (with everything below
    them) whose checks are made against it, those that name it (``follows``)."""

    name: str
    what: str
    keys: tuple[KeyPath, ...]
    dependents: tuple[KeyPath, ...] = ()


SYSTEM: KeyPath = ("system",)
PER_JOINT: tuple[KeyPath, ...] = (
    ("system", "joint_damping"),
    ("task", "q0"), ("task", "qd0"), ("task", "qf"), ("task", "qdf"),
    ("task", "target", "qf"),
    ("controls", "torque_limits"), ("controls", "initial"),
    ("controller", "kp"), ("controller", "kd"),
    ("uncertainty", "parameters"),  # the joint index of joint_damping.I, q0.I, links.I.*
)  # fmt: skip

ROOTS: dict[str, Root] = {
    root.name: root
    for root in (
        Root("kind", "the system's kind (which keys, shapes and parameter paths are valid)",
             keys=(SYSTEM, ("system", "kind")),
             dependents=(("environment",), ("uncertainty", "parameters"))),
        Root("n_joints", "the number of joints (of a URDF robot: the planned joints)",
             keys=(SYSTEM, ("system", "kind"),
                   ("system", "joints"), ("system", "joints", ANY),
                   ("system", "links")),
             dependents=PER_JOINT),
        Root("robot", "the robot of a URDF system (its joints, frames, limits and links)",
             keys=(("system", "robot"), ("system", "urdf")),
             dependents=(("system",), ("task",), ("controls", "torque_limits"),
                         ("uncertainty", "parameters"))),
    )
}
"""Every root, by name: what the system section sets for the others. Only the number of
joints is read against while in doubt (a list of joints, one wrong, still has a length);
what needs the kind or the robot is read once the system is valid (a kind in error is
None). Counts within the other sections (task.time_points for controls.control_points,
which gives the rows of controls.initial) are read against only once valid: nothing
follows from them, and they keep their place in file order."""
N_JOINTS = "n_joints"
"""The name of the number-of-joints root (`Reader.error(..., follows=N_JOINTS)`)."""


def parts(error: SpecError) -> tuple[str, ...]:
    """An error's key path as parts (the keys of roots hold no dots)."""
    return tuple(error.key_path.split(".")) if error.key_path else ()


def matches(path: Sequence[str | int], pattern: KeyPath) -> bool:
    """True when ``path`` is the key path ``pattern`` (ANY: any one part)."""
    return len(path) == len(pattern) and all(
        want == ANY or str(want) == str(part) for part, want in zip(path, pattern, strict=True)
    )


def below(path: Sequence[str | int], prefix: Sequence[str | int]) -> bool:
    """True when ``path`` is ``prefix`` or lies below it."""
    return len(path) >= len(prefix) and all(
        str(a) == str(b) for a, b in zip(path, prefix, strict=False)
    )


def sets_root(error: SpecError) -> bool:
    """True when the error lies at a key that sets a root."""
    path = parts(error)
    return any(matches(path, key) for root in ROOTS.values() for key in root.keys)


def in_doubt(errors: Sequence[SpecError]) -> set[str]:
    """The names of the roots with an error at one of their keys."""
    return {
        root.name for root in ROOTS.values()
        for error in errors if any(matches(parts(error), key) for key in root.keys)
    }  # fmt: skip


def follows(error: SpecError) -> str | None:
    """The root the error's check was made against, or None."""
    return getattr(error, "follows", None)


def arrange(errors: Sequence[SpecError]) -> tuple[list[SpecError], list[SpecError]]:
    """(reported, dropped): the errors at the keys of roots first, then the others, each
    group in file order (overrides last); dropped: those following from a root in doubt."""
    doubted = in_doubt(errors)
    dropped = [error for error in errors if follows(error) in doubted]
    kept = [error for error in errors if follows(error) not in doubted]
    if not kept:  # pragma: no cover - a root in doubt has an error of its own, kept
        kept, dropped = list(errors), []

    def order(error: SpecError) -> tuple[bool, bool, int]:
        return (not sets_root(error), error.line is None, error.line or 0)

    return sorted(kept, key=order), sorted(dropped, key=order)
