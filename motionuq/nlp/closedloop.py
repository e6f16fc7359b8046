"""The closed-loop formulation: a planned joint path tracked by joint PD feedback.

The decision spline is the joint path q_ref(t) with its end conditions held by the fixed
end control points (`motionuq.nlp.joint_path`), as in the inverse formulation. The robot
that really runs it applies

    tau = tau_ff(t) + Kp (q_ref - q) + Kd (qd_ref - qd),

with the feedforward tau_ff the inverse dynamics of q_ref at the nominal parameters: the
nominal arm follows q_ref exactly, every other realisable arm is integrated through its
own forward dynamics under the feedback (closed loop: the linearisation about the path is
stabilised, so no optimiser differentiates through an unstable open-loop arm). Written
for the model as a drive and a linear feedback (`motionuq.models.base.JointFeedback`):

    tau = drive(t) - Kp q - Kd qd,      drive = tau_ff + Kp q_ref + Kd qd_ref.

The drive is known at every stage time of the fixed-step integrator (the path is a
polynomial between knots, so are its inverse dynamics' inputs); its tangents along the
decision directions are the path's design columns through the nominal inverse dynamics
(`Systems.inverse_dynamics_jacobians`) plus the gains times the path's tangents. The states and
their tangents come from the model's forward sensitivities, as in the forward
formulation; the realised torques on the grid follow from the states, per sample:
dtau = dtau_ff + Kp (dq_ref - dq) + Kd (dqd_ref - dqd). No saturation here (the
statistical torque limits keep the plan inside the limits; `certify` and Monte Carlo
saturate on the true dynamics and report how often they must).

Joint limits of the tracked motion (a model with finite ones: a URDF robot): the
tracking deviation is uncertain, so the states get statistical joint-limit rows
(`motionuq.nlp.program`) beside the reference path's hull rows. They are imposed on
certify's own check grid (`check_grid`, FINE_FACTOR times finer than the task grid), so
that certify's fine grid finds nothing between the rows' times: the integrator's grid is
then the check grid, the task grid's outputs every FINE_FACTOR-th state of it
(`limit_states` holds them all), the geometry placed at the task times only. A model
without joint limits (the planar arm) integrates on the task grid, as before.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.errors import SimulationError
from motionuq.models import implicit
from motionuq.models.base import ArmModel, Environment, JointFeedback, joint_limits_of
from motionuq.models.implicit import LinearlyImplicitIntegrator, accurate_step
from motionuq.models.integrate import TABLEAUS, FixedStepIntegrator, stable_step
from motionuq.models.world import environment_of
from motionuq.nlp.formulation import (
    FINE_FACTOR,
    SampleOutputs,
    SampleTangents,
    check_grid,
    inverse_dynamics_dual,
    sample_systems,
    with_parameters,
)
from motionuq.nlp.joint_path import JointPath, PathPlanFormulation
from motionuq.nlp.splines import ClampedSpline

CLOSED_LOOP_INTEGRATORS = ("explicit", "implicit")
"""`numerics.closed_loop_integrator`: the explicit Runge-Kutta tableau of numerics.method at
its stable step, or the linearly implicit W-method (`motionuq.models.implicit`)."""
STABILITY_POSES = 11
"""Poses on the straight joint-space line from q0 to qf where the closed loop's rates are
taken (the mass matrix, and so the fastest mode, changes along the way: 1.8x on the paper
arm)."""
STABILITY_SAMPLES_LOG2 = 6
"""And 2^6 scrambled Sobol poses inside the joint limits, for a model that has them (a
URDF robot): its plans reach poses far from that line, and near an alignment of two
joint axes the fastest mode is 2.5x the line's (the Panda, kp 100 / kd 20: 1121 /s on
its deterministic optimum, 450 /s on the line). A planar plan that strays to lighter poses
can still outrun the step: the integrator then says so (a SimulationError naming
numerics.max_step)."""


def stability_poses(model: ArmModel, q0: NDArray, qf: NDArray) -> NDArray:
    """Poses (m, n) [rad] where the closed loop's rates are taken: STABILITY_POSES on the
    line from q0 to qf, and 2^STABILITY_SAMPLES_LOG2 fixed-seed Sobol poses inside the
    joint limits where every joint has finite ones."""
    from scipy.stats import qmc

    along = np.linspace(0.0, 1.0, STABILITY_POSES)[:, None]
    poses = (1.0 - along) * np.asarray(q0, float) + along * np.asarray(qf, float)
    limits = joint_limits_of(model)
    if limits is None or not (np.all(np.isfinite(limits.lower))
                              and np.all(np.isfinite(limits.upper))):  # fmt: skip
        return poses
    unit = qmc.Sobol(model.n_joints, scramble=True, rng=np.random.default_rng(0))
    inside = limits.lower + (limits.upper - limits.lower) * unit.random_base2(
        STABILITY_SAMPLES_LOG2
    )
    return np.concatenate([poses, inside])


def closed_loop_rates(model: ArmModel, poses: NDArray, feedback: JointFeedback) -> NDArray:
    """Eigenvalues [1/s] (m, 2n) of the closed loop linearised at rest at the given poses
    (m, n): of [[0, I], [-M^-1 Kp, -M^-1 Kd]], M the nominal mass matrix (the inverse
    dynamics' Jacobian in qdd); gravity's and damping's gradients left out (the gains
    dominate wherever they make the loop stiff)."""
    nominal = model.nominal()
    n = model.n_joints
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    zeros = np.zeros((len(poses), 1, n))
    *_, mass = nominal.inverse_dynamics_jacobians(poses[:, None, :], zeros, zeros)
    rates = []
    for m in mass[:, 0]:
        inverse = np.linalg.inv(m)
        system = np.block([[np.zeros((n, n)), np.eye(n)],
                           [-inverse * feedback.kp, -inverse * feedback.kd]])  # fmt: skip
        rates.append(np.linalg.eigvals(system))
    return np.array(rates)


class ClosedLoopFormulation(PathPlanFormulation):
    """A joint path tracked by joint PD feedback through a batch of arms (module docstring).

    model: the family of arms; spline: the joint-path spline (n_ctrl >= 5); grid (n_t,)
    [s]; theta (n_s, n_p): the samples of the uncertain parameters (n_p = 0 with n_s = 1
    for the nominal arm); environment; q0, qd0, qf, qdf (n,): the end conditions [rad,
    rad/s]; feedback: the PD gains; method, max_step: the fixed-step integration, its
    step also at most `stable_step`: 0.8 of the method's stability limit along every
    eigenvalue of the closed loop linearised at the `stability_poses`
    (`closed_loop_rates`; `motionuq.models.integrate.stable_step`); workers: cores the
    batch's motion may be split over (`sample_systems`). integrator: `explicit` (the
    above) or `implicit`: the linearly implicit W-method of `motionuq.models.implicit`
    (method then ignored), its regular step implicit_step [s] (the step rule's,
    `motionuq.nlp.steprule`), else the knot rule's (`accurate_step`), at most max_step.
    """

    name = "closed-loop"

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
        feedback: JointFeedback,
        method: str = "rk45",
        max_step: float | None = None,
        workers: int = 1,
        integrator: str = "explicit",
        implicit_step: float | None = None,
    ) -> None:
        self.model = model
        self.spline = spline
        self.joint_path = JointPath(spline, q0, qd0, qf, qdf)
        self.grid = np.asarray(grid, dtype=float)
        self.theta, self.systems = sample_systems(model, theta, workers)
        self.environment = environment_of(model, environment, self.theta)
        self.feedback = JointFeedback(
            np.asarray(feedback.kp, dtype=float), np.asarray(feedback.kd, dtype=float)
        )
        # The tracked motion's joint limits are rows on the check grid (module docstring).
        self.limit_factor = FINE_FACTOR if joint_limits_of(model) is not None else 1
        integration_grid = check_grid(self.grid) if self.limit_factor > 1 else self.grid
        if integrator not in CLOSED_LOOP_INTEGRATORS:
            raise ValueError(f"unknown closed-loop integrator {integrator!r}; valid: "
                             f"{CLOSED_LOOP_INTEGRATORS}")  # fmt: skip
        if integrator == "implicit":
            # The feedback and damping terms are implicit: the step is set by accuracy.
            duration = float(self.grid[-1] - self.grid[0])
            step = implicit_step if implicit_step is not None else accurate_step(
                spline.breakpoints - self.grid[0], duration, max_step)
            self.stable_step = np.inf
            self.integrator = LinearlyImplicitIntegrator(
                integration_grid, spline.breakpoints, implicit.DEFAULT_W_METHOD, step,
                graded_start=implicit.GRADED_START,
            )
        else:
            # Stiff gains on light joints make fast closed-loop modes: the explicit
            # method's step must keep every one inside its stability region.
            rates = closed_loop_rates(model, stability_poses(model, q0, qf), self.feedback)
            self.stable_step = stable_step(TABLEAUS[method], rates)
            step = self.stable_step if max_step is None else min(max_step, self.stable_step)
            self.integrator = FixedStepIntegrator(integration_grid, spline.breakpoints,
                                                  method, step)
        self._nominal = model.nominal()
        # Path design matrices at the stage times (n_steps, n_stages, n_ctrl) and on the
        # grid (n_t, n_ctrl), computed once.
        self._stage_designs = self.joint_path.designs(self.integrator.stage_times)
        self._grid_designs = self.joint_path.designs(self.grid)
        self.grid_design = self._grid_designs[0]


    def path(self, control_points: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """q_ref, qd_ref, qdd_ref (n_t, n) on the grid of a plan (n_ctrl, n)."""
        return tuple(v.value for v in self.joint_path.at(control_points, self._grid_designs, None))

    @cached_property
    def _stage_tangents(self) -> tuple[NDArray, ...]:
        """d(q, qd, qdd)_ref/dx at the stage times, each (n_steps, n_stages, n, n_dir)."""
        return self.joint_path.tangents(self._stage_designs)

    @cached_property
    def _grid_tangents(self) -> tuple[NDArray, ...]:
        """d(q, qd, qdd)_ref/dx on the grid, each (n_t, n, n_dir)."""
        return self.joint_path.tangents(self._grid_designs)

    def _feedforward(self, q: Dual, qd: Dual, qdd: Dual) -> Dual:
        """tau_ff (..., n) [N m]: the nominal arm's inverse dynamics of the path (..., n)."""

        def one(v: Dual) -> Dual:  # a batch axis of one sample before the joints
            return Dual(
                v.value[..., None, :], None if v.tangent is None else v.tangent[..., None, :, :]
            )

        tau = inverse_dynamics_dual(self._nominal, one(q), one(qd), one(qdd))
        tangent = None if tau.tangent is None else tau.tangent[..., 0, :, :]
        return Dual(tau.value[..., 0, :], tangent)

    def _drive(self, control_points: NDArray, with_directions: bool) -> NDArray:
        """drive = tau_ff + Kp q_ref + Kd qd_ref at the stage times with its tangents,
        (n_steps, n_stages, n, 1 [+ n_dir]), the model's torque input layout."""
        tangents = self._stage_tangents if with_directions else None
        q, qd, qdd = self.joint_path.at(control_points, self._stage_designs, tangents)
        kp, kd = self.feedback.kp, self.feedback.kd
        tau_ff = self._feedforward(q, qd, qdd)
        drive = tau_ff.value + kp * q.value + kd * qd.value
        implicit = isinstance(self.integrator, LinearlyImplicitIntegrator)
        if implicit:  # the W-method's time column (motionuq.models.implicit, eq. 2)
            weights = self.integrator.rate_weights[..., None]  # (n_steps, n_stages, 1)
            drive = drive + weights * (kp * qd.value[:, :1] + kd * qdd.value[:, :1])
        if not with_directions:
            return drive[..., None]
        d_drive = tau_ff.tangent + kp[:, None] * q.tangent + kd[:, None] * qd.tangent
        if implicit:
            d_drive = d_drive + weights[..., None] * (
                kp[:, None] * qd.tangent[:, :1] + kd[:, None] * qdd.tangent[:, :1]
            )
        return np.concatenate([drive[..., None], d_drive], axis=-1)

    def outputs(
        self, control_points: NDArray, with_directions: bool = False
    ) -> SampleOutputs | SampleTangents:
        """Every sample's closed-loop outputs for the path P (n_ctrl, n); with_directions:
        their tangents along the n_dir interior control-point components."""
        control_points = np.asarray(control_points, dtype=float)
        drive = self._drive(control_points, with_directions)
        try:
            motion = self.systems.motion(self.integrator, drive, self.feedback)
        except SimulationError as error:
            raise with_parameters(error, self.model.uncertain_paths, self.theta) from None
        limit_states = None
        if self.limit_factor > 1:
            # Integrated on the check grid: the task grid is every limit_factor-th time, and
            # the geometry is placed there only.
            limit_states = motion.states
            states = _every(limit_states, self.limit_factor, slice(None))
            points, tip = self.systems.geometry_dual(
                _every(states, 1, slice(None, self.n_joints))
            )
        else:
            states, points, tip = motion.states, motion.points, motion.tip
        clearances = self.environment.clearances(points)
        torque = self._realised_torque(control_points, states, with_directions)
        if not with_directions:
            return SampleOutputs(
                states=states.value,
                points=points.value,
                tip=tip.value,
                wall=clearances.wall.value,
                obstacles=clearances.obstacles.value,
                torque=torque.value,
                limit_states=None if limit_states is None else limit_states.value,
            )
        return SampleTangents(
            states_dual=states,
            points_dual=points,
            tip_dual=tip,
            wall_dual=clearances.wall,
            obstacles_dual=clearances.obstacles,
            torque_dual=torque,
            limit_states_dual=limit_states,
        )

    def _realised_torque(
        self, control_points: NDArray, states: Dual, with_directions: bool
    ) -> Dual:
        """tau = tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd) (n_s, n_t, n) on the grid."""
        n = self.n_joints
        tangents = self._grid_tangents if with_directions else None
        q_ref, qd_ref, qdd_ref = self.joint_path.at(control_points, self._grid_designs, tangents)
        tau_ff = self._feedforward(q_ref, qd_ref, qdd_ref)  # (n_t, n[, n_dir])
        kp, kd = self.feedback.kp, self.feedback.kd
        q, qd = states.value[..., :n], states.value[..., n:]
        value = tau_ff.value + kp * (q_ref.value - q) + kd * (qd_ref.value - qd)
        if not with_directions:
            return Dual(value)
        dq, dqd = states.tangent[..., :n, :], states.tangent[..., n:, :]
        reference = tau_ff.tangent + kp[:, None] * q_ref.tangent + kd[:, None] * qd_ref.tangent
        tangent = reference - kp[:, None] * dq - kd[:, None] * dqd
        return Dual(value, tangent)

    def torque_on_grid(self, control_points: NDArray) -> NDArray:
        """The nominal arm's torques (n_t, n) [N m]: the feedforward (it tracks exactly)."""
        q, qd, qdd = self.joint_path.at(control_points, self._grid_designs, None)
        return self._feedforward(q, qd, qdd).value


def _every(states: Dual, factor: int, columns: slice) -> Dual:
    """Every factor-th time of per-sample states (n_s, n_f, k[, n_dir]), the given state
    columns, contiguous (with their tangents)."""
    value = np.ascontiguousarray(states.value[:, ::factor, columns])
    if states.tangent is None:
        return Dual(value)
    return Dual(value, np.ascontiguousarray(states.tangent[:, ::factor, columns]))


__all__ = ["ClosedLoopFormulation"]
