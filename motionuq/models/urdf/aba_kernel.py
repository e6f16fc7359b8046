"""Forward dynamics of a chain (or tree) of revolute joints, compiled: the Articulated-Body
Algorithm (Featherstone) in local frames, callable from inside numba.

For one robot of n joints (angles q, rates v (n,) [rad, rad/s], torques tau (n,) [N m])

    qdd = M(q)^-1 (tau - h(q, v)),      M = M_bodies + diag(armature),                (1)

h the Coriolis, centrifugal and gravity torques: what `pin.aba(model, data, q, v, tau)`
computes, with Pinocchio's conventions. Spatial motions are [linear; angular] (m/s, rad/s),
forces [force; moment] (N, N m), each expressed in the frame of its joint. Joint i sits
on parent lambda(i) < i (-1: the world) at the fixed placement (E_i, r_i) (`ChainArrays`:
rotation and translation) and turns by q_i about its unit axis a_i, so the transform
from joint i's frame to its parent's is

    R_i = E_i Rot(a_i, q_i),   p_i = r_i,   x_parent = R_i x_i + p_i,

a motion m = [l; w] of the parent seen in frame i is X_i^-1 m = [R_i^T (l - p_i x w);
R_i^T w], a force f = [f; n] of frame i seen in the parent's X_i* f = [R_i f; R_i n + p_i
x R_i f], and the motion subspace is S_i = [0; a_i]. Body i has mass m_i [kg], centre of
mass c_i [m] in its joint's frame and rotational inertia I_i about c_i [kg m^2], so its
spatial inertia has the 3x3 blocks [[m 1, -m [c]x], [m [c]x, I - m [c]x [c]x]].

The three passes (a_w = -gravity: the world accelerates upward instead of the bodies
falling, Pinocchio's a_gf):

    1. root to tip:  v_i = X_i^-1 v_lambda + S_i v_i,   c_i = v_i x S_i v_i,
                     IA_i = I_i,   pA_i = v_i x* (I_i v_i);
    2. tip to root:  U_i = IA_i S_i,   D_i = S_i^T U_i + armature_i,   u_i = tau_i - S_i^T pA_i,
                     Ia = IA_i - U_i U_i^T / D_i,   pa = pA_i + Ia c_i + U_i u_i / D_i,
                     IA_lambda += X_i* Ia X_i^-1,   pA_lambda += X_i* pa;
    3. root to tip:  a_i' = X_i^-1 a_lambda + c_i,   qdd_i = (u_i - U_i^T a_i') / D_i,
                     a_i = a_i' + S_i qdd_i.

The articulated inertias are kept as their 3x3 blocks IA = [[A, B], [B^T, C]] (A, C
symmetric), transformed to the parent by rotating each block (R A R^T, ...) and then
shifting by p (P = [p]x): A' = A, B' = B - A P, C' = C + P B - B'^T P, never as 6x6
matrices. `aba` allocates nothing: its intermediate values live in the scratch array
`work` of shape `work_shape(n)`, one row per joint (the column offsets below). IEEE
arithmetic throughout (no fastmath; a zero D_i gives inf, not an exception).

Cost: 0.9 us a call for the 7-joint Panda from a compiled loop, against 2.6 us for
`pin.aba` called from Python (a shared 2-core AMD EPYC, 100k calls, best of 5).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import NDArray

AXES = {
    "JointModelRX": (1.0, 0.0, 0.0),
    "JointModelRY": (0.0, 1.0, 0.0),
    "JointModelRZ": (0.0, 0.0, 1.0),
}
"""Unit axes of Pinocchio's axis-aligned revolute joints (RevoluteUnaligned has its own)."""
UNIT_AXIS = 1e-12
"""Largest |norm - 1| of an unaligned joint's axis taken as a unit vector (Pinocchio's URDF
reader normalises axes: a few ulps off)."""

# Columns of a joint's row of `work`.
_R = 0  # R_i, 3x3 row-major
_P = 9  # p_i
_V = 12  # v_i [linear; angular]
_C = 18  # c_i
_A = 24  # IA_i blocks A, B, C, each 3x3 row-major
_B = 33
_CC = 42
_PA = 51  # pA_i [force; moment]
_U = 57  # U_i / D_i
_DINV = 63  # 1 / D_i
_TAU = 64  # u_i
_ACC = 65  # a_i
WORK_WIDTH = 71


