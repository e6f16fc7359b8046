"""A URDF robot's right-hand side for the compiled reference integrator
(`motionuq.models.reference_kernel`): eq. 1 of `motionuq.models.urdf.dynamics` without
feedback (the law's saturated torque is the input),

    qdd = ABA(q, qd, tau - b o qd),

by the compiled articulated-body algorithm (`motionuq.models.urdf.aba_kernel`, held to
Pinocchio's `aba` in tests/test_aba_kernel.py) on every system's own inertias and gravity.
The reference integrator then takes no Python call a right-hand side; scipy's DOP853 on
`UrdfSystems.state_derivative` (Pinocchio) stays selectable (`numerics.reference: scipy`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload
from numpy.typing import NDArray

from motionuq.models import reference_kernel
from motionuq.models.reference_kernel import TORQUE
from motionuq.models.urdf import aba_kernel


class UrdfArrays(NamedTuple):
    """The robots of a batch as the compiled reference takes them: the shared chain
    (`aba_kernel.ChainArrays`), one row per robot where they differ, and work arrays."""

    parents: NDArray
    rotation: NDArray
    translation: NDArray
    axis: NDArray
    armature: NDArray
    inertia: NDArray
    """(n_s, n, 10) every body's mass [kg], lever (3,) [m], rotational inertia [kg m^2]."""
    gravity: NDArray
    """(n_s, 3) [m/s^2]."""
    damping: NDArray
    """(n_s, n) the joint damping b [N m s/rad]."""
    state: NDArray
    """(3, n) work: q, qd and the net torque."""
    acceleration: NDArray
    """(n,) work: qdd."""
    work: NDArray
    """The ABA's work array (`aba_kernel.work_shape`)."""


class UrdfSystem(NamedTuple):
    """One robot of a `UrdfArrays` record: the chain, its rows (views) and the work arrays."""

    parents: NDArray
    rotation: NDArray
    translation: NDArray
    axis: NDArray
    armature: NDArray
    inertia: NDArray
    gravity: NDArray
    damping: NDArray
    q: NDArray
    v: NDArray
    net: NDArray
    acceleration: NDArray
    work: NDArray


def urdf_arrays(models, damping: NDArray) -> UrdfArrays | None:
    """The record of the robots `models` (pin.Model, one per system) with joint damping
    (n_s, n); None when the compiled ABA does not cover their joints
    (`aba_kernel.chain_arrays`)."""
    arrays = aba_kernel.chain_arrays(models)
    if arrays is None:
        return None
    chain, inertia, gravity = arrays
    n = len(chain.parents)
    return UrdfArrays(
        chain.parents, chain.rotation, chain.translation, chain.axis, chain.armature,
        np.ascontiguousarray(inertia, dtype=float), np.ascontiguousarray(gravity, dtype=float),
        np.ascontiguousarray(damping, dtype=float), np.empty((3, n)), np.empty(n),
        np.empty(aba_kernel.work_shape(n)),
    )  # fmt: skip


@overload(reference_kernel.system_of, inline="always", jit_options={"fastmath": False})
def _urdf_system(model, s):
    """`reference_kernel.system_of` for a `UrdfArrays` record."""
    if not (isinstance(model, types.BaseNamedTuple) and model.instance_class is UrdfArrays):
        return None

    def implementation(model, s):
        return UrdfSystem(model.parents, model.rotation, model.translation, model.axis,
                          model.armature, model.inertia[s], model.gravity[s], model.damping[s],
                          model.state[0], model.state[1], model.state[2], model.acceleration,
                          model.work)  # fmt: skip

    return implementation


@overload(reference_kernel.dynamics, inline="always", jit_options={"fastmath": False})
def _urdf_dynamics(system, x, scratch, out, row):
    """`reference_kernel.dynamics` for a `UrdfSystem`."""
    if not (isinstance(system, types.BaseNamedTuple) and system.instance_class is UrdfSystem):
        return None

    def implementation(system, x, scratch, out, row):
        n = x.shape[0] // 2
        q, v, net = system.q, system.v, system.net
        for i in range(n):
            q[i] = x[i]
            v[i] = x[n + i]
            net[i] = scratch[TORQUE, i] - system.damping[i] * x[n + i]
        aba_kernel.aba(n, system.parents, system.rotation, system.translation, system.axis,
                       system.armature, system.inertia, system.gravity, q, v, net,
                       system.acceleration, system.work)  # fmt: skip
        for i in range(n):
            out[row, i] = x[n + i]
            out[row, n + i] = system.acceleration[i]

    return implementation
