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
over samples and times; their tangents are the point Jacobians times dq, summed joint by
joint (`Chain.locate_dual`).

Cost. `motion` runs the integrator's Runge-Kutta scheme itself (`_Stepper`): per stage one
compiled call forms the stage state and the net torques, one Pinocchio call per sample
(5.3 us for the 7-joint Panda: the floor, ~75 % of a stage of 15 robots with 42
directions), one compiled call forms the slopes and their tangents, reading Pinocchio's
results in place in every Data (`_Buffers`). Every buffer is allocated once per
`motion`. The inverse dynamics evaluate each distinct point once (`UrdfSystems._at_points`).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pinocchio as pin
from numba import carray, njit, types
from numba.extending import intrinsic
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.models.base import JointFeedback
from motionuq.models.implicit import is_linearly_implicit
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.reference import TabulatedLaw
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
    n_dir) when given (`Chain.locate_dual`)."""
    if dq is None:
        located, _ = chain.locate(q)
        return Dual(located[..., :n_points, :]), Dual(located[..., n_points, :])
    located, tangent = chain.locate_dual(q, dq)
    return (
        Dual(located[..., :n_points, :], tangent[..., :n_points, :, :]),
        Dual(located[..., n_points, :], tangent[..., n_points, :, :]),
    )


class _Stepper:
    """One fixed-step integration of a batch (values, or values and tangents).

    The integrator's Runge-Kutta scheme, run here rather than through
    `FixedStepIntegrator.integrate` so that a stage costs one compiled call that forms the
    stage state and the net torques (`_stage_inputs`), one Pinocchio call per sample and
    one compiled call for the slopes (`_value_slopes`, `_tangent_slopes`), which reads
    Pinocchio's results where Pinocchio left them (`_Buffers`): no per-stage allocation,
    copy or numpy call. The arithmetic is the integrator's: x_stage = x + h sum_j a_sj k_j,
    x_next = x + h sum_j b_j k_j (the weighted sum first, then the step).

    Layout: the state (n_s, 2n, n_col), column 0 the value [q, qd], columns 1.. its
    tangents; slopes (n_stages, n_s, 2n, n_col)."""

    def __init__(
        self, systems: UrdfSystems, integrator: FixedStepIntegrator, kp: NDArray, rate: NDArray
    ) -> None:
        self.systems = systems
        self.integrator = integrator
        self.kp = kp
        self.rate = rate
        n_s, n = systems.n_samples, systems.n_joints
        self.q = np.zeros((n_s, n))
        self.v = np.zeros((n_s, n))
        self.net = np.zeros((n_s, n))
        # Rows of q, v, net as views made once: Pinocchio reads them in place.
        self.calls = tuple(
            (model, data, self.q[s], self.v[s], self.net[s])
            for s, (model, data) in enumerate(zip(systems.models, systems.datas, strict=True))
        )

    def run(self, torque: NDArray) -> NDArray:
        """The states (and tangents) at the grid times, (n_t, n_s, 2n, n_col)."""
        systems, integrator = self.systems, self.integrator
        tableau = integrator.tableau
        n_s, n = systems.n_samples, systems.n_joints
        n_col = torque.shape[-1]
        n_stages = tableau.n_stages
        x = np.zeros((n_s, 2 * n, n_col))
        x[:, :, 0] = systems.x0
        stage = np.empty_like(x)
        slopes = np.empty((n_stages, n_s, 2 * n, n_col))
        total = np.empty(x.size)
        flat_x, flat_slopes = x.reshape(-1), slopes.reshape(n_stages, -1)  # views
        grid_index = integrator.grid_index
        out = np.empty((len(integrator.grid), n_s, 2 * n, n_col))
        out[0] = x
        next_out = 1
        a = np.ascontiguousarray(tableau.a)
        b = np.ascontiguousarray(tableau.b)
        slope, buffers = self._tangent_slope() if n_col > 1 else self._value_slope()
        q, v, net, kp, rate = self.q, self.v, self.net, self.kp, self.rate
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for step, h in enumerate(integrator.steps):
                inputs = torque[step]
                for s in range(n_stages):
                    _stage_inputs(x, slopes, a[s], h, s, stage, total, inputs[s], kp, rate,
                                  q, v, net)  # fmt: skip
                    slope(stage, inputs[s], slopes[s])
                _combine(flat_x, flat_slopes, b, h, n_stages, flat_x, total)
                while next_out < len(grid_index) and grid_index[next_out] == step + 1:
                    out[next_out] = x
                    next_out += 1
        buffers.check()
        if not np.all(np.isfinite(out[-1])):
            integrator.raise_non_finite(out.reshape(len(out), n_s, -1))
        return out

    def _value_slope(self):
        """slope(stage, u, out): x' of the stage states by `pin.aba` (eq. 1)."""
        aba = pin.aba
        calls = self.calls
        for model, data, q, v, net in calls:  # Data buffers sized before their addresses
            aba(model, data, q, v, net)
        buffers = _Buffers(calls, ("ddq",))

        def slope(stage: NDArray, u: NDArray, out: NDArray) -> None:
            for model, data, q, v, net in calls:
                aba(model, data, q, v, net)
            _value_slopes(stage, buffers.addresses, buffers.strides, out)

        return slope, buffers

    def _tangent_slope(self):
        """slope(stage, u, out): x' of the stage states and of their tangents by
        `pin.computeABADerivatives` (module docstring)."""
        derivatives = pin.computeABADerivatives
        calls = self.calls
        for model, data, q, v, net in calls:
            derivatives(model, data, q, v, net)
        buffers = _Buffers(calls, ("ddq", "ddq_dq", "ddq_dv", "Minv"))
        kp, rate = self.kp, self.rate

        def slope(stage: NDArray, u: NDArray, out: NDArray) -> None:
            for model, data, q, v, net in calls:
                derivatives(model, data, q, v, net)
            _tangent_slopes(stage, u, buffers.addresses, buffers.strides, kp, rate, out)

        return slope, buffers


