"""The paper's forward formulation: open-loop torque splines, uncertain states (eqs. 11-12).

The decision variables are the torque control points P (n_ctrl, n_joints) (eq. 3). The
n_cp collocation samples of the uncertain parameters are n_cp arms of the model
(`motionuq.models.base.ArmModel`); their forward dynamics (eq. 12) are integrated together
as one batch by the fixed-step integrator (`motionuq.models.integrate`), and the model
places their geometry points on the task grid; the environment turns those into signed
distances.

Derivatives with respect to the torque control points: the forward sensitivity equations
are integrated with the states, by the same Runge-Kutta steps, along all
n_dir = n_ctrl * n_joints control-point directions at once (real arithmetic, vectorised
over samples and directions). That is the exact derivative of the discrete trajectory.
The algebraic outputs (kinematics, distances) are differentiated by the chain rule, also
in real arithmetic, and handed on as real (value, tangent) pairs (`Dual`, direction axis
last); downstream, the gPC statistics take their derivatives from the pairs in adjoint
form (`motionuq.nlp.program`). For other callers the same outputs are available in the
complex-step form value + i h tangent (h = 1e-30, direction axis second), built on first
access only. No finite differences of an integrator anywhere.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.errors import SimulationError
from motionuq.models.base import ArmModel, Environment
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.world import environment_of
from motionuq.nlp.formulation import (
    SampleOutputs,
    SampleTangents,
    sample_systems,
    with_parameters,
)
from motionuq.nlp.splines import ClampedSpline


class ForwardFormulation:
    """Propagates torque plans through a batch of arms (the collocation samples).

    model: the family of arms; spline: the torque spline; theta (n_s, n_p): the samples of
    the uncertain parameters in physical units (n_p = 0 with n_s = 1 for the nominal arm);
    grid (n_t,) [s]; environment: what the arms must stay clear of; method, max_step: the
    fixed-step integration; workers: cores the batch's motion may be split over
    (`sample_systems`).
    """

    name = "forward"
    plans_path = False

    def __init__(
        self,
        model: ArmModel,
        spline: ClampedSpline,
        grid: NDArray,
        theta: NDArray,
        environment: Environment,
        method: str = "rk45",
        max_step: float | None = None,
        workers: int = 1,
    ) -> None:
        self.model = model
        self.spline = spline
        self.grid = np.asarray(grid, dtype=float)
        self.theta, self.systems = sample_systems(model, theta, workers)
        self.environment = environment_of(model, environment, self.theta)
        self.integrator = FixedStepIntegrator(self.grid, spline.breakpoints, method, max_step)
        # Torque design matrices, computed once: on the stage times (n_steps, n_stages,
        # n_ctrl) for the integrator and on the grid (n_t, n_ctrl) for objectives.
        self.stage_design = spline.design_matrix(self.integrator.stage_times)
        self.grid_design = spline.design_matrix(self.grid)

    @property
    def n_samples(self) -> int:
        return self.systems.n_samples

    @property
    def n_joints(self) -> int:
        return self.model.n_joints

    @property
    def n_directions(self) -> int:
        return self.spline.n_ctrl * self.n_joints

    def outputs(
        self, control_points: NDArray, with_directions: bool = False
    ) -> SampleOutputs | SampleTangents:
        """Every sample's outputs for the plan P (n_ctrl, n_joints).

        with_directions: a `SampleTangents`, the outputs with their derivatives along every
        control-point component (row-major over P) as real pairs, and in the complex-step
        form d(output)/dP_d = Im(output[:, d]) / COMPLEX_STEP on access.
        """
        control_points = np.asarray(control_points, dtype=float)
        torque = (self.stage_design @ control_points)[..., None]
        if with_directions:
            # Forward sensitivities: the state carries 1 + n_dir columns (value, tangents).
            torque = np.concatenate([torque, self._torque_tangents], axis=-1)
        try:
            motion = self.systems.motion(self.integrator, torque)
        except SimulationError as error:
            raise with_parameters(error, self.model.uncertain_paths, self.theta) from None
        points = motion.points
        clearances = self.environment.clearances(points)
        grid_torque = (self.grid_design @ control_points)[None]  # (1, n_t, n): deterministic
        if not with_directions:
            return SampleOutputs(
                states=motion.states.value,
                points=points.value,
                tip=motion.tip.value,
                wall=clearances.wall.value,
                obstacles=clearances.obstacles.value,
                torque=grid_torque,
            )
        return SampleTangents(
            states_dual=motion.states,
            points_dual=points,
            tip_dual=motion.tip,
            wall_dual=clearances.wall,
            obstacles_dual=clearances.obstacles,
            torque_dual=Dual(grid_torque, self._grid_torque_tangents[None]),
        )

    @cached_property
    def _torque_tangents(self) -> NDArray:
        """d tau / d P_d at the stage times, (n_steps, n_stages, n, n_dir), d = c*n + j."""
        n = self.n_joints
        tangents = np.einsum("tsc,jk->tsjck", self.stage_design, np.eye(n))
        return tangents.reshape(*self.stage_design.shape[:2], n, self.n_directions)

    @cached_property
    def _grid_torque_tangents(self) -> NDArray:
        """d tau / d P_d on the grid, (n_t, n, n_dir), d = c*n + j."""
        n = self.n_joints
        tangents = np.einsum("tc,jk->tjck", self.grid_design, np.eye(n))
        return tangents.reshape(len(self.grid), n, self.n_directions)

    def torque_on_grid(self, control_points: NDArray) -> NDArray:
        """Torques (n_t, n_joints) [N m] on the grid."""
        return self.grid_design @ np.asarray(control_points)

    def plan_of(self, x: NDArray) -> NDArray:
        """Control points (n_ctrl, n) of the decision vector x (n_dir,): every one is free."""
        return np.asarray(x, dtype=float).reshape(self.spline.n_ctrl, self.n_joints)

    def decision_of(self, control_points: NDArray) -> NDArray:
        """The decision vector x (n_dir,) of control points (n_ctrl, n), row-major."""
        return np.asarray(control_points, dtype=float).ravel()
