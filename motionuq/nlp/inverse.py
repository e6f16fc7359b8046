"""The inverse (joint-trajectory) formulation: a planned, deterministic joint path, uncertain
torques (the position-controlled robot of the paper's companion idea).

The decision spline is the joint path with its end conditions held by the fixed end
control points (`motionuq.nlp.joint_path`): only the interior control points are decision
variables.

Per collocation sample (one arm of the model per sample of the uncertain parameters), the
torques are the inverse dynamics tau(t; xi) = ID_xi(q, qd, qdd); the states are the
deterministic path, the same for every sample; the geometry points and the tip come from
the model (link lengths may be uncertain), the distances from the environment. Tangents
along the decision directions: the states' are the spline's design matrices, the torques'
and the points' the model's (the inverse-dynamics Jacobians, `Systems.geometry_dual`:
exact), the distances' by the environment's chain rule. Nothing is integrated.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.models.base import ArmModel, Clearances, Environment
from motionuq.models.world import environment_of
from motionuq.nlp.formulation import (
    SampleOutputs,
    SampleTangents,
    inverse_dynamics_dual,
    sample_systems,
)
from motionuq.nlp.joint_path import N_FIXED, JointPath, PathPlanFormulation, end_control_points
from motionuq.nlp.splines import ClampedSpline

__all__ = ["N_FIXED", "InverseFormulation", "end_control_points"]


def per_sample(v: Dual, n_s: int) -> Dual:
    """A path quantity (n_t, n[, n_dir]) as the same for every sample: (n_t, n_s, n[, n_dir])."""
    value = np.broadcast_to(v.value[:, None], (v.value.shape[0], n_s, *v.value.shape[1:]))
    if v.tangent is None:
        return Dual(value)
    t = v.tangent
    return Dual(value, np.broadcast_to(t[:, None], (t.shape[0], n_s, *t.shape[1:])))


class InverseFormulation(PathPlanFormulation):
    """A deterministic joint path through a batch of arms by inverse dynamics.

    model: the family of arms; spline: the joint-path spline (n_ctrl >= 5); theta (n_s,
    n_p): the samples of the uncertain parameters (n_p = 0 with n_s = 1 for the nominal
    arm); grid (n_t,) [s]; environment: what the arms must stay clear of; q0, qd0, qf, qdf
    (n,): the end conditions [rad, rad/s].
    """

    name = "inverse"
    integrator = None
    joint_limits_on_grid = False  # the states are the path: its hull bounds every instant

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
        self.model = model
        self.spline = spline
        self.joint_path = JointPath(spline, q0, qd0, qf, qdf)
        self.grid = np.asarray(grid, dtype=float)
        self.theta, self.systems = sample_systems(model, theta)
        self.environment = environment_of(model, environment, self.theta)
        self.ends = self.joint_path.ends
        # Design matrices of q, qd, qdd on the grid (n_t, n_ctrl), computed once.
        self._designs = self.joint_path.designs(self.grid)
        self.grid_design = self._designs[0]


    @property
    def n_free(self) -> int:
        return self.joint_path.n_free

    def path(self, control_points: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """q, qd, qdd (n_t, n) on the grid of a plan (n_ctrl, n)."""
        return tuple(v.value for v in self.joint_path.at(control_points, self._designs, None))

    @cached_property
    def _tangents(self) -> tuple[NDArray, ...]:
        """d(q, qd, qdd)/dx on the grid, each (n_t, n, n_dir)."""
        return self.joint_path.tangents(self._designs)

    def outputs(
        self, control_points: NDArray, with_directions: bool = False
    ) -> SampleOutputs | SampleTangents:
        """Every sample's outputs for the plan P (n_ctrl, n) (its end rows are used as
        given; `plan_of` makes them the fixed ones); with_directions: their tangents along
        the n_dir interior control-point components."""
        tangents = self._tangents if with_directions else None
        q, qd, qdd = self.joint_path.at(control_points, self._designs, tangents)
        n_s, n_t, n = self.n_samples, len(self.grid), self.n_joints
        # Inverse dynamics of every sample: (n_t, n_s, n[, n_dir]) -> (n_s, n_t, n[, n_dir]).
        tau = inverse_dynamics_dual(
            self.systems, per_sample(q, n_s), per_sample(qd, n_s), per_sample(qdd, n_s)
        )
        torque = Dual(
            np.moveaxis(tau.value, 1, 0),
            None if tau.tangent is None else np.moveaxis(tau.tangent, 1, 0),
        )
        states = np.broadcast_to(np.concatenate([q.value, qd.value], axis=-1), (n_s, n_t, 2 * n))
        points, tip, clearances = self._geometry(q)
        if not with_directions:
            return SampleOutputs(
                states=np.array(states),
                points=points.value,
                tip=tip.value,
                wall=clearances.wall.value,
                obstacles=clearances.obstacles.value,
                torque=torque.value,
            )
        state_tangent = np.concatenate([q.tangent, qd.tangent], axis=-2)  # (n_t, 2n, n_dir)
        return SampleTangents(
            states_dual=Dual(
                np.array(states), np.broadcast_to(state_tangent, (n_s, *state_tangent.shape))
            ),
            points_dual=points,
            tip_dual=tip,
            wall_dual=clearances.wall,
            obstacles_dual=clearances.obstacles,
            torque_dual=torque,
        )

    def _geometry(self, q: Dual) -> tuple[Dual, Dual, Clearances]:
        """Points (n_s, n_t, n_pts, n_dim), tip (n_s, n_t, n_dim) and clearances of the path
        q (n_t, n[, n_dir]) for every sample, with tangents when q has them: computed once
        (the nominal arm) and shared when the model's geometry is not uncertain."""
        n_s = self.n_samples
        shared = not self.model.geometry_is_uncertain
        systems = self.model.nominal() if shared else self.systems
        m = 1 if shared else n_s
        q_samples = Dual(np.broadcast_to(q.value, (m, *q.value.shape)),
                         None if q.tangent is None else
                         np.broadcast_to(q.tangent, (m, *q.tangent.shape)))  # fmt: skip
        if q.tangent is None:
            points = Dual(systems.points(q_samples.value))
            tip = Dual(systems.tip(q_samples.value))
        else:
            points, tip = systems.geometry_dual(q_samples)
        clearances = self.environment.clearances(points)
        if not shared:
            return points, tip, clearances

        def every(v: Dual) -> Dual:  # the one arm's geometry for every sample
            value = np.broadcast_to(v.value, (n_s, *v.value.shape[1:]))
            tangent = None if v.tangent is None else np.broadcast_to(
                v.tangent, (n_s, *v.tangent.shape[1:]))
            return Dual(value, tangent)

        wall, obstacles = every(clearances.wall), every(clearances.obstacles)
        return every(points), every(tip), Clearances(wall, obstacles)

    def torque_on_grid(self, control_points: NDArray) -> NDArray:
        """The nominal arm's torques (n_t, n) [N m] along the path on the grid."""
        q, qd, qdd = self.path(control_points)
        nominal = self.model.nominal()
        return nominal.inverse_dynamics(q[:, None], qd[:, None], qdd[:, None])[:, 0]
