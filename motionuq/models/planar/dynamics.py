"""Equations of motion (paper eq. 1) of an n-link planar serial arm, batched over samples.

Notation. q (..., n) are relative joint angles [rad], q_i the angle of link i to link i-1;
phi = cumsum(q) are absolute link angles; tau (..., n) joint torques [N m]. Gravity g
[m/s^2] acts along -y. Each link i is a rigid body of mass m_i [kg], centre of mass at
distance com_i [m] from its proximal joint and inertia I_i [kg m^2] about its centre of
mass; a point payload of mass m_p [kg] sits at the tip; joint j has viscous damping b_j
[N m s/rad].

Derivation (absolute angles). Every body's centre of mass moves as
    r_i = sum_k a_ik e(phi_k),    e(phi) = (cos phi, sin phi),
with a_ik = l_k for k < i, a_ii = com_i, 0 for k > i (the payload: a_pk = l_k for all k).
Then the kinetic energy is T = 1/2 phidot^T H(phi) phidot with
    H_kl = D_kl cos(phi_k - phi_l),   D_kl = sum_i m_i a_ik a_il + delta_kl I_k,
and the potential energy V = g sum_k G_k sin(phi_k) with G_k = sum_i m_i a_ik. Lagrange's
equations in phi are
    H phiddot + (D o sin(phi_k - phi_l)) phidot^2 + g G o cos(phi) = Q,       (eq. 1)
where the generalised force conjugate to phi_k is Q_k = u_k - u_{k+1} (u_{n} = 0) with
u = tau - b o qdot the net joint torques: the same virtual work sum_j u_j dq_j written in phi.
Finally qddot_j = phiddot_j - phiddot_{j-1}. Relative-angle forms of M, C, N are obtained
as M = S^T H S with S the lower-triangular matrix of ones (`mass_matrix`).

Everything is plain numpy arithmetic (no abs, no comparisons), so complex inputs give
complex-step derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class ArmParameters:
    """Physical parameters of a batch of n_s arms (one per sample), SI units.

    lengths, masses, com, inertia, damping: (n_s, n); payload, gravity: (n_s,).
    """

    lengths: NDArray
    masses: NDArray
    com: NDArray
    inertia: NDArray
    payload: NDArray
    gravity: NDArray
    damping: NDArray

    @property
    def n_samples(self) -> int:
        return self.lengths.shape[0]

    @property
    def n_joints(self) -> int:
        return self.lengths.shape[1]

    @classmethod
    def broadcast(
        cls,
        n_samples: int,
        lengths: ArrayLike,
        masses: ArrayLike,
        com: ArrayLike | None = None,
        inertia: ArrayLike | None = None,
        payload: ArrayLike = 0.0,
        gravity: ArrayLike = 9.81,
        damping: ArrayLike = 0.0,
    ) -> ArmParameters:
        """Build a batch of n_samples arms; per-link values broadcast to (n_samples, n).

        com defaults to length/2 and inertia to mass*length^2/12 (uniform rods), per sample.
        """
        lengths = np.asarray(lengths, dtype=float)
        n = lengths.shape[-1]

        def per_link(value: ArrayLike) -> NDArray:
            return np.broadcast_to(np.asarray(value, dtype=float), (n_samples, n)).copy()

        def per_sample(value: ArrayLike) -> NDArray:
            return np.broadcast_to(np.asarray(value, dtype=float), (n_samples,)).copy()

        lengths_s, masses_s = per_link(lengths), per_link(masses)
        return cls(
            lengths=lengths_s,
            masses=masses_s,
            com=lengths_s / 2 if com is None else per_link(com),
            inertia=masses_s * lengths_s**2 / 12 if inertia is None else per_link(inertia),
            payload=per_sample(payload),
            gravity=per_sample(gravity),
            damping=per_link(damping),
        )


class PlanarArm:
    """Batched forward dynamics of n_s planar serial arms (eq. 1).

    The parameter-only coefficient matrices D (n_s, n, n) and G (n_s, n) are computed once;
    each right-hand-side call then costs a handful of vectorised numpy operations.
    """

    def __init__(self, params: ArmParameters) -> None:
        self.params = params
        n = params.n_joints
        n_s = params.n_samples
        # Lever arms a[s, body, k]: bodies 0..n-1 are links, body n is the payload.
        lever = np.zeros((n_s, n + 1, n))
        for i in range(n):
            lever[:, i, :i] = params.lengths[:, :i]
            lever[:, i, i] = params.com[:, i]
        lever[:, n, :] = params.lengths
        body_mass = np.concatenate([params.masses, params.payload[:, None]], axis=1)
        self.D = np.einsum("si,sik,sil->skl", body_mass, lever, lever)
        self.D[:, np.arange(n), np.arange(n)] += params.inertia
        self.gravity_moment = params.gravity[:, None] * np.einsum("si,sik->sk", body_mass, lever)
        self.damping = params.damping
        self.n_joints = n
        # Damping in absolute rates: Q_damp = -C_abs phidot with C_abs = R^T diag(b) S^-1, where
        # qdot = S^-1 phidot (first differences) and Q = R u, R_kj = delta_kj - delta_(k+1)j.
        difference = np.eye(n) - np.eye(n, k=-1)  # S^-1
        self.damping_abs = (
            None
            if not np.any(params.damping)
            else np.einsum("jk,sj,jl->skl", difference, params.damping, difference)
        )

    # ------------------------------------------------------------------ kinematics
    def joint_positions(self, q: NDArray) -> NDArray:
        """Joint and tip positions [m], shape (..., n_s, n+1, 2), of q (..., n_s, n)."""
        phi = np.cumsum(q, axis=-1)
        lengths = self.params.lengths
        steps = np.stack([lengths * np.cos(phi), lengths * np.sin(phi)], axis=-1)
        base = np.zeros((*steps.shape[:-2], 1, 2), dtype=steps.dtype)
        return np.concatenate([base, np.cumsum(steps, axis=-2)], axis=-2)

    def tip_position(self, q: NDArray) -> NDArray:
        """Tip position [m], shape (..., n_s, 2), of q (..., n_s, n)."""
        phi = np.cumsum(q, axis=-1)
        lengths = self.params.lengths
        return np.stack(
            [np.sum(lengths * np.cos(phi), axis=-1), np.sum(lengths * np.sin(phi), axis=-1)],
            axis=-1,
        )

    # ------------------------------------------------------------------ dynamics
    def acceleration(self, q: NDArray, qd: NDArray, tau: NDArray) -> NDArray:
        """Joint accelerations qddot [rad/s^2] of eq. (1), shape (..., n_s, n).

        q, qd: (..., n_s, n) relative angles and rates; tau: torques broadcastable to them.
        """
        phi = np.cumsum(q, axis=-1)
        phid = np.cumsum(qd, axis=-1)
        delta = phi[..., :, None] - phi[..., None, :]
        inertia_matrix = self.D * np.cos(delta)
        net = tau - self.damping * qd
        generalised = net.copy()
        generalised[..., :-1] -= net[..., 1:]
        velocity_terms = np.einsum("...kl,...l->...k", self.D * np.sin(delta), phid * phid)
        rhs = generalised - velocity_terms - self.gravity_moment * np.cos(phi)
        phidd = np.linalg.solve(inertia_matrix, rhs[..., None])[..., 0]
        qdd = phidd.copy()
        qdd[..., 1:] -= phidd[..., :-1]
        return qdd

    def absolute_state_derivative(
        self,
        x: NDArray,
        generalised_force: NDArray,
        stiffness: NDArray | None = None,
        feedback_damping: NDArray | None = None,
    ) -> NDArray:
        """d/dt of the absolute state x = [phi, phidot], shape (..., n_s, 2n).

        generalised_force: Q (..., n) conjugate to phi from the torques alone
        (`generalised_torque`); damping is added here. stiffness, feedback_damping (n_s, n,
        n) or None: joint PD feedback in absolute angles, Q -= stiffness phi +
        feedback_damping phidot. This is the numpy integrator's hot path.
        """
        damping = self._damping_with(feedback_damping)
        n = self.n_joints
        phi, phid = x[..., :n], x[..., n:]
        delta = phi[..., :, None] - phi[..., None, :]
        velocity_terms = np.matmul(self.D * np.sin(delta), (phid * phid)[..., None])[..., 0]
        rhs = generalised_force - velocity_terms - self.gravity_moment * np.cos(phi)
        if damping is not None:
            rhs = rhs - np.matmul(damping, phid[..., None])[..., 0]
        if stiffness is not None:
            rhs = rhs - np.matmul(stiffness, phi[..., None])[..., 0]
        phidd = np.linalg.solve(self.D * np.cos(delta), rhs[..., None])[..., 0]
        return np.concatenate([phid, phidd], axis=-1)

    def absolute_state_derivative_with_tangents(
        self,
        x: NDArray,
        generalised_force: NDArray,
        stiffness: NDArray | None = None,
        feedback_damping: NDArray | None = None,
    ) -> NDArray:
        """Forward sensitivity equations: d/dt of the state and of its tangents together.

        x: (n_s, 2n, 1 + n_dir), column 0 the absolute state [phi, phidot], columns 1..
        its derivatives along n_dir parameter directions; generalised_force: (n, 1 + n_dir)
        or (n_s, n, 1 + n_dir), the force Q and its derivatives along the same directions.
        Returns the same layout: column 0 is `absolute_state_derivative`, the others its
        directional derivatives (the chain rule applied by hand to each step below, so
        one explicit Runge-Kutta integration of this system yields the exact derivative
        of the discrete trajectory). stiffness, feedback_damping: as in
        `absolute_state_derivative`.
        """
        damping = self._damping_with(feedback_damping)
        n = self.n_joints
        phi, phid = x[:, :n, 0], x[:, n:, 0]
        dphi, dphid = x[:, :n, 1:], x[:, n:, 1:]
        force, dforce = generalised_force[..., 0], generalised_force[..., 1:]
        delta = phi[:, :, None] - phi[:, None, :]
        d_cos = self.D * np.cos(delta)  # the inertia matrix H
        d_sin = self.D * np.sin(delta)
        phid_sq = phid * phid
        cos_phi = np.cos(phi)
        # Values (as in absolute_state_derivative).
        rhs = force - (d_sin @ phid_sq[..., None])[..., 0] - self.gravity_moment * cos_phi
        # Tangents. With dDelta_kl = dphi_k - dphi_l:
        #   d(V)_k = sum_l Dc_kl dDelta_kl phid_l^2 + 2 Ds_kl phid_l dphid_l
        #   d(H)_kl = -Ds_kl dDelta_kl,   d(g G cos phi) = -g G sin(phi) dphi
        d_rhs = (
            dforce
            - (d_cos @ phid_sq[..., None]) * dphi
            + d_cos @ (phid_sq[..., None] * dphi)
            - 2.0 * (d_sin @ (phid[..., None] * dphid))
            + (self.gravity_moment * np.sin(phi))[..., None] * dphi
        )
        if damping is not None:
            rhs = rhs - (damping @ phid[..., None])[..., 0]
            d_rhs = d_rhs - damping @ dphid
        if stiffness is not None:
            rhs = rhs - (stiffness @ phi[..., None])[..., 0]
            d_rhs = d_rhs - stiffness @ dphi
        inverse = np.linalg.inv(d_cos)
        phidd = (inverse @ rhs[..., None])[..., 0]
        # d(phidd) = H^-1 (d_rhs - dH phidd), with
        # (dH phidd)_k = -(Ds phidd)_k dphi_k + (Ds (phidd o dphi))_k
        dh_phidd = -(d_sin @ phidd[..., None]) * dphi + d_sin @ (phidd[..., None] * dphi)
        d_phidd = inverse @ (d_rhs - dh_phidd)
        value = np.concatenate([phid, phidd], axis=-1)[..., None]
        tangent = np.concatenate([dphid, d_phidd], axis=-2)
        return np.concatenate([value, tangent], axis=-1)

    def _damping_with(self, feedback_damping: NDArray | None) -> NDArray | None:
        """The absolute-rate damping matrix (n_s, n, n) with the feedback's added, or None."""
        if feedback_damping is None:
            return self.damping_abs
        return feedback_damping if self.damping_abs is None else self.damping_abs + feedback_damping

    @staticmethod
    def generalised_torque(tau: NDArray) -> NDArray:
        """Q_k = tau_k - tau_(k+1) (tau_n = 0): joint torques as forces conjugate to phi."""
        q = np.array(tau, copy=True)
        q[..., :-1] -= tau[..., 1:]
        return q

    @staticmethod
    def to_absolute(x: NDArray) -> NDArray:
        """[q, qd] (..., 2n) in relative angles -> [phi, phidot] in absolute angles."""
        n = x.shape[-1] // 2
        return np.concatenate([np.cumsum(x[..., :n], -1), np.cumsum(x[..., n:], -1)], axis=-1)

    @staticmethod
    def to_relative(x: NDArray) -> NDArray:
        """[phi, phidot] (..., 2n) in absolute angles -> [q, qd] in relative angles."""
        n = x.shape[-1] // 2
        rel = np.array(x, copy=True)
        rel[..., 1:n] -= x[..., : n - 1]
        rel[..., n + 1 :] -= x[..., n : 2 * n - 1]
        return rel

    def state_derivative(self, x: NDArray, tau: NDArray) -> NDArray:
        """d/dt of the state x = [q, qd], shape (..., n_s, 2n)."""
        n = self.n_joints
        q, qd = x[..., :n], x[..., n:]
        return np.concatenate([qd, self.acceleration(q, qd, tau)], axis=-1)

    # ------------------------------------------------------------------ relative-angle forms
    def mass_matrix(self, q: NDArray) -> NDArray:
        """M(q) of eq. (1) in relative angles, (..., n_s, n, n): M = S^T H(phi) S."""
        phi = np.cumsum(q, axis=-1)
        h = self.D * np.cos(phi[..., :, None] - phi[..., None, :])
        # S[k, j] = 1 for k >= j: M = S^T H S is a reversed cumulative sum over both axes.
        m = np.flip(np.cumsum(np.flip(h, axis=-1), axis=-1), axis=-1)
        return np.flip(np.cumsum(np.flip(m, axis=-2), axis=-2), axis=-2)

    def energy(self, x: NDArray) -> NDArray:
        """Total mechanical energy T + V [J], shape (..., n_s), of states x (..., n_s, 2n)."""
        n = self.n_joints
        phi = np.cumsum(x[..., :n], axis=-1)
        phid = np.cumsum(x[..., n:], axis=-1)
        h = self.D * np.cos(phi[..., :, None] - phi[..., None, :])
        kinetic = 0.5 * np.einsum("...k,...kl,...l->...", phid, h, phid)
        potential = np.sum(self.gravity_moment * np.sin(phi), axis=-1)
        return kinetic + potential

    def inverse_dynamics(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        """Torques tau [N m] (..., n_s, n) that produce qdd at (q, qd): the left side of eq. (1)."""
        phi = np.cumsum(q, axis=-1)
        phid = np.cumsum(qd, axis=-1)
        phidd = np.cumsum(qdd, axis=-1)
        delta = phi[..., :, None] - phi[..., None, :]
        generalised = (
            np.einsum("...kl,...l->...k", self.D * np.cos(delta), phidd)
            + np.einsum("...kl,...l->...k", self.D * np.sin(delta), phid * phid)
            + self.gravity_moment * np.cos(phi)
        )
        # Q_k = u_k - u_{k+1}  =>  u_k = sum_{j >= k} Q_j (reverse cumulative sum).
        net = np.flip(np.cumsum(np.flip(generalised, axis=-1), axis=-1), axis=-1)
        return net + self.damping * qd