def work_shape(n: int) -> tuple[int, int]:
    """Shape of `aba`'s float64 scratch array for a chain of n joints."""
    return (n, WORK_WIDTH)


@dataclass(frozen=True)
class ChainArrays:
    """The kinematics of a chain of n revolute joints shared by a batch of models.

    parents (n,) int64: the index of each joint's parent joint, -1 the world (joint i is
    Pinocchio's joint i + 1); rotation (n, 3, 3), translation (n, 3) [m]: the joints'
    placements in their parents' frames; axis (n, 3): unit revolute axes in the joints'
    frames; armature (n,) [kg m^2]: rotor inertias added to the diagonal of M."""

    parents: NDArray
    rotation: NDArray
    translation: NDArray
    axis: NDArray
    armature: NDArray

    @property
    def n_joints(self) -> int:
        return len(self.parents)


def _joint_axis(joint: pin.JointModel) -> NDArray | None:
    """The unit axis (3,) of a 1-dof revolute joint model, None for any other joint (and
    for an unaligned axis that is not a unit vector, which Pinocchio does not support
    either: it assumes unit axes without normalising them)."""
    name = joint.shortname()
    if joint.nq != 1 or joint.nv != 1:
        return None
    if name in AXES:
        return np.array(AXES[name])
    if name == "JointModelRevoluteUnaligned":
        axis = np.array(joint.extract().axis, dtype=float)
        return axis if abs(np.linalg.norm(axis) - 1.0) <= UNIT_AXIS else None
    return None


def _chain_of(model: pin.Model) -> ChainArrays | None:
    """The chain of one model, None when a joint is not a 1-dof revolute joint."""
    n = model.njoints - 1
    axes = []
    for j in range(1, n + 1):
        axis = _joint_axis(model.joints[j])
        if axis is None:
            return None
        axes.append(axis)
    parents = np.array([model.parents[j] - 1 for j in range(1, n + 1)], dtype=np.int64)
    if np.any(parents >= np.arange(n)):  # Pinocchio orders parents first; checked anyway
        return None
    placements = [model.jointPlacements[j] for j in range(1, n + 1)]
    return ChainArrays(
        parents=parents,
        rotation=np.array([p.rotation for p in placements], dtype=float).reshape(n, 3, 3),
        translation=np.array([p.translation for p in placements], dtype=float).reshape(n, 3),
        axis=np.array(axes, dtype=float).reshape(n, 3),
        armature=np.ascontiguousarray(model.armature, dtype=float),
    )


def _same_chain(a: ChainArrays, b: ChainArrays) -> bool:
    """Whether two chains are the same, bit for bit (copies made from one URDF)."""
    # exact: the models are copies of one reduced model, so equal kinematics are equal bits.
    return all(
        np.array_equal(getattr(a, name), getattr(b, name))
        for name in ("parents", "rotation", "translation", "axis", "armature")
    )


def _inertia_row(inertia: pin.Inertia) -> NDArray:
    """[mass, lever (3), I_xx, I_xy, I_xz, I_yy, I_yz, I_zz] (10,) of a body's inertia,
    the rotational inertia about the centre of mass (Pinocchio's `Inertia.inertia`)."""
    rotational = np.asarray(inertia.inertia, dtype=float)
    return np.array([inertia.mass, *inertia.lever, *rotational[0], *rotational[1, 1:],
                     rotational[2, 2]])  # fmt: skip


def chain_arrays(models: Sequence[pin.Model]) -> tuple[ChainArrays, NDArray, NDArray] | None:
    """The chain the models share and their bodies: inertia (n_s, n, 10) (`_inertia_row`)
    and gravity (n_s, 3) [m/s^2]; None when a joint is not a 1-dof revolute joint, the
    models' kinematics (parents, placements, axes, armature) differ, or a gravity has an
    angular part."""
    chains = [_chain_of(model) for model in models]
    if not chains or any(chain is None for chain in chains):
        return None
    chain = chains[0]
    if not all(_same_chain(chain, other) for other in chains[1:]):
        return None
    if any(np.any(np.asarray(model.gravity.angular) != 0.0) for model in models):
        return None
    n = chain.n_joints
    inertia = np.array(
        [[_inertia_row(model.inertias[j]) for j in range(1, n + 1)] for model in models]
    ).reshape(len(models), n, 10)
    gravity = np.array([np.asarray(model.gravity.linear, dtype=float) for model in models])
    return chain, np.ascontiguousarray(inertia), np.ascontiguousarray(gravity)