class _Buffers:
    """Where Pinocchio leaves its results: the addresses (n_s, k) and element strides
    (n_s, k, 2) of the named arrays of every Data of `calls` (the first name a vector (n,),
    the others matrices (n, n)), read in place by compiled code instead of being copied
    out one numpy call per array and sample.

    The arrays are numpy views onto the Data's own Eigen storage, which Pinocchio sizes
    when the Data is made and never moves while the Data lives (the Stepper holds the
    Data objects); `check` confirms after an integration that nothing moved."""

    def __init__(self, calls: tuple, names: tuple[str, ...]) -> None:
        self._datas = tuple(data for _, data, *_ in calls)
        self._names = names
        n = calls[0][2].shape[0]
        self.addresses = np.empty((len(calls), len(names)), dtype=np.intp)
        self.strides = np.zeros((len(calls), len(names), 2), dtype=np.intp)
        for s, data in enumerate(self._datas):
            for k, name in enumerate(names):
                view = getattr(data, name)
                expected = (n,) if k == 0 else (n, n)
                if view.dtype != np.float64 or view.shape != expected:
                    raise RuntimeError(f"Pinocchio's data.{name} is {view.dtype} {view.shape}")
                self.addresses[s, k] = view.ctypes.data
                self.strides[s, k, : view.ndim] = np.array(view.strides) // view.itemsize

    def check(self) -> None:
        """RuntimeError if Pinocchio moved a buffer (it never has: a safety net)."""
        for s, data in enumerate(self._datas):
            for k, name in enumerate(self._names):
                if getattr(data, name).ctypes.data != self.addresses[s, k]:
                    raise RuntimeError(f"Pinocchio moved data.{name} during an integration")


