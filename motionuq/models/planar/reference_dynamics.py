"""The planar arm's right-hand side for the compiled reference integrator
(`motionuq.models.reference_kernel`): value only, in absolute angles phi
(`motionuq.models.planar.dynamics`),

    D o cos(phi_k - phi_m) phidd = Q - (D o sin(phi_k - phi_m)) phid^2 - g G cos(phi) - C phid,

Q_k = tau_k - tau_(k+1) from the law's saturated torques, the differences' cosines and
sines from those of the angles (one cos and one sin per link), the mass matrix
Cholesky-solved. Its own code, not the planner's kernel (`kernels.integrate_arm`), and held
to scipy's `solve_ivp` on `PlanarSystems.state_derivative` in the tests.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload
from numpy.typing import NDArray

from motionuq.models import reference_kernel
from motionuq.models.reference_kernel import TORQUE


class PlanarArrays(NamedTuple):
    """The arms of a batch as the compiled reference takes them (one row per arm)."""

    d_mat: NDArray
    """(n_s, n, n) the inertia matrix D of `PlanarArm` [kg m^2]."""
    gravity: NDArray
    """(n_s, n) the gravity moments g G [N m]."""
    damping: NDArray
    """(n_s, n, n) the damping in absolute rates [N m s/rad] (zeros when has_damping is
    False)."""
    has_damping: bool
    chol: NDArray
    """(n, n) work: the mass matrix, then its Cholesky factor."""


class PlanarSystem(NamedTuple):
    """One arm of a `PlanarArrays` record: its rows (views) and the work array."""

    d_mat: NDArray
    gravity: NDArray
    damping: NDArray
    has_damping: bool
    chol: NDArray


def planar_arrays(d_mat: NDArray, gravity: NDArray, damping: NDArray | None) -> PlanarArrays:
    """The record of arms d_mat (n_s, n, n), gravity (n_s, n), damping (n_s, n, n) or None."""
    n = d_mat.shape[-1]
    has_damping = damping is not None
    damping = np.zeros_like(d_mat) if damping is None else damping
    return PlanarArrays(*(np.ascontiguousarray(v, dtype=float) for v in (d_mat, gravity, damping)),
                        has_damping, np.empty((n, n)))  # fmt: skip


@overload(reference_kernel.system_of, inline="always", jit_options={"fastmath": False})
def _planar_system(model, s):
    """`reference_kernel.system_of` for a `PlanarArrays` record."""
    if not (isinstance(model, types.BaseNamedTuple) and model.instance_class is PlanarArrays):
        return None

    def implementation(model, s):
        return PlanarSystem(model.d_mat[s], model.gravity[s], model.damping[s],
                            model.has_damping, model.chol)  # fmt: skip

    return implementation


@overload(reference_kernel.dynamics, inline="always", jit_options={"fastmath": False})
def _planar_dynamics(system, x, scratch, out, row):
    """`reference_kernel.dynamics` for a `PlanarSystem`."""
    if not (isinstance(system, types.BaseNamedTuple) and system.instance_class is PlanarSystem):
        return None

    def implementation(system, x, scratch, out, row):
        n = x.shape[0] // 2
        d_mat, gravity, damping = system.d_mat, system.gravity, system.damping
        chol = system.chol
        has_damping = system.has_damping
        # Rows of scratch: the saturated torques (TORQUE), then the absolute angles' cosines
        # and sines and their rates; TORQUE becomes Q, then the right-hand side, then phidd.
        cos_phi, sin_phi, phid, acc = 2, 3, 4, TORQUE
        phi = 0.0
        rate = 0.0
        for i in range(n):
            phi += x[i]
            rate += x[n + i]
            scratch[cos_phi, i] = math.cos(phi)
            scratch[sin_phi, i] = math.sin(phi)
            scratch[phid, i] = rate
        for i in range(n - 1):
            scratch[acc, i] -= scratch[acc, i + 1]
        for a in range(n):
            cos_a = scratch[cos_phi, a]
            sin_a = scratch[sin_phi, a]
            total = scratch[acc, a] - gravity[a] * cos_a
            for m in range(n):
                cos_d = cos_a * scratch[cos_phi, m] + sin_a * scratch[sin_phi, m]
                sin_d = sin_a * scratch[cos_phi, m] - cos_a * scratch[sin_phi, m]
                total -= d_mat[a, m] * sin_d * scratch[phid, m] * scratch[phid, m]
                if has_damping:
                    total -= damping[a, m] * scratch[phid, m]
                chol[a, m] = d_mat[a, m] * cos_d
            scratch[acc, a] = total
        for j in range(n):  # Cholesky H = L L^T, L in the lower triangle
            total = chol[j, j]
            for p in range(j):
                total -= chol[j, p] * chol[j, p]
            chol[j, j] = math.sqrt(total)
            for i in range(j + 1, n):
                total = chol[i, j]
                for p in range(j):
                    total -= chol[i, p] * chol[j, p]
                chol[i, j] = total / chol[j, j]
        for i in range(n):
            total = scratch[acc, i]
            for p in range(i):
                total -= chol[i, p] * scratch[acc, p]
            scratch[acc, i] = total / chol[i, i]
        for i in range(n - 1, -1, -1):
            total = scratch[acc, i]
            for p in range(i + 1, n):
                total -= chol[p, i] * scratch[acc, p]
            scratch[acc, i] = total / chol[i, i]
        for i in range(n):
            out[row, i] = x[n + i]
            out[row, n + i] = scratch[acc, i] - (scratch[acc, i - 1] if i > 0 else 0.0)

    return implementation