# ---------------------------------------------------------------------------- the kernel


@njit(cache=True, fastmath=False, inline="always")
def _rotate_symmetric(r, m00, m01, m02, m11, m12, m22):
    """Upper triangle (xx, xy, xz, yy, yz, zz) of R M R^T, M symmetric by its upper
    triangle, R = r (9,) row-major."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    # T = M R^T: T[j, k] = M[j] . R[k]
    t00 = m00 * r00 + m01 * r01 + m02 * r02
    t01 = m00 * r10 + m01 * r11 + m02 * r12
    t02 = m00 * r20 + m01 * r21 + m02 * r22
    t10 = m01 * r00 + m11 * r01 + m12 * r02
    t11 = m01 * r10 + m11 * r11 + m12 * r12
    t12 = m01 * r20 + m11 * r21 + m12 * r22
    t20 = m02 * r00 + m12 * r01 + m22 * r02
    t21 = m02 * r10 + m12 * r11 + m22 * r12
    t22 = m02 * r20 + m12 * r21 + m22 * r22
    return (
        r00 * t00 + r01 * t10 + r02 * t20,
        r00 * t01 + r01 * t11 + r02 * t21,
        r00 * t02 + r01 * t12 + r02 * t22,
        r10 * t01 + r11 * t11 + r12 * t21,
        r10 * t02 + r11 * t12 + r12 * t22,
        r20 * t02 + r21 * t12 + r22 * t22,
    )


@njit(cache=True, fastmath=False, inline="always")
def _rotate_general(r, m00, m01, m02, m10, m11, m12, m20, m21, m22):
    """R M R^T (9 entries, row-major) of a 3x3 M, R = r (9,) row-major."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    t00 = m00 * r00 + m01 * r01 + m02 * r02
    t01 = m00 * r10 + m01 * r11 + m02 * r12
    t02 = m00 * r20 + m01 * r21 + m02 * r22
    t10 = m10 * r00 + m11 * r01 + m12 * r02
    t11 = m10 * r10 + m11 * r11 + m12 * r12
    t12 = m10 * r20 + m11 * r21 + m12 * r22
    t20 = m20 * r00 + m21 * r01 + m22 * r02
    t21 = m20 * r10 + m21 * r11 + m22 * r12
    t22 = m20 * r20 + m21 * r21 + m22 * r22
    return (
        r00 * t00 + r01 * t10 + r02 * t20,
        r00 * t01 + r01 * t11 + r02 * t21,
        r00 * t02 + r01 * t12 + r02 * t22,
        r10 * t00 + r11 * t10 + r12 * t20,
        r10 * t01 + r11 * t11 + r12 * t21,
        r10 * t02 + r11 * t12 + r12 * t22,
        r20 * t00 + r21 * t10 + r22 * t20,
        r20 * t01 + r21 * t11 + r22 * t21,
        r20 * t02 + r21 * t12 + r22 * t22,
    )


