"""The family of arms a problem describes: nominal parameters plus uncertain ones by path.

A sample theta (n_p values, physical units) of the uncertain parameters, in the order of
`uncertain_paths`, replaces the nominal values at those paths:
`payload_mass`, `gravity`, `links.I.length|mass|com|inertia`, `joint_damping.I`, `q0.I`,
`qd0.I`. A link whose centre of mass and inertia are those of a uniform rod (com = l/2,
I = m l^2/12) stays a uniform rod when its length or mass varies; explicit values stay.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.models.planar.dynamics import ArmParameters

_LINK_FIELDS = ("length", "mass", "com", "inertia")
_UNIFORM_ROD_RTOL = 1e-12


@dataclass(frozen=True)
class ArmFamily:
    """Nominal arm and initial state, and which of their values are uncertain.

    lengths, masses, com, inertia, damping, q0, qd0: (n,) nominal values (SI units);
    payload [kg], gravity [m/s^2]: scalars; uncertain_paths: (n_p,) parameter paths.
    """

    lengths: NDArray
    masses: NDArray
    com: NDArray
    inertia: NDArray
    payload: float
    gravity: float
    damping: NDArray
    q0: NDArray
    qd0: NDArray
    uncertain_paths: tuple[str, ...] = ()

    @property
    def n_joints(self) -> int:
        return len(self.lengths)

    @property
    def n_p(self) -> int:
        return len(self.uncertain_paths)

    def nominal(self) -> tuple[ArmParameters, NDArray]:
        """The nominal arm as a batch of one, and its initial state (1, 2n)."""
        return self.batch(np.empty((1, 0)), paths=())

    def batch(
        self, theta: NDArray, paths: tuple[str, ...] | None = None
    ) -> tuple[ArmParameters, NDArray]:
        """Arms and initial relative states x0 (n_s, 2n) for parameter samples theta (n_s, n_p)."""
        paths = self.uncertain_paths if paths is None else paths
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        n_s = theta.shape[0]
        values = {
            "length": np.tile(self.lengths, (n_s, 1)),
            "mass": np.tile(self.masses, (n_s, 1)),
            "com": np.tile(self.com, (n_s, 1)),
            "inertia": np.tile(self.inertia, (n_s, 1)),
            "joint_damping": np.tile(self.damping, (n_s, 1)),
            "q0": np.tile(self.q0, (n_s, 1)),
            "qd0": np.tile(self.qd0, (n_s, 1)),
            "payload_mass": np.full(n_s, float(self.payload)),
            "gravity": np.full(n_s, float(self.gravity)),
        }
        uniform_com = np.isclose(self.com, self.lengths / 2, rtol=_UNIFORM_ROD_RTOL, atol=0)
        uniform_inertia = np.isclose(
            self.inertia, self.masses * self.lengths**2 / 12, rtol=_UNIFORM_ROD_RTOL, atol=0
        )
        explicit_com = ~uniform_com
        explicit_inertia = ~uniform_inertia
        for column, path in enumerate(paths):
            key, index = _split_path(path)
            if key in ("payload_mass", "gravity"):
                values[key] = theta[:, column].copy()
            elif key in _LINK_FIELDS:
                values[key][:, index] = theta[:, column]
                if key == "com":
                    explicit_com[index] = True
                if key == "inertia":
                    explicit_inertia[index] = True
            else:
                values[key][:, index] = theta[:, column]
        com = np.where(explicit_com, values["com"], values["length"] / 2)
        inertia = np.where(
            explicit_inertia, values["inertia"], values["mass"] * values["length"] ** 2 / 12
        )
        params = ArmParameters(
            lengths=values["length"],
            masses=values["mass"],
            com=com,
            inertia=inertia,
            payload=values["payload_mass"],
            gravity=values["gravity"],
            damping=values["joint_damping"],
        )
        x0 = np.concatenate([values["q0"], values["qd0"]], axis=1)
        return params, x0


def _split_path(path: str) -> tuple[str, int]:
    """`links.1.length` -> ("length", 1); `q0.0` -> ("q0", 0); `gravity` -> ("gravity", -1)."""
    from motionuq.models.planar.paths import parse_path

    try:
        parsed = parse_path(path)
    except ValueError as error:
        raise ValueError(f"not an uncertain parameter path: {path!r}") from error
    return parsed.key, -1 if parsed.index is None else parsed.index
