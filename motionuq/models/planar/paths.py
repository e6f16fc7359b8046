"""Paths of a planar arm's uncertain parameters: ``payload_mass``, ``gravity``,
``links.I.length|mass|com|inertia``, ``joint_damping.I``, ``q0.I``, ``qd0.I``.

``parse_path`` is the one parser: the problem file checks its paths with it (and then the
index range), the arm family reads them with it. Indices are written in decimal without
leading zeros (``links.1.mass``, not ``links.01.mass``); ranges are not checked here.
"""

from __future__ import annotations

from dataclasses import dataclass

SCALAR_KEYS = ("payload_mass", "gravity")
"""Parameters without an index: payload [kg], gravity [m/s^2]."""
LINK_FIELDS = ("length", "mass", "com", "inertia")
"""Fields of ``links.I.FIELD``: length [m], mass [kg], centre of mass [m], inertia [kg m^2]."""
JOINT_KEYS = ("joint_damping", "q0", "qd0")
"""Per-joint vectors whose entries ``NAME.I`` are parameters [N m s/rad, rad, rad/s]."""

_VALID = (
    f"valid paths: {', '.join(SCALAR_KEYS)}, links.I.{{{'|'.join(LINK_FIELDS)}}}, "
    f"{', '.join(f'{key}.I' for key in JOINT_KEYS)}"
)


@dataclass(frozen=True)
class ParameterPath:
    """A parsed path. ``key``: one of SCALAR_KEYS, LINK_FIELDS (for ``links.I.FIELD``) or
    JOINT_KEYS; ``index``: the link (= joint) index I, None for a scalar."""

    key: str
    index: int | None = None

    @property
    def is_link(self) -> bool:
        """True for ``links.I.FIELD``."""
        return self.key in LINK_FIELDS


def parse_path(path: str) -> ParameterPath:
    """``links.1.length`` -> ParameterPath("length", 1); ``q0.0`` -> ("q0", 0); ``gravity``
    -> ("gravity", None). ValueError, naming the valid forms, otherwise."""
    parts = path.split(".")
    head = parts[0]
    if head in SCALAR_KEYS and len(parts) == 1:
        return ParameterPath(head)
    if head in JOINT_KEYS or head == "links":
        expected = 3 if head == "links" else 2
        if len(parts) != expected or not parts[1].isdecimal() or not parts[1].isascii():
            raise ValueError(f"not a parameter path: {path!r}; {_VALID}")
        index = int(parts[1])
        if str(index) != parts[1]:
            raise ValueError(f"write the index of {path!r} without leading zeros")
        if head == "links":
            if parts[2] not in LINK_FIELDS:
                raise ValueError(
                    f"links have no parameter {parts[2]!r}; valid: {', '.join(LINK_FIELDS)}"
                )
            return ParameterPath(parts[2], index)
        return ParameterPath(head, index)
    raise ValueError(f"not a parameter path: {path!r}; {_VALID}")
