"""Uncertain forward dynamics by collocation (paper eqs. 11-12): one batched integration.

The n_cp collocation samples of the uncertain parameters are n_cp arms; their forward
dynamics (eq. 12) are integrated together as one stacked system by the fixed-step
integrator (`motionuq.models.integrate`), in absolute angles (cheaper right-hand side),
and converted back to relative joint angles on the task grid.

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

Array layout, ensemble axis first: per-sample outputs are (n_s, n_t, k) for values,
(n_s, n_t, k, n_dir) for the tangents of a `Dual` and (n_s, n_dir, n_t, k) in the
complex-step form.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motionuq.errors import SimulationError
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar.dynamics import PlanarArm
from motionuq.models.planar.environment import Environment
from motionuq.models.planar.family import ArmFamily
from motionuq.nlp.splines import TorqueSpline

COMPLEX_STEP = 1e-30


class _OutputViews:
    """The tip, q and qd of outputs that have `states` and `joints` (see SampleOutputs)."""

    states: NDArray
    joints: NDArray

    @property
    def tip(self) -> NDArray:
        return self.joints[..., -1, :]

    @property
    def n_joints(self) -> int:
        return self.states.shape[-1] // 2

    @property
    def q(self) -> NDArray:
        return self.states[..., : self.n_joints]

    @property
    def qd(self) -> NDArray:
        return self.states[..., self.n_joints :]


@dataclass(frozen=True)
class SampleOutputs(_OutputViews):
    """Outputs of every sample on the grid (complex with directions, see module docstring).

    states: [q, qd] relative (n_s, [n_dir,] n_t, 2n) [rad, rad/s]; joints: positions of the
    base, joints and tip (..., n_t, n+1, 2) [m]; tip (..., n_t, 2) [m]; wall: distances of
    joints 1..n to the wall (..., n_t, n) [m]; obstacles: link-circle signed distances
    (..., n_t, n, n_obs) [m].
    """

    states: NDArray
    joints: NDArray
    wall: NDArray
    obstacles: NDArray


@dataclass(frozen=True)
class Dual:
    """An output and its derivatives along the n_dir control-point directions.

    value: per-sample (n_s, n_t, ...) or any other shape (a statistic: (n_t, ...));
    tangent: the value's shape plus a last axis (..., n_dir) with d value / d P_d =
    tangent[..., d] (d = c * n_joints + j, row-major over P), or None for a value alone.
    """

    value: NDArray
    tangent: NDArray | None = None

    def __getitem__(self, index: Any) -> Dual:
        """The same entries of value and tangent (index over the value's axes)."""
        index = index if isinstance(index, tuple) else (index,)
        if self.tangent is None:
            return Dual(self.value[index])
        return Dual(self.value[index], self.tangent[(*index, slice(None))])

    def complex_step(self) -> NDArray:
        """The per-sample pair as value + i h tangent (h = COMPLEX_STEP) with the direction
        axis second, (n_s, n_dir, n_t, ...)."""
        combined = np.moveaxis(self.tangent, -1, 1) * (1j * COMPLEX_STEP)
        combined += self.value[:, None]
        return combined


@dataclass(frozen=True)
class SampleTangents(_OutputViews):
    """Outputs of every sample on the grid with their tangents, as real `Dual` pairs.

    states_dual, joints_dual, wall_dual, obstacles_dual: the fields of `SampleOutputs`
    (same units and value shapes) with tangents (..., n_dir). The attributes of
    `SampleOutputs` with directions (`states`, `joints`, `wall`, `obstacles`: complex-step
    form, direction axis second) are built from the pairs on first access only.
    """

    states_dual: Dual
    joints_dual: Dual
    wall_dual: Dual
    obstacles_dual: Dual

    @property
    def tip_dual(self) -> Dual:
        """Tip positions (n_s, n_t, 2) [m] with tangents."""
        return self.joints_dual[..., -1, :]

    @cached_property
    def states(self) -> NDArray:
        return self.states_dual.complex_step()

    @cached_property
    def joints(self) -> NDArray:
        return self.joints_dual.complex_step()

    @cached_property
    def wall(self) -> NDArray:
        return self.wall_dual.complex_step()

    @cached_property
    def obstacles(self) -> NDArray:
        return self.obstacles_dual.complex_step()


class Propagator:
    """Propagates torque plans through a batch of arms (the collocation samples).

    family: the arms; theta (n_s, n_p): the samples of the uncertain parameters in
    physical units (n_p = 0 with n_s = 1 for the nominal arm); grid (n_t,) [s].
    """

    def __init__(
        self,
        family: ArmFamily,
        torque: TorqueSpline,
        grid: NDArray,
        theta: NDArray,
        environment: Environment,
        method: str = "rk45",
        max_step: float | None = None,
    ) -> None:
        self.family = family
        self.torque = torque
        self.grid = np.asarray(grid, dtype=float)
        self.theta = np.atleast_2d(np.asarray(theta, dtype=float))
        params, x0 = family.batch(self.theta) if self.theta.shape[1] else family.nominal()
        if not self.theta.shape[1] and self.theta.shape[0] != 1:
            raise ValueError("a deterministic propagation has exactly one sample")
        self.params = params
        self.arm = PlanarArm(params)
        self.x0 = x0
        self.x0_absolute = PlanarArm.to_absolute(x0)
        self.environment = environment
        self.integrator = FixedStepIntegrator(self.grid, torque.breakpoints, method, max_step)
        # Torque design matrices, computed once: on the stage times (n_steps, n_stages,
        # n_ctrl) for the integrator and on the grid (n_t, n_ctrl) for objectives.
        self.stage_design = torque.design_matrix(self.integrator.stage_times)
        self.grid_design = torque.design_matrix(self.grid)

    @property
    def n_samples(self) -> int:
        return self.x0.shape[0]

    @property
    def n_joints(self) -> int:
        return self.family.n_joints

    def outputs(
        self, control_points: NDArray, with_directions: bool = False
    ) -> SampleOutputs | SampleTangents:
        """Every sample's outputs for the plan P (n_ctrl, n_joints).

        with_directions: a `SampleTangents`, the outputs with their derivatives along every
        control-point component (row-major over P) as real pairs, and in the complex-step
        form d(output)/dP_d = Im(output[:, d]) / COMPLEX_STEP on access.
        """
        control_points = np.asarray(control_points, dtype=float)
        n = self.n_joints
        torque = (self.stage_design @ control_points)[..., None]
        if with_directions:
            # Forward sensitivities: the state carries 1 + n_dir columns (value, tangents).
            torque = np.concatenate([torque, self._torque_tangents], axis=-1)
        forces = np.einsum("kj,tsjd->tskd", self._to_generalised, torque)
        x0 = np.zeros((self.n_samples, 2 * n, forces.shape[-1]))
        x0[..., 0] = self.x0_absolute
        try:
            absolute = self.integrator.integrate_arm(self.arm, x0, forces)
        except SimulationError as error:
            raise self._with_parameters(error) from None
        if not with_directions:
            # (n_t, n_s, 2n, 1) -> (n_s, n_t, 2n)
            states = np.moveaxis(PlanarArm.to_relative(absolute[..., 0]), 1, 0)
            return self._derived(states, with_directions=False)
        # (n_t, n_s, 2n, 1 + n_dir) -> (n_s, n_t, 2n, 1 + n_dir); [phi, phidot] -> [q, qd]
        # is linear, the same map for the values and the tangents.
        absolute = np.moveaxis(absolute, 1, 0)
        relative = np.swapaxes(PlanarArm.to_relative(np.swapaxes(absolute, -1, -2)), -1, -2)
        return self._derived_with_tangents(absolute, relative)

    def _derived_with_tangents(self, absolute: NDArray, relative: NDArray) -> SampleTangents:
        """Outputs and their tangents by the chain rule in real arithmetic, handed on as
        real (value, tangent) pairs with the direction axis last.

        absolute, relative: (n_s, n_t, 2n, 1 + n_dir) states [phi, phidot] and [q, qd],
        column 0 the value, the others the tangents.
        """
        n = self.n_joints
        env = self.environment
        lengths = self.params.lengths[:, None, :, None]  # (n_s, 1, n, 1)
        phi, dphi = absolute[:, :, :n, 0], absolute[:, :, :n, 1:]
        cos, sin = np.cos(phi)[..., None], np.sin(phi)[..., None]
        # Joint positions p_i = sum_{k<i} l_k e(phi_k): values (n_s, n_t, n+1, 2) and
        # tangents dp_i = sum_{k<i} l_k e_perp(phi_k) dphi_k, (n_s, n_t, n+1, 2, n_dir),
        # the tangents accumulated link by link in place (no per-link temporaries).
        steps = np.concatenate([lengths * cos, lengths * sin], axis=-1)
        joints = np.zeros((*steps.shape[:2], n + 1, 2))
        joints[:, :, 1:] = np.cumsum(steps, axis=2)
        djoints = np.empty((*steps.shape[:2], n + 1, 2, dphi.shape[-1]))
        djoints[:, :, 0] = 0.0
        for k in range(n):
            length, along = lengths[:, :, k], dphi[:, :, k]  # (n_s, 1, 1), (n_s, n_t, n_dir)
            np.add(djoints[:, :, k, 0], -length * sin[:, :, k] * along, out=djoints[:, :, k + 1, 0])
            np.add(djoints[:, :, k, 1], length * cos[:, :, k] * along, out=djoints[:, :, k + 1, 1])
        outputs = {"joints_dual": Dual(joints, djoints)}
        if env.has_wall:
            normal = env.wall_normal
            wall = env.wall_distances(joints)
            dwall = np.einsum("stjxd,x->stjd", djoints[:, :, 1:], normal)
        else:
            wall = np.zeros((*joints.shape[:2], 0))
            dwall = np.zeros((*joints.shape[:2], 0, djoints.shape[-1]))
        outputs["wall_dual"] = Dual(wall, dwall)
        # Link-circle distance d = |gap| - r with gap = c - a - s (b - a) and the clamped
        # projection s: the derivative is dd = -nhat . ((1 - s) da + s db) (the s-term
        # drops out: gap is orthogonal to b - a wherever s is not clamped).
        start, end = joints[:, :, :-1], joints[:, :, 1:]
        along = (end - start)[:, :, :, None, :]
        to_center = env.centers - start[:, :, :, None, :]  # (n_s, n_t, n, n_obs, 2)
        s = np.sum(to_center * along, axis=-1) / np.sum(along**2, axis=-1)
        s = np.clip(s, 0.0, 1.0)
        gap = to_center - s[..., None] * along
        distance = np.sqrt(np.sum(gap**2, axis=-1))
        unit = gap / distance[..., None]
        d_start = np.einsum("stjox,stjxd->stjod", unit * (1.0 - s[..., None]), djoints[:, :, :-1])
        d_end = np.einsum("stjox,stjxd->stjod", unit * s[..., None], djoints[:, :, 1:])
        outputs["obstacles_dual"] = Dual(distance - env.radii, -(d_start + d_end))
        outputs["states_dual"] = Dual(relative[..., 0], relative[..., 1:])
        return SampleTangents(**outputs)

    def _with_parameters(self, error: SimulationError) -> SimulationError:
        """The same error, naming the uncertain parameter values of the failing sample."""
        if (
            error.sample is None
            or not self.family.uncertain_paths
            or self.theta.shape[-1] != len(self.family.uncertain_paths)  # the nominal arm
        ):
            return error
        values = dict(zip(self.family.uncertain_paths, self.theta[error.sample], strict=True))
        message = str(error).split("; ")[0]
        return SimulationError(message, sample=error.sample, time=error.time, parameters=values)

    @property
    def n_directions(self) -> int:
        return self.torque.n_ctrl * self.n_joints

    @cached_property
    def _torque_tangents(self) -> NDArray:
        """d tau / d P_d at the stage times, (n_steps, n_stages, n, n_dir), d = c*n + j."""
        n = self.n_joints
        tangents = np.einsum("tsc,jk->tsjck", self.stage_design, np.eye(n))
        return tangents.reshape(*self.stage_design.shape[:2], n, self.n_directions)

    @cached_property
    def _to_generalised(self) -> NDArray:
        """R (n, n): Q = R tau, Q_k = tau_k - tau_(k+1)."""
        n = self.n_joints
        return np.eye(n) - np.eye(n, k=1)

    def _derived(self, states: NDArray, with_directions: bool) -> SampleOutputs:
        n = self.n_joints
        lengths = self.params.lengths
        lengths = lengths[:, None, None, :] if with_directions else lengths[:, None, :]
        phi = np.cumsum(states[..., :n], axis=-1)
        steps = np.stack([lengths * np.cos(phi), lengths * np.sin(phi)], axis=-1)
        base = np.zeros((*steps.shape[:-2], 1, 2), dtype=steps.dtype)
        joints = np.concatenate([base, np.cumsum(steps, axis=-2)], axis=-2)
        return SampleOutputs(
            states=states,
            joints=joints,
            wall=self.environment.wall_distances(joints),
            obstacles=self.environment.obstacle_distances(joints),
        )

    def torque_on_grid(self, control_points: NDArray) -> NDArray:
        """Torques (n_t, n_joints) [N m] on the grid."""
        return self.grid_design @ np.asarray(control_points)