# Not inlined into its callers (numba's inline="always"): inlined into the reference
# integrator's stage loop it saved ~12 % a right-hand side but took that kernel's first
# compile from 15 s to 60 s (measured on the Panda, this VM).
@njit(cache=True, fastmath=False, error_model="numpy")
def aba(n, parents, rotation, translation, axis, armature, inertia, gravity, q, v, tau, out, work):
    """out (n,) <- qdd [rad/s^2] of one robot (eq. 1) at q, v, tau (n,), by the three
    passes of the module docstring. The chain's arrays as in `ChainArrays`; inertia (n,
    10) and gravity (3,) [m/s^2] this robot's rows of `chain_arrays`; work a float64
    scratch array of shape `work_shape(n)` (overwritten).

    One function body that calls nothing taking an array: a compiled call that takes
    arrays counts references to them (two library calls per array), and a row view
    (work[i]) is an array too."""
    for i in range(n):
        # Pass 1: joint i's transform, velocity v_i, bias acceleration c_i, and its
        # body's inertia and bias force as the start of IA_i and pA_i.
        parent = parents[i]
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        s, co = np.sin(q[i]), np.cos(q[i])
        t = 1.0 - co
        # The joint's motion M = Rot(a, q) = cos q 1 + sin q [a]x + (1 - cos q) a a^T,
        # then R = E M.
        m00, m01, m02 = co + t * ax * ax, t * ax * ay - s * az, t * ax * az + s * ay
        m10, m11, m12 = t * ay * ax + s * az, co + t * ay * ay, t * ay * az - s * ax
        m20, m21, m22 = t * az * ax - s * ay, t * az * ay + s * ax, co + t * az * az
        for j in range(3):
            f0, f1, f2 = rotation[i, j, 0], rotation[i, j, 1], rotation[i, j, 2]
            work[i, _R + 3 * j] = f0 * m00 + f1 * m10 + f2 * m20
            work[i, _R + 3 * j + 1] = f0 * m01 + f1 * m11 + f2 * m21
            work[i, _R + 3 * j + 2] = f0 * m02 + f1 * m12 + f2 * m22
            work[i, _P + j] = translation[i, j]
        qd = v[i]
        sx, sy, sz = ax * qd, ay * qd, az * qd  # S_i v_i (angular)
        if parent >= 0:
            px, py, pz = work[i, _P], work[i, _P + 1], work[i, _P + 2]
            ox, oy, oz = work[parent, _V + 3], work[parent, _V + 4], work[parent, _V + 5]
            # l - p x w, then R^T of it and of w.
            lx = work[parent, _V] - (py * oz - pz * oy)
            ly = work[parent, _V + 1] - (pz * ox - px * oz)
            lz = work[parent, _V + 2] - (px * oy - py * ox)
            vx = work[i, _R] * lx + work[i, _R + 3] * ly + work[i, _R + 6] * lz
            vy = work[i, _R + 1] * lx + work[i, _R + 4] * ly + work[i, _R + 7] * lz
            vz = work[i, _R + 2] * lx + work[i, _R + 5] * ly + work[i, _R + 8] * lz
            wx = work[i, _R] * ox + work[i, _R + 3] * oy + work[i, _R + 6] * oz + sx
            wy = work[i, _R + 1] * ox + work[i, _R + 4] * oy + work[i, _R + 7] * oz + sy
            wz = work[i, _R + 2] * ox + work[i, _R + 5] * oy + work[i, _R + 8] * oz + sz
        else:
            vx = vy = vz = 0.0
            wx, wy, wz = sx, sy, sz
        work[i, _V], work[i, _V + 1], work[i, _V + 2] = vx, vy, vz
        work[i, _V + 3], work[i, _V + 4], work[i, _V + 5] = wx, wy, wz
        # c_i = [l x s; w x s], s = S_i v_i.
        work[i, _C] = vy * sz - vz * sy
        work[i, _C + 1] = vz * sx - vx * sz
        work[i, _C + 2] = vx * sy - vy * sx
        work[i, _C + 3] = wy * sz - wz * sy
        work[i, _C + 4] = wz * sx - wx * sz
        work[i, _C + 5] = wx * sy - wy * sx
        # The body's spatial inertia as blocks.
        mass, cx, cy, cz = inertia[i, 0], inertia[i, 1], inertia[i, 2], inertia[i, 3]
        ixx, ixy, ixz, iyy, iyz, izz = (
            inertia[i, 4],
            inertia[i, 5],
            inertia[i, 6],
            inertia[i, 7],
            inertia[i, 8],
            inertia[i, 9],
        )
        for k in range(9):
            work[i, _A + k] = 0.0
        work[i, _A], work[i, _A + 4], work[i, _A + 8] = mass, mass, mass
        mcx, mcy, mcz = mass * cx, mass * cy, mass * cz
        # B = -mass [c]x
        work[i, _B], work[i, _B + 1], work[i, _B + 2] = 0.0, mcz, -mcy
        work[i, _B + 3], work[i, _B + 4], work[i, _B + 5] = -mcz, 0.0, mcx
        work[i, _B + 6], work[i, _B + 7], work[i, _B + 8] = mcy, -mcx, 0.0
        # C = I - mass [c]x [c]x = I + mass (|c|^2 1 - c c^T)
        work[i, _CC] = ixx + (mcy * cy + mcz * cz)
        work[i, _CC + 4] = iyy + (mcx * cx + mcz * cz)
        work[i, _CC + 8] = izz + (mcx * cx + mcy * cy)
        work[i, _CC + 1] = work[i, _CC + 3] = ixy - mcx * cy
        work[i, _CC + 2] = work[i, _CC + 6] = ixz - mcx * cz
        work[i, _CC + 5] = work[i, _CC + 7] = iyz - mcy * cz
        # h = I v: f = mass (l - c x w), n = I w + c x f; then pA = [w x f; w x n + l x f].
        fx = mass * (vx - (cy * wz - cz * wy))
        fy = mass * (vy - (cz * wx - cx * wz))
        fz = mass * (vz - (cx * wy - cy * wx))
        nx = ixx * wx + ixy * wy + ixz * wz + (cy * fz - cz * fy)
        ny = ixy * wx + iyy * wy + iyz * wz + (cz * fx - cx * fz)
        nz = ixz * wx + iyz * wy + izz * wz + (cx * fy - cy * fx)
        work[i, _PA] = wy * fz - wz * fy
        work[i, _PA + 1] = wz * fx - wx * fz
        work[i, _PA + 2] = wx * fy - wy * fx
        work[i, _PA + 3] = (wy * nz - wz * ny) + (vy * fz - vz * fy)
        work[i, _PA + 4] = (wz * nx - wx * nz) + (vz * fx - vx * fz)
        work[i, _PA + 5] = (wx * ny - wy * nx) + (vx * fy - vy * fx)

    for i in range(n - 1, -1, -1):
        # Pass 2: joint i's U_i / D_i, 1 / D_i and u_i; its articulated inertia and bias
        # force added to its parent's. In scalars: A and C by their upper triangles.
        parent = parents[i]
        ax, ay, az = axis[i, 0], axis[i, 1], axis[i, 2]
        a00, a01, a02 = work[i, _A], work[i, _A + 1], work[i, _A + 2]
        a11, a12, a22 = work[i, _A + 4], work[i, _A + 5], work[i, _A + 8]
        b00, b01, b02 = work[i, _B], work[i, _B + 1], work[i, _B + 2]
        b10, b11, b12 = work[i, _B + 3], work[i, _B + 4], work[i, _B + 5]
        b20, b21, b22 = work[i, _B + 6], work[i, _B + 7], work[i, _B + 8]
        c00, c01, c02 = work[i, _CC], work[i, _CC + 1], work[i, _CC + 2]
        c11, c12, c22 = work[i, _CC + 4], work[i, _CC + 5], work[i, _CC + 8]
        # U = IA S = [B a; C a], D = a . C a + armature, u = tau - a . n(pA).
        u0 = b00 * ax + b01 * ay + b02 * az
        u1 = b10 * ax + b11 * ay + b12 * az
        u2 = b20 * ax + b21 * ay + b22 * az
        u3 = c00 * ax + c01 * ay + c02 * az
        u4 = c01 * ax + c11 * ay + c12 * az
        u5 = c02 * ax + c12 * ay + c22 * az
        d_inv = 1.0 / (ax * u3 + ay * u4 + az * u5 + armature[i])
        torque = tau[i] - (ax * work[i, _PA + 3] + ay * work[i, _PA + 4] + az * work[i, _PA + 5])
        g0, g1, g2 = u0 * d_inv, u1 * d_inv, u2 * d_inv
        g3, g4, g5 = u3 * d_inv, u4 * d_inv, u5 * d_inv
        work[i, _U], work[i, _U + 1], work[i, _U + 2] = g0, g1, g2
        work[i, _U + 3], work[i, _U + 4], work[i, _U + 5] = g3, g4, g5
        work[i, _DINV] = d_inv
        work[i, _TAU] = torque
        if parent < 0:
            continue
        # Ia = IA - (U / D) U^T, blockwise.
        a00, a01, a02 = a00 - g0 * u0, a01 - g0 * u1, a02 - g0 * u2
        a11, a12, a22 = a11 - g1 * u1, a12 - g1 * u2, a22 - g2 * u2
        b00, b01, b02 = b00 - g0 * u3, b01 - g0 * u4, b02 - g0 * u5
        b10, b11, b12 = b10 - g1 * u3, b11 - g1 * u4, b12 - g1 * u5
        b20, b21, b22 = b20 - g2 * u3, b21 - g2 * u4, b22 - g2 * u5
        c00, c01, c02 = c00 - g3 * u3, c01 - g3 * u4, c02 - g3 * u5
        c11, c12, c22 = c11 - g4 * u4, c12 - g4 * u5, c22 - g5 * u5
        # pa = pA + Ia c + (U / D) u
        k0, k1, k2 = work[i, _C], work[i, _C + 1], work[i, _C + 2]
        k3, k4, k5 = work[i, _C + 3], work[i, _C + 4], work[i, _C + 5]
        f0 = work[i, _PA] + (a00 * k0 + a01 * k1 + a02 * k2
                             + b00 * k3 + b01 * k4 + b02 * k5) + g0 * torque  # fmt: skip
        f1 = work[i, _PA + 1] + (a01 * k0 + a11 * k1 + a12 * k2
                                 + b10 * k3 + b11 * k4 + b12 * k5) + g1 * torque  # fmt: skip
        f2 = work[i, _PA + 2] + (a02 * k0 + a12 * k1 + a22 * k2
                                 + b20 * k3 + b21 * k4 + b22 * k5) + g2 * torque  # fmt: skip
        n0 = work[i, _PA + 3] + (b00 * k0 + b10 * k1 + b20 * k2
                                 + c00 * k3 + c01 * k4 + c02 * k5) + g3 * torque  # fmt: skip
        n1 = work[i, _PA + 4] + (b01 * k0 + b11 * k1 + b21 * k2
                                 + c01 * k3 + c11 * k4 + c12 * k5) + g4 * torque  # fmt: skip
        n2 = work[i, _PA + 5] + (b02 * k0 + b12 * k1 + b22 * k2
                                 + c02 * k3 + c12 * k4 + c22 * k5) + g5 * torque  # fmt: skip
        # pA_parent += [R f; R n + p x R f]
        r00, r01, r02 = work[i, _R], work[i, _R + 1], work[i, _R + 2]
        r10, r11, r12 = work[i, _R + 3], work[i, _R + 4], work[i, _R + 5]
        r20, r21, r22 = work[i, _R + 6], work[i, _R + 7], work[i, _R + 8]
        r = (r00, r01, r02, r10, r11, r12, r20, r21, r22)
        px, py, pz = work[i, _P], work[i, _P + 1], work[i, _P + 2]
        rf0 = r00 * f0 + r01 * f1 + r02 * f2
        rf1 = r10 * f0 + r11 * f1 + r12 * f2
        rf2 = r20 * f0 + r21 * f1 + r22 * f2
        rn0 = r00 * n0 + r01 * n1 + r02 * n2
        rn1 = r10 * n0 + r11 * n1 + r12 * n2
        rn2 = r20 * n0 + r21 * n1 + r22 * n2
        work[parent, _PA] += rf0
        work[parent, _PA + 1] += rf1
        work[parent, _PA + 2] += rf2
        work[parent, _PA + 3] += rn0 + (py * rf2 - pz * rf1)
        work[parent, _PA + 4] += rn1 + (pz * rf0 - px * rf2)
        work[parent, _PA + 5] += rn2 + (px * rf1 - py * rf0)
        # IA_parent += X* Ia X^-1: rotate the blocks, then shift by P = [p]x:
        # A' = A1, B' = B1 - A1 P (row j: A1[j] x p), C' = C1 + P B1 - B'^T P.
        a00, a01, a02, a11, a12, a22 = _rotate_symmetric(r, a00, a01, a02, a11, a12, a22)
        c00, c01, c02, c11, c12, c22 = _rotate_symmetric(r, c00, c01, c02, c11, c12, c22)
        b00, b01, b02, b10, b11, b12, b20, b21, b22 = _rotate_general(
            r, b00, b01, b02, b10, b11, b12, b20, b21, b22
        )
        e00, e01, e02 = (
            b00 - (a01 * pz - a02 * py),
            b01 - (a02 * px - a00 * pz),
            b02 - (a00 * py - a01 * px),
        )
        e10, e11, e12 = (
            b10 - (a11 * pz - a12 * py),
            b11 - (a12 * px - a01 * pz),
            b12 - (a01 * py - a11 * px),
        )
        e20, e21, e22 = (
            b20 - (a12 * pz - a22 * py),
            b21 - (a22 * px - a02 * pz),
            b22 - (a02 * py - a12 * px),
        )
        # X = P B1, column k: p x B1[:, k]; Y = B'^T P, row j: B'[:, j] x p.
        x00, x01, x02 = py * b20 - pz * b10, py * b21 - pz * b11, py * b22 - pz * b12
        x11, x12 = pz * b01 - px * b21, pz * b02 - px * b22
        x22 = px * b12 - py * b02
        y00, y01, y02 = e10 * pz - e20 * py, e20 * px - e00 * pz, e00 * py - e10 * px
        y11, y12 = e21 * px - e01 * pz, e01 * py - e11 * px
        y22 = e02 * py - e12 * px
        c00, c01, c02 = c00 + x00 - y00, c01 + x01 - y01, c02 + x02 - y02
        c11, c12, c22 = c11 + x11 - y11, c12 + x12 - y12, c22 + x22 - y22
        work[parent, _A] += a00
        work[parent, _A + 1] += a01
        work[parent, _A + 2] += a02
        work[parent, _A + 3] += a01
        work[parent, _A + 4] += a11
        work[parent, _A + 5] += a12
        work[parent, _A + 6] += a02
        work[parent, _A + 7] += a12
        work[parent, _A + 8] += a22
        work[parent, _B] += e00
        work[parent, _B + 1] += e01
        work[parent, _B + 2] += e02
        work[parent, _B + 3] += e10
        work[parent, _B + 4] += e11
        work[parent, _B + 5] += e12
        work[parent, _B + 6] += e20
        work[parent, _B + 7] += e21
        work[parent, _B + 8] += e22
        work[parent, _CC] += c00
        work[parent, _CC + 1] += c01
        work[parent, _CC + 2] += c02
        work[parent, _CC + 3] += c01
        work[parent, _CC + 4] += c11
        work[parent, _CC + 5] += c12
        work[parent, _CC + 6] += c02
        work[parent, _CC + 7] += c12
        work[parent, _CC + 8] += c22
    for i in range(n):
        # Pass 3: joint i's acceleration qdd_i = out[i] and spatial acceleration a_i.
        parent = parents[i]
        if parent >= 0:
            lx, ly, lz = work[parent, _ACC], work[parent, _ACC + 1], work[parent, _ACC + 2]
            ox, oy, oz = work[parent, _ACC + 3], work[parent, _ACC + 4], work[parent, _ACC + 5]
        else:
            lx, ly, lz = -gravity[0], -gravity[1], -gravity[2]
            ox = oy = oz = 0.0
        px, py, pz = work[i, _P], work[i, _P + 1], work[i, _P + 2]
        hx = lx - (py * oz - pz * oy)
        hy = ly - (pz * ox - px * oz)
        hz = lz - (px * oy - py * ox)
        a0 = work[i, _R] * hx + work[i, _R + 3] * hy + work[i, _R + 6] * hz + work[i, _C]
        a1 = work[i, _R + 1] * hx + work[i, _R + 4] * hy + work[i, _R + 7] * hz + work[i, _C + 1]
        a2 = work[i, _R + 2] * hx + work[i, _R + 5] * hy + work[i, _R + 8] * hz + work[i, _C + 2]
        a3 = work[i, _R] * ox + work[i, _R + 3] * oy + work[i, _R + 6] * oz + work[i, _C + 3]
        a4 = work[i, _R + 1] * ox + work[i, _R + 4] * oy + work[i, _R + 7] * oz + work[i, _C + 4]
        a5 = work[i, _R + 2] * ox + work[i, _R + 5] * oy + work[i, _R + 8] * oz + work[i, _C + 5]
        along = work[i, _U] * a0 + work[i, _U + 1] * a1 + work[i, _U + 2] * a2
        along += work[i, _U + 3] * a3 + work[i, _U + 4] * a4 + work[i, _U + 5] * a5
        qdd = work[i, _DINV] * work[i, _TAU] - along
        out[i] = qdd
        work[i, _ACC], work[i, _ACC + 1], work[i, _ACC + 2] = a0, a1, a2
        work[i, _ACC + 3] = a3 + axis[i, 0] * qdd
        work[i, _ACC + 4] = a4 + axis[i, 1] * qdd
        work[i, _ACC + 5] = a5 + axis[i, 2] * qdd
