"""Batched rigid-body dynamics of spatial robots (Pinocchio) with forward sensitivities.

Notation (`motionuq.models.base`): n_s robots (one `pin.Model` and `pin.Data` per sample:
the samples differ in their inertias, the kinematics is shared), n planned joints, state
x = [q, qd] (n_s, 2n). Each robot obeys

    M(q) qdd + h(q, qd) = tau_net,      tau_net = tau - b o qd   [- kp o q - kd o qd],   (1)

b the joint damping and (kp, kd) an optional joint feedback (`JointFeedback`). Pinocchio's
ABA gives qdd = ABA(q, qd, tau_net) and its analytic derivatives (`computeABADerivatives`:
dABA/dq, dABA/dqd at fixed tau, and dABA/dtau = M^-1), so the forward sensitivity of the
acceleration along a direction with tangents (dq, dqd, dtau) is

    d qdd = (dABA/dq - M^-1 diag(kp)) dq + (dABA/dqd - M^-1 diag(b + kd)) dqd + M^-1 dtau,

integrated with the state by the same fixed-step Runge-Kutta scheme, so the tangents are
the exact derivatives of the discrete trajectory. Pinocchio is not complex-step safe: all
derivatives here are analytic (real arithmetic).

Inverse dynamics tau = RNEA(q, qd, qdd) + b o qd, with Jacobians from
`computeRNEADerivatives`: d tau = dRNEA/dq dq + (dRNEA/dqd + diag(b)) dqd + M dqdd.

Geometry (`motionuq.models.urdf.robot.Chain`): the collision-sphere centres and the tip
are points fixed to the chain's joints, placed by numpy forward kinematics vectorised
over samples and times; their tangents are the point Jacobians times dq.

Cost. The work per stage is one Pinocchio call per sample (a few microseconds for a
7-joint arm), then a handful of batched numpy products over the samples; every buffer
is allocated once per `motion`.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.models.base import JointFeedback
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.urdf.robot import Chain, Robot, RobotBatch


class UrdfMotion:
    """The integrated batch on the grid from the raw states (n_t, n_s, 2n, n_col)."""

    def __init__(self, raw: NDArray, chain: Chain, n_points: int) -> None:
        self._raw = raw
        self._chain = chain
        self._n_points = n_points

    @cached_property
    def states(self) -> Dual:
        """[q, qd] (n_s, n_t, 2n) with tangents (n_s, n_t, 2n, n_dir) or None."""
        per_sample = np.moveaxis(self._raw, 1, 0)  # (n_s, n_t, 2n, n_col)
        value = np.ascontiguousarray(per_sample[..., 0])
        if per_sample.shape[-1] == 1:
            return Dual(value)
        return Dual(value, np.ascontiguousarray(per_sample[..., 1:]))

    @cached_property
    def _geometry(self) -> tuple[Dual, Dual]:
        n = self._chain.n_joints
        states = self.states
        q = states.value[..., :n]
        dq = None if states.tangent is None else states.tangent[..., :n, :]
        return _locate(self._chain, self._n_points, q, dq)

    @property
    def points(self) -> Dual:
        """Collision-sphere centres (n_s, n_t, n_pts, 3) [m] with tangents (..., n_dir)."""
        return self._geometry[0]

    @property
    def tip(self) -> Dual:
        """The end-effector point (n_s, n_t, 3) [m] with tangents (..., n_dir)."""
        return self._geometry[1]


def _locate(chain: Chain, n_points: int, q: NDArray, dq: NDArray | None) -> tuple[Dual, Dual]:
    """Points (..., n_pts, 3) and tip (..., 3) of q (..., n), with tangents of dq (..., n,
    n_dir) when given."""
    located, jac = chain.locate(q, jacobian=dq is not None)
    if dq is None:
        return Dual(located[..., :n_points, :]), Dual(located[..., n_points, :])
    lead, k, n = located.shape[:-2], located.shape[-2], chain.n_joints
    n_dir = dq.shape[-1]
    # One (3k, n) @ (n, n_dir) product per pose.
    tangent = np.matmul(jac.reshape(*lead, 3 * k, n), dq).reshape(*lead, k, 3, n_dir)
    return (
        Dual(located[..., :n_points, :], tangent[..., :n_points, :, :]),
        Dual(located[..., n_points, :], tangent[..., n_points, :, :]),
    )


class UrdfSystems:
    """A batch of n_s realised robots (`RobotBatch`) behind the `Systems` interface."""

    def __init__(self, robot: Robot, batch: RobotBatch) -> None:
        self.robot = robot
        self.batch = batch
        self.models = batch.models
        self.datas = tuple(model.createData() for model in batch.models)
        self.damping = np.asarray(batch.damping, dtype=float)  # (n_s, n)
        self._x0 = np.asarray(batch.x0, dtype=float)

    def __getstate__(self) -> dict:
        """Pickled without the Pinocchio Data (workspaces, remade on loading)."""
        state = self.__dict__.copy()
        del state["datas"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.datas = tuple(model.createData() for model in self.models)

    @property
    def n_samples(self) -> int:
        return len(self.models)

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def x0(self) -> NDArray:
        """Initial states [q, qd] (n_s, 2n)."""
        return self._x0

    @property
    def radii(self) -> NDArray:
        """Collision-sphere radii (n_pts,) [m], in the order of the points."""
        return self.robot.radii

    # ------------------------------------------------------------------ forward dynamics
    def motion(
        self,
        integrator: FixedStepIntegrator,
        torque: NDArray,
        feedback: JointFeedback | None = None,
    ) -> UrdfMotion:
        """Integrate every robot from x0 under torques (n_steps, n_stages, n, n_col) at the
        stage times (column 0 the torque, 1.. its tangents), open loop or with feedback
        (module docstring, eq. 1). Raises SimulationError when a state (or a tangent)
        stops being finite."""
        torque = np.asarray(torque, dtype=float)
        n_s, n = self.n_samples, self.n_joints
        n_col = torque.shape[-1]
        kp = None if feedback is None else np.asarray(feedback.kp, dtype=float)
        rate = self.damping if feedback is None else self.damping + feedback.kd
        if n_col == 1:
            rhs = self._values_rhs(kp, rate)
            raw = integrator.integrate(rhs, self._x0, torque[..., 0])[..., None]
        else:
            # The state (n_s, 2n, n_col) travels flattened to (n_s, 2n n_col), so the
            # integrator's non-finite check names the sample (its second-to-last axis).
            y0 = np.zeros((n_s, 2 * n, n_col))
            y0[..., 0] = self._x0
            rhs = self._tangents_rhs(kp, rate, n_col)
            flat = integrator.integrate(rhs, y0.reshape(n_s, -1), torque)
            raw = flat.reshape(flat.shape[0], n_s, 2 * n, n_col)
        return UrdfMotion(raw, self.robot.chain, self.robot.n_points)

    def _values_rhs(self, kp: NDArray | None, rate: NDArray):
        """x' of states x (n_s, 2n) under torques u (n,) (eq. 1)."""
        n = self.n_joints
        out = np.empty((self.n_samples, 2 * n))
        pairs = tuple(zip(self.models, self.datas, strict=True))
        aba = pin.aba

        acc = out[:, n:]
        net = np.empty((self.n_samples, n))

        def rhs(x: NDArray, u: NDArray) -> NDArray:
            x = np.ascontiguousarray(x)  # (a no-op for the integrator's stage states)
            q, v = x[:, :n], x[:, n:]  # rows: contiguous vectors for Pinocchio
            np.multiply(rate, v, out=net)
            np.subtract(u, net, out=net)
            if kp is not None:
                np.subtract(net, kp * q, out=net)
            out[:, :n] = v
            for s, (model, data) in enumerate(pairs):
                acc[s] = aba(model, data, q[s], v[s], net[s])
            return out

        return rhs

    def _tangents_rhs(self, kp: NDArray | None, rate: NDArray, n_col: int):
        """The forward sensitivity system: x (n_s, 2n n_col) flattened from (n_s, 2n,
        n_col), torques u (n, n_col); returns the same layout (module docstring)."""
        n, n_s = self.n_joints, self.n_samples
        n_dir = n_col - 1
        out = np.empty((n_s, 2 * n, n_col))
        d_acc = np.empty((n_s, n, n_dir))
        d_torque = np.empty((n_s, n, n_dir))
        # [dqdd/dq | dqdd/dqd] side by side (n_s, n, 2n): one product with the state's
        # tangent rows [dq; dqd] (n_s, 2n, n_dir) as they lie in x.
        jac = np.empty((n_s, n, 2 * n))
        minv = np.empty((n_s, n, n))
        scaled = np.empty((n_s, n, n))
        pairs = tuple(zip(self.models, self.datas, strict=True))
        # Views into every Data's buffers, which computeABADerivatives fills in place; one
        # concatenate per buffer gathers them (cheaper than a copy per sample).
        derivatives = pin.computeABADerivatives
        for model, data in pairs:
            zero = np.zeros(n)
            derivatives(model, data, zero, zero, zero)
        ddq_views = [data.ddq for _, data in pairs]
        dq_views = [data.ddq_dq for _, data in pairs]
        dv_views = [data.ddq_dv for _, data in pairs]
        minv_views = [data.Minv for _, data in pairs]
        acc = out[:, n:, 0]
        jac_rows = jac.reshape(n_s * n, 2 * n)  # a view: jac is contiguous
        jac_q_rows, jac_v_rows = jac_rows[:, :n], jac_rows[:, n:]
        minv_rows = minv.reshape(n_s * n, n)
        d_torque_rows = d_torque.reshape(n_s * n, n_dir)
        jac_q, jac_v = jac[:, :, :n], jac[:, :, n:]
        rate_columns = rate[:, None, :]  # scales the columns of M^-1
        kp_columns = None if kp is None else kp[None, None, :]
        state = np.empty((n_s, 2 * n))  # the value columns, contiguous rows for Pinocchio
        q, v = state[:, :n], state[:, n:]
        net = np.empty((n_s, n))

        def rhs(x_flat: NDArray, u: NDArray) -> NDArray:
            x = x_flat.reshape(n_s, 2 * n, n_col)
            np.copyto(state, x[:, :, 0])
            np.multiply(rate, v, out=net)
            np.subtract(u[:, 0], net, out=net)
            if kp is not None:
                np.subtract(net, kp * q, out=net)
            for s, (model, data) in enumerate(pairs):
                derivatives(model, data, q[s], v[s], net[s])
            np.concatenate(dq_views, out=jac_q_rows)
            np.concatenate(dv_views, out=jac_v_rows)
            np.concatenate(minv_views, out=minv_rows)
            acc[:] = ddq_views
            # Fold the damping and the feedback into the state Jacobians.
            np.multiply(minv, rate_columns, out=scaled)
            np.subtract(jac_v, scaled, out=jac_v)
            if kp_columns is not None:
                np.multiply(minv, kp_columns, out=scaled)
                np.subtract(jac_q, scaled, out=jac_q)
            np.matmul(jac, x[:, :, 1:], out=d_acc)
            # The torque tangents are the same for every sample: one (n_s n, n) gemm.
            np.matmul(minv_rows, u[:, 1:], out=d_torque_rows)
            np.add(d_acc, d_torque, out=out[:, n:, 1:])
            out[:, :n] = x[:, n:]
            return out.reshape(n_s, -1)

        return rhs

    def state_derivative(self, x: NDArray, tau: NDArray) -> NDArray:
        """dx/dt (n_s, 2n) of states x (n_s, 2n) under torques tau broadcastable to (n_s, n)
        (eq. 1 without feedback: Pinocchio's ABA)."""
        n = self.n_joints
        x = np.asarray(x, dtype=float)
        q = np.ascontiguousarray(x[:, :n])
        v = np.ascontiguousarray(x[:, n:])
        net = np.broadcast_to(tau, v.shape) - self.damping * v
        out = np.empty_like(x)
        out[:, :n] = v
        for s, (model, data) in enumerate(zip(self.models, self.datas, strict=True)):
            out[s, n:] = pin.aba(model, data, q[s], v[s], net[s])
        return out

    # ------------------------------------------------------------------ inverse dynamics
    def _per_sample(self, *arrays: NDArray) -> tuple[NDArray, ...]:
        """Arrays (..., n_s, n) as contiguous (N, n_s, n), N the product of the leading axes."""
        shape = np.broadcast_shapes(*(np.shape(a) for a in arrays))
        if shape[-2:] != (self.n_samples, self.n_joints):
            raise ValueError(
                f"expected (..., {self.n_samples}, {self.n_joints}) joint arrays, got {shape}"
            )
        return tuple(
            np.ascontiguousarray(np.broadcast_to(a, shape), dtype=float).reshape(
                -1, self.n_samples, self.n_joints
            )
            for a in arrays
        )

    def inverse_dynamics(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        """Torques tau (..., n_s, n) [N m] that give qdd at (q, qd), each (..., n_s, n)."""
        shape = np.broadcast_shapes(np.shape(q), np.shape(qd), np.shape(qdd))
        qf, vf, af = self._per_sample(q, qd, qdd)
        tau = np.empty_like(qf)
        for s, (model, data) in enumerate(zip(self.models, self.datas, strict=True)):
            for k in range(qf.shape[0]):
                tau[k, s] = pin.rnea(model, data, qf[k, s], vf[k, s], af[k, s])
        tau += self.damping * vf
        return tau.reshape(shape)

    def inverse_dynamics_jacobians(
        self, q: NDArray, qd: NDArray, qdd: NDArray
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """tau (..., n_s, n) [N m] and its Jacobians d tau / d q, d tau / d qd, d tau / d qdd
        (..., n_s, n, n) (entry [..., i, k] = d tau_i / d x_k) of q, qd, qdd each (..., n_s,
        n): Pinocchio's analytic RNEA derivatives, the damping added to d tau / d qd."""
        shape = np.broadcast_shapes(np.shape(q), np.shape(qd), np.shape(qdd))
        qf, vf, af = self._per_sample(q, qd, qdd)
        n_points, n_s, n = qf.shape
        tau = np.empty_like(qf)
        j_q, j_qd, j_qdd = (np.empty((n_points, n_s, n, n)) for _ in range(3))
        for s, (model, data) in enumerate(zip(self.models, self.datas, strict=True)):
            for k in range(n_points):
                dq, dv, mass = pin.computeRNEADerivatives(model, data, qf[k, s], vf[k, s], af[k, s])
                tau[k, s] = data.tau
                j_q[k, s] = dq
                j_qd[k, s] = dv
                j_qdd[k, s] = mass
        tau += self.damping * vf
        j_qd[..., np.arange(n), np.arange(n)] += self.damping
        square = (*shape, n)
        return tau.reshape(shape), j_q.reshape(square), j_qd.reshape(square), j_qdd.reshape(square)

    def inverse_dynamics_dual(self, q: Dual, qd: Dual, qdd: Dual) -> Dual:
        """`inverse_dynamics` with tangents: values (..., n_s, n), tangents (..., n_s, n,
        n_dir) of q, qd, qdd in (None: zero), tau and its tangents out, by the chain rule
        through `inverse_dynamics_jacobians`."""
        tangents = [v.tangent for v in (q, qd, qdd)]
        if all(t is None for t in tangents):
            return Dual(self.inverse_dynamics(q.value, qd.value, qdd.value))
        tau, *jacobians = self.inverse_dynamics_jacobians(q.value, qd.value, qdd.value)
        d_tau = None
        for jac, tangent in zip(jacobians, tangents, strict=True):
            if tangent is not None:
                part = jac @ tangent
                d_tau = part if d_tau is None else d_tau + part
        return Dual(tau, d_tau)

    # ------------------------------------------------------------------ geometry
    def geometry_dual(self, q: Dual) -> tuple[Dual, Dual]:
        """Points (n_s, ..., n_pts, 3[, n_dir]) and tip (n_s, ..., 3[, n_dir]) of joint
        angles q (n_s, ..., n) with tangents (n_s, ..., n, n_dir) (the chain's Jacobians)."""
        return _locate(self.robot.chain, self.robot.n_points, np.asarray(q.value), q.tangent)

    def points(self, q: NDArray) -> NDArray:
        """Collision-sphere centres (n_s, ..., n_pts, 3) [m] of joint angles q (n_s, ..., n)."""
        located, _ = self.robot.chain.locate(q)
        return located[..., : self.robot.n_points, :]

    def tip(self, q: NDArray) -> NDArray:
        """The end-effector point (n_s, ..., 3) [m] of joint angles q (n_s, ..., n)."""
        located, _ = self.robot.chain.locate(q)
        return located[..., self.robot.n_points, :]