@intrinsic
def _pointer(typingctx, address):
    """The float64 pointer at an integer address (for `numba.carray`)."""
    signature = types.CPointer(types.float64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return signature, codegen


@njit(cache=True)
def _read(address, strides, n):
    """A flat view of the (n,) vector or (n, n) matrix at address whose element (i, k)
    lies at i strides[0] + k strides[1] (strides[1] = 0 for a vector)."""
    extent = 1 + (n - 1) * (strides[0] + strides[1]) if n > 0 else 0
    return carray(_pointer(address), (extent,))


@njit(cache=True)
def _combine(x, slopes, weights, h, n_prev, out, total):
    """out = x + h sum_{j < n_prev} weights[j] slopes[j], the arrays (n_s, 2n, n_col) seen
    flat (C-contiguous): x (m,), slopes (n_stages, m), out (m,), which may be x itself;
    total (m,) scratch. The weighted sum first, then the step, as the integrator does."""
    m = x.size
    for e in range(m):
        total[e] = 0.0
    for j in range(n_prev):
        w = weights[j]
        if w != 0.0:
            row = slopes[j]
            for e in range(m):
                total[e] += w * row[e]
    for e in range(m):
        out[e] = x[e] + h * total[e]


@njit(cache=True)
def _stage_inputs(x, slopes, weights, h, n_prev, stage, total, u, kp, rate, q, v, net):
    """The stage state (`_combine`; stage (n_s, 2n, n_col)) and, as contiguous rows for
    Pinocchio, its joint angles q, rates v and the net torques net = u - rate o v - kp o q
    (eq. 1), each (n_s, n)."""
    n_s, n = q.shape
    _combine(x.reshape(-1), slopes.reshape(slopes.shape[0], -1), weights, h, n_prev,
             stage.reshape(-1), total)  # fmt: skip
    for s in range(n_s):
        for i in range(n):
            q[s, i] = stage[s, i, 0]
            v[s, i] = stage[s, n + i, 0]
            net[s, i] = u[i, 0] - rate[s, i] * v[s, i] - kp[i] * q[s, i]


@njit(cache=True)
def _value_slopes(stage, addresses, strides, out):
    """out = [qd, qdd] (n_s, 2n, 1) of the stage, qdd read from every Data (`_Buffers`)."""
    n_s, n_x, _ = stage.shape
    n = n_x // 2
    for s in range(n_s):
        acc = _read(addresses[s, 0], strides[s, 0], n)
        step = strides[s, 0, 0]
        for i in range(n):
            out[s, i, 0] = stage[s, n + i, 0]
            out[s, n + i, 0] = acc[i * step]


@njit(cache=True)
def _tangent_slopes(stage, u, addresses, strides, kp, rate, out):
    """out (n_s, 2n, n_col): [qd, qdd] and their tangents,

        d qd' = d qd,   d qdd = (dABA/dq - M^-1 Kp) dq + (dABA/dqd - M^-1 diag(rate)) dqd
                                + M^-1 du,

    with qdd (n,), dABA/dq, dABA/dqd and M^-1 (n, n) read from every sample's Data
    (`_Buffers`: columns 0..3 of addresses); u (n, n_col) the drive and its tangents."""
    n_s, n_x, n_col = stage.shape
    n = n_x // 2
    for s in range(n_s):
        acc = _read(addresses[s, 0], strides[s, 0], n)
        jac_q = _read(addresses[s, 1], strides[s, 1], n)
        jac_v = _read(addresses[s, 2], strides[s, 2], n)
        minv = _read(addresses[s, 3], strides[s, 3], n)
        step = strides[s, 0, 0]
        rq, cq = strides[s, 1, 0], strides[s, 1, 1]
        rv, cv = strides[s, 2, 0], strides[s, 2, 1]
        rm, cm = strides[s, 3, 0], strides[s, 3, 1]
        for i in range(n):
            for c in range(n_col):
                out[s, i, c] = stage[s, n + i, c]
        for i in range(n):
            target = out[s, n + i]
            target[0] = acc[i * step]
            for c in range(1, n_col):
                target[c] = 0.0
            for k in range(n):
                m = minv[i * rm + k * cm]
                along_q = jac_q[i * rq + k * cq] - m * kp[k]
                along_v = jac_v[i * rv + k * cv] - m * rate[s, k]
                dq = stage[s, k]
                dv = stage[s, n + k]
                du = u[k]
                for c in range(1, n_col):
                    target[c] += along_q * dq[c] + along_v * dv[c] + m * du[c]


class _ImplicitStepper(_Stepper):
    """One linearly implicit integration of a batch (`motionuq.models.implicit`, eq. 1):
    per stage one compiled call forms the stage state, w, p and the net torques
    (`_w_stage_inputs`), one Pinocchio call per sample runs the armatured model (M + A,
    A = h gamma D + (h gamma)^2 Kp: copies of the samples' models, `UrdfSystems._implicit`,
    whose armature is rewritten whenever the step length changes), one compiled call forms
    the slopes and their tangents (`_w_value_slopes`, `_w_tangent_slopes`). Layout as
    `_Stepper`."""

    def __init__(self, systems, integrator, kp, rate) -> None:
        super().__init__(systems, integrator, kp, rate)
        models, datas, armatures, base = systems._implicit()
        self.armatures = armatures  # held: the addresses below point into them
        self.armature_addresses = np.array([v.ctypes.data for v in armatures], dtype=np.intp)
        self.base = base
        self.calls = tuple(
            (model, data, self.q[s], self.v[s], self.net[s])
            for s, (model, data) in enumerate(zip(models, datas, strict=True))
        )

    def _set_armature(self, h: float) -> None:
        """armature = base + hg rate + hg^2 kp in every copy (eq. 1, hg = h gamma), written
        in place by one compiled call."""
        hg = h * self.integrator.tableau.gamma
        _write_armature(self.armature_addresses, self.base, self.rate, self.kp, hg)

    def run(self, torque: NDArray) -> NDArray:
        """The states (and tangents) at the grid times, (n_t, n_s, 2n, n_col)."""
        systems, integrator = self.systems, self.integrator
        tableau = integrator.tableau
        n_s, n = systems.n_samples, systems.n_joints
        n_col = torque.shape[-1]
        n_stages = tableau.n_stages
        x = np.zeros((n_s, 2 * n, n_col))
        x[:, :, 0] = systems.x0
        stage = np.empty_like(x)
        combined = np.empty_like(x)
        w = np.empty((n_s, n, n_col))
        p = np.empty((n_s, n, n_col))
        slopes = np.empty((n_stages, n_s, 2 * n, n_col))
        total = np.empty(x.size)
        flat_x, flat_slopes = x.reshape(-1), slopes.reshape(n_stages, -1)  # views
        grid_index = integrator.grid_index
        out = np.empty((len(integrator.grid), n_s, 2 * n, n_col))
        out[0] = x
        next_out = 1
        alpha = np.ascontiguousarray(tableau.alpha)
        gamma_off = np.ascontiguousarray(tableau.gamma_off)
        b = np.ascontiguousarray(tableau.b)
        gamma = tableau.gamma
        derivatives = pin.computeABADerivatives if n_col > 1 else pin.aba
        calls = self.calls
        self._set_armature(float(integrator.steps[0]))
        for model, data, q, v, net in calls:  # Data buffers sized before their addresses
            pin.computeABADerivatives(model, data, q, v, net)
        names = ("ddq", "ddq_dq", "ddq_dv", "Minv") if n_col > 1 else ("ddq",)
        buffers = _Buffers(calls, names)
        q, v, net, kp, rate = self.q, self.v, self.net, self.kp, self.rate
        last = np.nan
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for step, h in enumerate(integrator.steps):
                if h != last:
                    self._set_armature(float(h))
                    last = h
                hg = h * gamma
                inputs = torque[step]
                for s in range(n_stages):
                    _w_stage_inputs(x, slopes, alpha[s], gamma_off[s], h, hg, s, stage, combined,
                                    total, w, p, inputs[s], kp, rate, q, v, net)  # fmt: skip
                    for model, data, qs, vs, nets in calls:
                        derivatives(model, data, qs, vs, nets)
                    if n_col > 1:
                        _w_tangent_slopes(stage, w, p, inputs[s], hg, buffers.addresses,
                                          buffers.strides, kp, rate, slopes[s])  # fmt: skip
                    else:
                        _w_value_slopes(w, hg, buffers.addresses, buffers.strides, slopes[s])
                _combine(flat_x, flat_slopes, b, h, n_stages, flat_x, total)
                while next_out < len(grid_index) and grid_index[next_out] == step + 1:
                    out[next_out] = x
                    next_out += 1
        buffers.check()
        if not np.all(np.isfinite(out[-1])):
            integrator.raise_non_finite(out.reshape(len(out), n_s, -1))
        return out


@njit(cache=True)
def _write_armature(addresses, base, rate, kp, hg):
    """The armature vector (n,) at each address: base[s] + hg rate[s] + hg^2 kp."""
    n_s, n = base.shape
    for s in range(n_s):
        target = carray(_pointer(addresses[s]), (n,))
        for i in range(n):
            target[i] = base[s, i] + hg * rate[s, i] + hg * hg * kp[i]


@njit(cache=True)
def _w_stage_inputs(x, slopes, alpha, gamma_off, h, hg, n_prev, stage, combined, total, w, p,
                    u, kp, rate, q, v, net):  # fmt: skip
    """The W-method's stage (`motionuq.models.implicit`, eq. 1), every column: the stage
    state stage = x + h sum_j alpha_j k_j, combined = sum_j gamma_j k_j, w = v_stage + h
    combined_v, p = q_stage + h combined_q + hg w (each (n_s, n, n_col)); and as rows for
    Pinocchio q, v of the stage and the net torques net = u - rate o w - kp o p (n_s, n)."""
    n_s, n = q.shape
    n_col = x.shape[2]
    flat_slopes = slopes.reshape(slopes.shape[0], -1)
    _combine(x.reshape(-1), flat_slopes, alpha, h, n_prev, stage.reshape(-1), total)
    flat = combined.reshape(-1)
    for e in range(flat.size):
        flat[e] = 0.0
    for j in range(n_prev):
        weight = gamma_off[j]
        if weight != 0.0:
            row = flat_slopes[j]
            for e in range(flat.size):
                flat[e] += weight * row[e]
    for s in range(n_s):
        for i in range(n):
            for c in range(n_col):
                rate_value = stage[s, n + i, c] + h * combined[s, n + i, c]
                w[s, i, c] = rate_value
                p[s, i, c] = stage[s, i, c] + h * combined[s, i, c] + hg * rate_value
            q[s, i] = stage[s, i, 0]
            v[s, i] = stage[s, n + i, 0]
            net[s, i] = u[i, 0] - rate[s, i] * w[s, i, 0] - kp[i] * p[s, i, 0]


@njit(cache=True)
def _w_value_slopes(w, hg, addresses, strides, out):
    """out = [kq, kv] (n_s, 2n, 1): kv the armatured ABA's ddq read from every Data,
    kq = w + hg kv (`motionuq.models.implicit`, eq. 1)."""
    n_s, n, _ = w.shape
    for s in range(n_s):
        acc = _read(addresses[s, 0], strides[s, 0], n)
        step = strides[s, 0, 0]
        for i in range(n):
            kv = acc[i * step]
            out[s, n + i, 0] = kv
            out[s, i, 0] = w[s, i, 0] + hg * kv


@njit(cache=True)
def _w_tangent_slopes(stage, w, p, u, hg, addresses, strides, kp, rate, out):
    """out (n_s, 2n, n_col): kv and its tangents

        d kv = dABA/dq dq + dABA/dv dv + (M + A)^-1 (du - rate o dw - kp o dp),

    dq, dv the stage state's tangents, and kq = w + hg kv, every column (`_tangent_slopes`'
    layout: ddq, ddq_dq, ddq_dv, Minv of the armatured model in every Data)."""
    n_s, n_x, n_col = stage.shape
    n = n_x // 2
    torque = np.empty((n, n_col))  # du - rate o dw - kp o dp of one sample
    for s in range(n_s):
        acc = _read(addresses[s, 0], strides[s, 0], n)
        jac_q = _read(addresses[s, 1], strides[s, 1], n)
        jac_v = _read(addresses[s, 2], strides[s, 2], n)
        minv = _read(addresses[s, 3], strides[s, 3], n)
        step = strides[s, 0, 0]
        rq, cq = strides[s, 1, 0], strides[s, 1, 1]
        rv, cv = strides[s, 2, 0], strides[s, 2, 1]
        rm, cm = strides[s, 3, 0], strides[s, 3, 1]
        for k in range(n):
            damp = rate[s, k]
            stiff = kp[k]
            for c in range(1, n_col):
                torque[k, c] = u[k, c] - damp * w[s, k, c] - stiff * p[s, k, c]
        for i in range(n):
            target = out[s, n + i]
            target[0] = acc[i * step]
            for c in range(1, n_col):
                target[c] = 0.0
            for k in range(n):
                m = minv[i * rm + k * cm]
                along_q = jac_q[i * rq + k * cq]
                along_v = jac_v[i * rv + k * cv]
                dq = stage[s, k]
                dv = stage[s, n + k]
                dtau = torque[k]
                for c in range(1, n_col):
                    target[c] += along_q * dq[c] + along_v * dv[c] + m * dtau[c]
        for i in range(n):
            for c in range(n_col):
                out[s, i, c] = w[s, i, c] + hg * out[s, n + i, c]


POOL_SIZE = 32
"""Data workspaces of the inverse dynamics (`UrdfSystems._at_points`): points per chunk."""


def _distinct_rows(rows: NDArray) -> tuple[NDArray, NDArray]:
    """The indices (U,) of the distinct rows of rows (N, m) (bit for bit), and for every
    row the position of its copy among them (N,): rows[distinct][inverse] == rows."""
    if len(rows) < 2:
        return np.arange(len(rows)), np.arange(len(rows))
    keys = np.ascontiguousarray(rows).view(np.dtype((np.void, rows.itemsize * rows.shape[1])))
    _, distinct, inverse = np.unique(keys.ravel(), return_index=True, return_inverse=True)
    return distinct, inverse.reshape(-1)


@njit(cache=True)
def _gather(addresses, strides, count, begin, vector, matrices):
    """Copy the arrays of `count` Data workspaces (`_Buffers`: column 0 a vector (n,),
    columns 1.. matrices (n, n)) to rows begin.. of vector (U, n) and matrices (m, U, n, n)."""
    n = vector.shape[1]
    for j in range(count):
        source = _read(addresses[j, 0], strides[j, 0], n)
        step = strides[j, 0, 0]
        for i in range(n):
            vector[begin + j, i] = source[i * step]
        for m in range(matrices.shape[0]):
            source = _read(addresses[j, m + 1], strides[j, m + 1], n)
            rows, columns = strides[j, m + 1, 0], strides[j, m + 1, 1]
            target = matrices[m, begin + j]
            for i in range(n):
                for k in range(n):
                    target[i, k] = source[i * rows + k * columns]


class UrdfSystems:
    """A batch of n_s realised robots (`RobotBatch`) behind the `Systems` interface."""

    integrates_per_sample = True
    """`_Stepper` runs every robot's stages on its own (`models.base.integrates_per_sample`)."""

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
        state.pop("_pools", None)
        state.pop("_implicit_copies", None)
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
        (module docstring, eq. 1), by the integrator's Runge-Kutta scheme on its steps.
        Raises SimulationError when a state (or a tangent) stops being finite."""
        torque = np.ascontiguousarray(torque, dtype=float)
        n = self.n_joints
        needed = (integrator.n_steps, integrator.tableau.n_stages, n)
        if (
            torque.ndim != 4
            or torque.shape[2] != n
            or torque.shape[0] < needed[0]
            or torque.shape[1] < needed[1]
        ):
            raise ValueError(f"expected torques {(*needed, 'n_col')}, got {torque.shape}")
        kp = np.zeros(n) if feedback is None else np.asarray(feedback.kp, dtype=float)
        rate = self.damping if feedback is None else self.damping + feedback.kd
        kind = _ImplicitStepper if is_linearly_implicit(integrator) else _Stepper
        stepper = kind(self, integrator, kp, np.ascontiguousarray(rate, dtype=float))
        raw = stepper.run(torque)
        return UrdfMotion(raw, self.robot.chain, self.robot.n_points)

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
        # One ABA a system, the rows iterated and the results written at once (the
        # reference integrator calls this ~46k times a Panda system: the loop's overhead
        # counts; the same calls, the same bits).
        out[:, n:] = [pin.aba(model, data, q_s, v_s, net_s) for model, data, q_s, v_s, net_s
                      in zip(self.models, self.datas, q, v, net, strict=True)]  # fmt: skip
        return out

    def reference_states(
        self, law: TabulatedLaw, grid: NDArray, rtol: float, atol: float
    ) -> NDArray | None:
        """Relative states (n_t, n_s, 2n) on grid (n_t,) [s] from x0 under the law, every robot
        by the compiled adaptive DOP853 (`models.reference_kernel`) on the compiled ABA
        (`reference_dynamics`); None when that does not cover the robot's joints. Raises
        SimulationError at the first system whose step fails."""
        run = self.reference_run(law, grid, rtol, atol)
        return None if run is None else run[0]

    def reference_run(
        self, law: TabulatedLaw, grid: NDArray, rtol: float, atol: float
    ) -> tuple[NDArray, NDArray] | None:
        """`reference_states` and the accepted steps (n_s,) of every system (None: not
        covered)."""
        from motionuq.models import reference_kernel
        from motionuq.models.urdf.reference_dynamics import urdf_arrays

        arrays = urdf_arrays(self.models, self.damping)
        if arrays is None:
            return None
        return reference_kernel.integrate(arrays, self.x0, law, grid, rtol, atol)

    def _implicit(self) -> tuple[tuple, tuple, tuple, NDArray]:
        """Copies of the samples' models and their Data for the linearly implicit stepper
        (which rewrites their armature: the originals stay as they are), views of the
        copies' armature vectors (n,) and the originals' armature (n_s, n), made on first use."""
        cached = self.__dict__.get("_implicit_copies")
        if cached is None:
            models = tuple(pin.Model(model) for model in self.models)
            datas = tuple(model.createData() for model in models)
            base = np.array([np.array(model.armature, dtype=float) for model in self.models])
            views = tuple(model.armature for model in models)
            for model, view in zip(models, views, strict=True):
                # Written in place by address (`_write_armature`): a contiguous float64
                # vector that is the model's own storage (a second view shares its address).
                if not (view.dtype == np.float64 and view.shape == (self.n_joints,)
                        and view.strides == (view.itemsize,)
                        and model.armature.ctypes.data == view.ctypes.data):  # fmt: skip
                    raise RuntimeError(f"Pinocchio's model.armature is {view.dtype} {view.shape}"
                                       " and not the model's storage")  # fmt: skip
            cached = self.__dict__["_implicit_copies"] = (models, datas, views, base)
        return cached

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
        (tau,) = self._at_points(pin.rnea, ("tau",), qf, vf, af)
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
        n = self.n_joints
        names = ("tau", "dtau_dq", "dtau_dv", "M")
        tau, j_q, j_qd, j_qdd = self._at_points(pin.computeRNEADerivatives, names, qf, vf, af)
        tau += self.damping * vf
        j_qd[..., np.arange(n), np.arange(n)] += self.damping
        square = (*shape, n)
        return tau.reshape(shape), j_q.reshape(square), j_qd.reshape(square), j_qdd.reshape(square)

    def _at_points(
        self, function, names: tuple[str, ...], q: NDArray, qd: NDArray, qdd: NDArray
    ) -> list[NDArray]:
        """function(model_s, data, q, qd, qdd) (a Pinocchio algorithm) at every point of
        q, qd, qdd (N, n_s, n); the Data arrays `names` it leaves, the first a vector (N,
        n_s, n), the others matrices (N, n_s, n, n).

        Only distinct points are evaluated (a closed-loop drive asks for the same path
        point at the coinciding stage times of consecutive steps, and twice at RK4's middle
        stages), in chunks over a pool of Data workspaces whose results one compiled call
        copies out (`_gather`) instead of one numpy copy per array and point."""
        n_points, n_s, n = q.shape
        pool, buffers = self._pool(names)
        size = len(pool)
        # Rows (sample, q, qd, qdd) of every point, sample-major.
        samples = np.repeat(np.arange(n_s, dtype=float), n_points)[:, None]
        rows = np.concatenate(
            [samples, *(np.swapaxes(a, 0, 1).reshape(-1, n) for a in (q, qd, qdd))], axis=1
        )
        distinct, inverse = _distinct_rows(rows)
        count = len(distinct)
        chosen = rows[distinct]
        models = [self.models[int(s)] for s in chosen[:, 0]]
        qs, vs, accs = (list(chosen[:, 1 + k * n : 1 + (k + 1) * n]) for k in range(3))
        vector = np.empty((count, n))
        matrices = np.empty((len(names) - 1, count, n, n))
        for begin in range(0, count, size):
            stop = min(count, begin + size)
            for data, model, a, b, c in zip(
                pool, models[begin:stop], qs[begin:stop], vs[begin:stop], accs[begin:stop],
                strict=False,
            ):  # fmt: skip
                function(model, data, a, b, c)
            _gather(buffers.addresses, buffers.strides, stop - begin, begin, vector, matrices)
        buffers.check()
        # Back to (N, n_s, ...): row s N + k of the rows is point k of sample s.
        vector = np.swapaxes(vector[inverse].reshape(n_s, n_points, n), 0, 1)
        matrices = np.swapaxes(matrices[:, inverse].reshape(-1, n_s, n_points, n, n), 1, 2)
        return [np.ascontiguousarray(vector), *np.ascontiguousarray(matrices)]

    def _pool(self, names: tuple[str, ...]) -> tuple[tuple, _Buffers]:
        """POOL_SIZE Data workspaces (any sample's model: they share the structure) and
        the addresses of their arrays `names`, made on first use."""
        pools = self.__dict__.setdefault("_pools", {})
        if names not in pools:
            model, n = self.models[0], self.n_joints
            datas = tuple(model.createData() for _ in range(POOL_SIZE))
            zero = np.zeros(n)
            calls = tuple((model, data, zero, zero, zero) for data in datas)
            for data in datas:  # every buffer sized before its address is taken
                pin.computeRNEADerivatives(model, data, zero, zero, zero)
            pools[names] = (datas, _Buffers(calls, names))
        return pools[names]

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
