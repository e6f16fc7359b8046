"""The inverse (joint-trajectory) formulation: a planned, deterministic joint path, uncertain
torques (the position-controlled robot of the paper's companion idea).

The decision spline is the joint path q(t) = sum_c B_c(t) P_c, P (n_ctrl, n_joints) [rad]
on the same clamped B-spline (`motionuq.nlp.splines.ClampedSpline`). For a clamped spline
of degree p with knots t_0 = ... = t_p = 0 and t_{n_ctrl} = ... = t_{n_ctrl+p} = t_f,

    q(0)  = P_0,            qd(0)  = p (P_1 - P_0) / (t_{p+1} - t_1),
    q(t_f) = P_{n-1},       qd(t_f) = p (P_{n-1} - P_{n-2}) / (t_{n+p-1} - t_{n-1})

(n = n_ctrl; the derivative of a B-spline is the B-spline of degree p - 1 on the inner
knots with control points p (P_{i+1} - P_i) / (t_{i+p+1} - t_{i+1}), and a clamped spline
takes its first and last control point at the ends). So the first two and the last two
control points are fixed by (q0, qd0) and (qf, qdf): the end conditions hold exactly for
every plan, and only the n_ctrl - 4 interior control points are decision variables
(n_dir = (n_ctrl - 4) n_joints, d = c * n_joints + j over the interior rows c).

A plan is still the full control points (n_ctrl, n_joints) (the result file's /solution);
`decision_of` and `plan_of` map it to and from the decision vector x (n_dir,).

Per collocation sample (one arm of the model per sample of the uncertain parameters), the
torques are the inverse dynamics tau(t; xi) = ID_xi(q, qd, qdd); the states are the
deterministic path, the same for every sample; the geometry points and the tip come from
the model (link lengths may be uncertain), the distances from the environment. Tangents
along the decision directions: the states' are the spline's design matrices, the torques'
and the points' by the complex step over all directions at once (the model's inverse
dynamics and kinematics are complex-step safe: exact to rounding), the distances' by the
environment's chain rule. Nothing is integrated.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import COMPLEX_STEP, Dual
from motionuq.models.base import ArmModel, Environment
from motionuq.nlp.formulation import SampleOutputs, SampleTangents, sample_systems
from motionuq.nlp.splines import ClampedSpline

N_FIXED = 4  # control points fixed by the end conditions: two at each end


def end_control_points(
    spline: ClampedSpline, q0: NDArray, qd0: NDArray, qf: NDArray, qdf: NDArray
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """P_0, P_1, P_{n-2}, P_{n-1} (each (n_joints,)) of the path with q(0) = q0, qd(0) = qd0,
    q(t_f) = qf and qd(t_f) = qdf (see the module docstring)."""
    p, n, t = spline.degree, spline.n_ctrl, spline.knots
    first = (t[p + 1] - t[1]) / p
    last = (t[n + p - 1] - t[n - 1]) / p
    q0, qd0, qf, qdf = (np.asarray(v, dtype=float) for v in (q0, qd0, qf, qdf))
    return q0, q0 + qd0 * first, qf - qdf * last, qf


class InverseFormulation:
    """A deterministic joint path through a batch of arms by inverse dynamics.

    model: the family of arms; spline: the joint-path spline (n_ctrl >= 5); theta (n_s,
    n_p): the samples of the uncertain parameters (n_p = 0 with n_s = 1 for the nominal
    arm); grid (n_t,) [s]; environment: what the arms must stay clear of; q0, qd0, qf, qdf
    (n,): the end conditions [rad, rad/s].
    """

    name = "inverse"
    integrator = None

    def __init__(
        self,
        model: ArmModel,
        spline: ClampedSpline,
        grid: NDArray,
        theta: NDArray,
        environment: Environment,
        q0: NDArray,
        qd0: NDArray,
        qf: NDArray,
        qdf: NDArray,
    ) -> None:
        if spline.n_ctrl <= N_FIXED or spline.degree < 2:
            raise ValueError("the inverse formulation needs degree >= 2 and >= 5 control points")
        self.model = model
        self.spline = spline
        self.grid = np.asarray(grid, dtype=float)
        self.theta, self.systems = sample_systems(model, theta)
        self.environment = environment
        self.ends = end_control_points(spline, q0, qd0, qf, qdf)
        # Design matrices of q, qd, qdd on the grid (n_t, n_ctrl), computed once.
        curve = spline.spline(np.eye(spline.n_ctrl))
        self.grid_design = spline.design_matrix(self.grid)
        self.rate_design = curve.derivative(1)(self.grid)
        self.acceleration_design = curve.derivative(2)(self.grid)

    @property
    def n_samples(self) -> int:
        return self.systems.n_samples

    @property
    def n_joints(self) -> int:
        return self.model.n_joints

    @property
    def n_free(self) -> int:
        """Interior (free) control points per joint."""
        return self.spline.n_ctrl - N_FIXED

    @property
    def n_directions(self) -> int:
        return self.n_free * self.n_joints

    # ------------------------------------------------------------------ plan <-> x
    def plan_of(self, x: NDArray) -> NDArray:
        """The full control points (n_ctrl, n) [rad] of the decision vector x (n_dir,)."""
        p0, p1, pm, pn = self.ends
        free = np.asarray(x, dtype=float).reshape(self.n_free, self.n_joints)
        return np.concatenate([p0[None], p1[None], free, pm[None], pn[None]])

    def decision_of(self, control_points: NDArray) -> NDArray:
        """The decision vector x (n_dir,) of a plan (n_ctrl, n): its interior rows."""
        return np.asarray(control_points, dtype=float)[2:-2].ravel()

    def with_ends(self, control_points: NDArray) -> NDArray:
        """The plan with its four end control points replaced by the fixed ones."""
        return self.plan_of(self.decision_of(control_points))

    # ------------------------------------------------------------------ outputs
    def path(self, control_points: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """q, qd, qdd (n_t, n) on the grid of a plan (n_ctrl, n)."""
        p = np.asarray(control_points)
        return self.grid_design @ p, self.rate_design @ p, self.acceleration_design @ p

    @cached_property
    def _directions(self) -> tuple[NDArray, NDArray, NDArray]:
        """dq, dqd, dqdd / dx (n_dir, n_t, n): free design columns times unit joints."""
        n = self.n_joints
        eye = np.eye(n)
        out = []
        for design in (self.grid_design, self.rate_design, self.acceleration_design):
            free = design[:, 2:-2]  # (n_t, n_free)
            tangent = np.einsum("tc,jk->cjtk", free, eye)  # (n_free, n, n_t, n)
            out.append(tangent.reshape(self.n_directions, len(self.grid), n))
        return tuple(out)

    def _torque(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        """Inverse dynamics of every sample, q, qd, qdd (..., n_t, n) -> (..., n_t, n_s, n)."""
        n_s = self.n_samples

        def batch(v: NDArray) -> NDArray:
            return np.broadcast_to(v[..., None, :], (*v.shape[:-1], n_s, v.shape[-1]))

        return self.systems.inverse_dynamics(batch(q), batch(qd), batch(qdd))

    def outputs(
        self, control_points: NDArray, with_directions: bool = False
    ) -> SampleOutputs | SampleTangents:
        """Every sample's outputs for the plan P (n_ctrl, n) (its end rows are used as
        given; `plan_of` makes them the fixed ones); with_directions: their tangents along
        the n_dir interior control-point components."""
        q, qd, qdd = self.path(control_points)
        n_s, n_t = self.n_samples, len(self.grid)
        states = np.broadcast_to(np.concatenate([q, qd], axis=-1), (n_s, n_t, 2 * self.n_joints))
        q_samples = np.broadcast_to(q, (n_s, n_t, self.n_joints))
        if not with_directions:
            points = self.systems.points(q_samples)
            clearances = self.environment.clearances(Dual(points))
            torque = np.moveaxis(self._torque(q, qd, qdd), -2, 0)  # (n_s, n_t, n)
            return SampleOutputs(
                states=np.array(states),
                points=points,
                tip=points[..., -1, :],
                wall=clearances.wall.value,
                obstacles=clearances.obstacles.value,
                torque=torque,
            )
        dq, dqd, dqdd = self._directions
        h = 1j * COMPLEX_STEP
        # Complex step over every direction at once: (n_dir, n_t, n) -> (n_dir, n_t, n_s, n).
        tau = self._torque(q + h * dq, qd + h * dqd, qdd + h * dqdd)
        torque = Dual(
            np.moveaxis(tau[0].real, -2, 0),  # (n_s, n_t, n)
            np.moveaxis(tau.imag / COMPLEX_STEP, (0, 2), (-1, 0)),  # (n_s, n_t, n, n_dir)
        )
        # Points of (n_s, n_dir, n_t, n) -> (n_s, n_dir, n_t, n_pts, n_dim).
        qc = np.broadcast_to(q + h * dq, (n_s, *dq.shape))
        pc = self.systems.points(qc)
        points = Dual(pc[:, 0].real, np.moveaxis(pc.imag / COMPLEX_STEP, 1, -1))
        clearances = self.environment.clearances(points)
        state_tangent = np.moveaxis(np.concatenate([dq, dqd], axis=-1), 0, -1)  # (n_t, 2n, n_dir)
        return SampleTangents(
            states_dual=Dual(
                np.array(states), np.broadcast_to(state_tangent, (n_s, *state_tangent.shape))
            ),
            points_dual=points,
            tip_dual=points[:, :, -1, :],
            wall_dual=clearances.wall,
            obstacles_dual=clearances.obstacles,
            torque_dual=torque,
        )

    def torque_on_grid(self, control_points: NDArray) -> NDArray:
        """The nominal arm's torques (n_t, n) [N m] along the path on the grid."""
        q, qd, qdd = self.path(control_points)
        nominal = self.model.nominal()
        return nominal.inverse_dynamics(q[:, None], qd[:, None], qdd[:, None])[:, 0]
