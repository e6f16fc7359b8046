"""The planar serial arm behind the model interface (`motionuq.models.base`).

`PlanarModel` wraps the family of arms (`ArmFamily`: nominal parameters and uncertain
paths); `PlanarSystems` is a batch of realised arms. Their forward dynamics are integrated
in absolute angles (cheaper right-hand side: `motionuq.models.planar.dynamics`) by the
compiled kernel (`motionuq.models.planar.kernels`) or, without numba, by the numpy
right-hand sides on the same fixed steps; `PlanarMotion` converts back to relative joint
angles and places the base, the joints and the tip (the geometry points: link i is the
segment from point i to point i + 1; the last point is the tip).

Tangents: the joint torques tau map to the generalised forces Q = R tau conjugate to the
absolute angles (Q_k = tau_k - tau_(k+1)), a linear map applied to the tangent columns
alike; the joint positions p_i = sum_{k<i} l_k e(phi_k) have tangents dp_i = sum_{k<i}
l_k e_perp(phi_k) dphi_k, accumulated link by link in real arithmetic.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import cached_property
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import COMPLEX_STEP, Dual
from motionuq.models.base import JointFeedback
from motionuq.models.implicit import is_linearly_implicit
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.environment import Environment
from motionuq.models.planar.family import ArmFamily
from motionuq.models.planar.kinematics import joint_positions, tip_position
from motionuq.models.planar.paths import parse_path
from motionuq.models.reference import TabulatedLaw


def _load_kernels() -> ModuleType | None:
    """The compiled kernels, unless numba is missing or MOTIONUQ_NUMBA=0 asks for numpy."""
    if os.environ.get("MOTIONUQ_NUMBA", "1") == "0":
        return None
    try:
        from motionuq.models.planar import kernels
    except ImportError:  # pragma: no cover - numba is a dependency; this is the fallback
        return None
    return kernels


KERNELS = _load_kernels()


class PlanarMotion:
    """The motion of a batch on the grid from its absolute states (n_t, n_s, 2n, n_col)."""

    def __init__(self, absolute: NDArray, lengths: NDArray) -> None:
        self._absolute = absolute
        self._lengths = lengths  # (n_s, n)

    @property
    def _with_tangents(self) -> bool:
        return self._absolute.shape[-1] > 1

    @cached_property
    def states(self) -> Dual:
        """Relative states [q, qd] (n_s, n_t, 2n) with tangents (..., n_dir)."""
        if not self._with_tangents:
            # (n_t, n_s, 2n, 1) -> (n_s, n_t, 2n)
            return Dual(np.moveaxis(PlanarArm.to_relative(self._absolute[..., 0]), 1, 0))
        # [phi, phidot] -> [q, qd] is linear, the same map for the values and the tangents:
        # `PlanarArm.to_relative` along the state axis, on one contiguous copy.
        absolute = np.moveaxis(self._absolute, 1, 0)  # (n_s, n_t, 2n, n_col)
        n = absolute.shape[-2] // 2
        relative = np.array(absolute, copy=True)
        relative[..., 1:n, :] -= absolute[..., : n - 1, :]
        relative[..., n + 1 :, :] -= absolute[..., n : 2 * n - 1, :]
        return Dual(relative[..., 0], relative[..., 1:])

    @cached_property
    def points(self) -> Dual:
        """Positions of the base, the joints and the tip (n_s, n_t, n+1, 2) [m]."""
        if not self._with_tangents:
            n = self._lengths.shape[1]
            q = self.states.value[..., :n]
            return Dual(joint_positions(q, self._lengths[:, None, :]))
        absolute = np.moveaxis(self._absolute, 1, 0)  # (n_s, n_t, 2n, 1 + n_dir)
        n = self._lengths.shape[1]
        lengths = self._lengths[:, None, :, None]  # (n_s, 1, n, 1)
        phi, dphi = absolute[:, :, :n, 0], absolute[:, :, :n, 1:]
        cos, sin = np.cos(phi)[..., None], np.sin(phi)[..., None]
        # Values (n_s, n_t, n+1, 2) and tangents (n_s, n_t, n+1, 2, n_dir), the tangents
        # accumulated link by link in place (no per-link temporaries).
        steps = np.concatenate([lengths * cos, lengths * sin], axis=-1)
        joints = np.zeros((*steps.shape[:2], n + 1, 2))
        joints[:, :, 1:] = np.cumsum(steps, axis=2)
        djoints = np.empty((*steps.shape[:2], n + 1, 2, dphi.shape[-1]))
        djoints[:, :, 0] = 0.0
        for k in range(n):
            length, along = lengths[:, :, k], dphi[:, :, k]  # (n_s, 1, 1), (n_s, n_t, n_dir)
            np.add(djoints[:, :, k, 0], -length * sin[:, :, k] * along, out=djoints[:, :, k + 1, 0])
            np.add(djoints[:, :, k, 1], length * cos[:, :, k] * along, out=djoints[:, :, k + 1, 1])
        return Dual(joints, djoints)

    @property
    def tip(self) -> Dual:
        """Tip positions (n_s, n_t, 2) [m] with tangents."""
        return self.points[..., -1, :]


@dataclass(frozen=True)
class PlanarSystems:
    """A batch of n_s planar arms (`PlanarArm`) and their initial relative states (n_s, 2n)."""

    arm: PlanarArm
    x0: NDArray

    @property
    def params(self) -> ArmParameters:
        return self.arm.params

    @property
    def n_samples(self) -> int:
        return self.x0.shape[0]

    @property
    def integrates_per_sample(self) -> bool:
        """The compiled kernel integrates sample by sample (`models.base.integrates_per_sample`);
        the numpy fallback does not (the generic integrator's batch products)."""
        return KERNELS is not None

    @property
    def n_joints(self) -> int:
        return self.arm.n_joints

    def motion(
        self,
        integrator: FixedStepIntegrator,
        torque: NDArray,
        feedback: JointFeedback | None = None,
    ) -> PlanarMotion:
        """Integrate the batch under torques (n_steps, n_stages, n, n_col) (interface).

        Feedback tau = drive - kp q - kd qd in absolute angles (q = S^-1 phi, Q = R tau,
        R = S^-T): a stiffness K_abs = R diag(kp) S^-1 on phi and a damping R diag(kd) S^-1
        on phidot, added to the arm's own."""
        # Q = R tau: Q_k = tau_k - tau_(k+1) (a difference, not a product with R).
        forces = np.array(torque, dtype=float, copy=True)
        forces[..., :-1, :] -= torque[..., 1:, :]
        y0 = np.zeros((self.n_samples, 2 * self.n_joints, forces.shape[-1]))
        y0[..., 0] = PlanarArm.to_absolute(self.x0)
        absolute = self.integrate_absolute(integrator, y0, forces, feedback)
        return PlanarMotion(absolute, self.params.lengths)

    def _absolute_feedback(
        self, feedback: JointFeedback | None
    ) -> tuple[NDArray | None, NDArray | None]:
        """The feedback's (stiffness, damping) (n_s, n, n) in absolute angles, or Nones."""
        if feedback is None:
            return None, None
        n = self.n_joints
        difference = np.eye(n) - np.eye(n, k=-1)  # S^-1
        shape = (self.n_samples, n, n)
        stiffness = difference.T @ np.diag(np.asarray(feedback.kp, float)) @ difference
        rate = difference.T @ np.diag(np.asarray(feedback.kd, float)) @ difference
        return np.broadcast_to(stiffness, shape), np.broadcast_to(rate, shape)

    def integrate_absolute(
        self,
        integrator: FixedStepIntegrator,
        y0: NDArray,
        forces: NDArray,
        feedback: JointFeedback | None = None,
    ) -> NDArray:
        """Absolute states and tangents (n_t, n_s, 2n, n_col) at the grid times.

        y0: (n_s, 2n, n_col) initial [phi, phidot] (column 0) and tangents (columns 1..);
        forces: (n_steps, n_stages, n, n_col) generalised forces and their tangents at the
        stage times; feedback: joint PD feedback (see `motion`). Runs the compiled kernel
        when numba is available, else the numpy right-hand sides of `PlanarArm` (same
        equations).
        """
        arm = self.arm
        n_col = y0.shape[-1]
        stiffness, feedback_damping = self._absolute_feedback(feedback)
        if is_linearly_implicit(integrator):
            return self._integrate_w(integrator, y0, forces, stiffness, feedback_damping)
        if KERNELS is None:
            if n_col == 1:
                def rhs(x: NDArray, force: NDArray) -> NDArray:
                    return arm.absolute_state_derivative(x, force, stiffness, feedback_damping)

                return integrator.integrate(rhs, y0[..., 0], forces[..., 0])[..., None]

            def rhs_tangents(x: NDArray, force: NDArray) -> NDArray:
                return arm.absolute_state_derivative_with_tangents(
                    x, force, stiffness, feedback_damping
                )

            return integrator.integrate(rhs_tangents, y0, forces)
        record = np.full(integrator.n_steps + 1, -1, dtype=np.int64)
        record[integrator.grid_index] = np.arange(len(integrator.grid))
        n = arm.n_joints
        zeros = np.zeros((y0.shape[0], n, n))
        damping = arm._damping_with(feedback_damping)
        tab = integrator.tableau
        out = KERNELS.integrate_arm(
            np.ascontiguousarray(arm.D, dtype=float),
            np.ascontiguousarray(arm.gravity_moment, dtype=float),
            np.ascontiguousarray(zeros if damping is None else damping, dtype=float),
            damping is not None,
            np.ascontiguousarray(zeros if stiffness is None else stiffness, dtype=float),
            stiffness is not None,
            np.ascontiguousarray(y0, dtype=float),
            np.ascontiguousarray(forces, dtype=float),
            np.ascontiguousarray(tab.a),
            np.ascontiguousarray(tab.b),
            np.ascontiguousarray(integrator.steps),
            record,
        )
        if not np.all(np.isfinite(out[-1])):
            # A value or a tangent overflowed (the tangents can while the values stay
            # finite, on an unstable arm): every column of every sample is looked at.
            integrator.raise_non_finite(out.reshape(*out.shape[:2], -1))
        return out

    def _integrate_w(self, integrator, y0, forces, stiffness, feedback_damping) -> NDArray:
        """`integrate_absolute` by the linearly implicit W-method (`motionuq.models.implicit`:
        the compiled kernel's `integrate_arm_w`, the damping and stiffness implicit)."""
        if KERNELS is None:
            raise TypeError("the implicit closed-loop integrator needs the compiled kernel "
                            "(numba)")  # fmt: skip
        arm = self.arm
        n = arm.n_joints
        zeros = np.zeros((y0.shape[0], n, n))
        damping = arm._damping_with(feedback_damping)
        record = np.full(integrator.n_steps + 1, -1, dtype=np.int64)
        record[integrator.grid_index] = np.arange(len(integrator.grid))
        tab = integrator.tableau
        out = KERNELS.integrate_arm_w(
            np.ascontiguousarray(arm.D, dtype=float),
            np.ascontiguousarray(arm.gravity_moment, dtype=float),
            np.ascontiguousarray(zeros if damping is None else damping, dtype=float),
            np.ascontiguousarray(zeros if stiffness is None else stiffness, dtype=float),
            np.ascontiguousarray(y0, dtype=float),
            np.ascontiguousarray(forces, dtype=float),
            np.ascontiguousarray(tab.alpha),
            np.ascontiguousarray(tab.gamma_off),
            float(tab.gamma),
            np.ascontiguousarray(tab.b),
            np.ascontiguousarray(integrator.steps),
            record,
        )
        if not np.all(np.isfinite(out[-1])):
            integrator.raise_non_finite(out.reshape(*out.shape[:2], -1))
        return out

    def state_derivative(self, x: NDArray, tau: NDArray) -> NDArray:
        """dx/dt (n_s, 2n) of relative states x (n_s, 2n) under torques tau (interface): the
        compiled kernel's right-hand side in absolute angles when numba is available (the
        reference integrator calls this thousands of times), else `PlanarArm`'s."""
        arm = self.arm
        if KERNELS is None or x.ndim != 2 or np.iscomplexobj(x):
            return arm.state_derivative(x, tau)
        n = arm.n_joints
        force = PlanarArm.generalised_torque(np.broadcast_to(tau, (x.shape[0], n)))
        damping = arm.damping_abs
        slope = KERNELS.state_derivatives(
            arm.D, arm.gravity_moment,
            damping if damping is not None else self._zero_damping, damping is not None,
            np.ascontiguousarray(PlanarArm.to_absolute(x)), np.ascontiguousarray(force),
        )  # fmt: skip
        return PlanarArm.to_relative(slope)  # [phid, phidd] -> [qd, qdd]

    def reference_states(
        self, law: TabulatedLaw, grid: NDArray, rtol: float, atol: float
    ) -> NDArray | None:
        """Relative states (n_t, n_s, 2n) on grid (n_t,) [s] from x0 under the law, every arm
        by the compiled adaptive DOP853 (`models.reference_kernel`, `models.reference`); None
        without numba. Raises SimulationError at the first system whose step fails."""
        if KERNELS is None:
            return None
        return self.reference_run(law, grid, rtol, atol)[0]

    def reference_run(
        self, law: TabulatedLaw, grid: NDArray, rtol: float, atol: float
    ) -> tuple[NDArray, NDArray]:
        """`reference_states` (compiled, numba required) and the accepted steps (n_s,) of
        every system."""
        from motionuq.models import reference_kernel
        from motionuq.models.planar.reference_dynamics import planar_arrays

        arm = self.arm
        arrays = planar_arrays(arm.D, arm.gravity_moment, arm.damping_abs)
        return reference_kernel.integrate(arrays, self.x0, law, grid, rtol, atol)

    @cached_property
    def _zero_damping(self) -> NDArray:
        return np.zeros((self.n_samples, self.n_joints, self.n_joints))

    def inverse_dynamics(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        return self.arm.inverse_dynamics(q, qd, qdd)

    def inverse_dynamics_jacobians(
        self, q: NDArray, qd: NDArray, qdd: NDArray
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Inverse dynamics and its Jacobians (interface), by the complex step along the 3n
        unit directions of (q, qd, qdd) at once (the planar inverse dynamics is
        complex-step safe: exact to rounding)."""
        n = q.shape[-1]
        tau = self.arm.inverse_dynamics(q, qd, qdd)
        h = COMPLEX_STEP
        # Unit direction k on a leading axis (the sample axis stays second to last).
        step = (1j * h * np.eye(n)).reshape(n, *([1] * (q.ndim - 1)), n)
        jacobians = []
        for which in range(3):
            args = [np.asarray(v, dtype=float)[None] for v in (q, qd, qdd)]
            args[which] = args[which] + step
            stepped = self.arm.inverse_dynamics(*args)  # (n_k, ..., n_s, n)
            jacobians.append(np.moveaxis(stepped.imag / h, 0, -1))  # [..., i, k]
        return tau, jacobians[0], jacobians[1], jacobians[2]

    def geometry_dual(self, q: Dual) -> tuple[Dual, Dual]:
        """Points and tip with tangents, by the complex step over every direction at once."""
        qc = q.value[:, None] + (1j * COMPLEX_STEP) * np.moveaxis(q.tangent, -1, 1)
        pc = self.points(qc)  # (n_s, n_dir, ..., n_pts, 2)
        points = Dual(self.points(q.value), np.moveaxis(pc.imag / COMPLEX_STEP, 1, -1))
        return points, points[..., -1, :]

    def points(self, q: NDArray) -> NDArray:
        """Base, joints and tip (n_s, ..., n+1, 2) [m] of q (n_s, ..., n)."""
        lengths = self.params.lengths.reshape(self.n_samples, *([1] * (q.ndim - 2)), -1)
        return joint_positions(q, lengths)

    def worst_clearance(
        self, states: NDArray, environment: Environment, robot: NDArray
    ) -> tuple[NDArray, NDArray] | None:
        """Per system, the largest violation [m] of the wall and obstacle constraints over
        the grid (-inf: nothing constrained) and the tip [m] at its last time, (m,) and (m,
        2), of states [q, qd] (n_s, n_t, 2n) of these arms, system j being arm robot[j]
        (m,) in `environment` (nominal, or sampled with m samples): what `points`, the
        environment's `clearances` and a max over the times give, the same bits, in one
        compiled pass (`check_kernel`); None without numba."""
        if KERNELS is None:
            return None
        from motionuq.models.planar import check_kernel

        m = len(robot)
        n_obs = environment.radii.shape[-1]
        centers = np.broadcast_to(environment.centers, (m, n_obs, 2))
        radii = np.broadcast_to(environment.radii, (m, n_obs))
        offsets = (np.zeros(m) if environment.wall_offsets is None
                   else np.broadcast_to(environment.wall_offsets, (m,)))
        has_wall = environment.wall_normal is not None
        wall_point = np.asarray(environment.wall_point if has_wall else np.zeros(2), float)
        wall_normal = np.asarray(environment.wall_normal if has_wall else np.zeros(2), float)
        return check_kernel.worst_clearance(
            states, np.ascontiguousarray(np.broadcast_to(self.params.lengths,
                                                         (self.n_samples, self.n_joints))),
            np.asarray(robot, dtype=np.int64), has_wall, wall_point, wall_normal,
            *(np.asarray(v, dtype=float) for v in (offsets, centers, radii)),
        )  # fmt: skip

    def tip(self, q: NDArray) -> NDArray:
        """Tip (n_s, ..., 2) [m] of q (n_s, ..., n): the last of `points`, alone."""
        lengths = self.params.lengths.reshape(self.n_samples, *([1] * (q.ndim - 2)), -1)
        return tip_position(q, lengths)


@dataclass(frozen=True)
class PlanarModel:
    """The planar family of arms behind the `ArmModel` interface."""

    family: ArmFamily

    @property
    def n_joints(self) -> int:
        return self.family.n_joints

    @property
    def n_dim(self) -> int:
        return 2

    @property
    def uncertain_paths(self) -> tuple[str, ...]:
        return self.family.uncertain_paths

    @property
    def q0(self) -> NDArray:
        return self.family.q0

    @property
    def qd0(self) -> NDArray:
        return self.family.qd0

    @property
    def reach(self) -> float:
        """Sum of the nominal link lengths [m]."""
        return float(np.sum(self.family.lengths))

    @property
    def geometry_is_uncertain(self) -> bool:
        """An uncertain link length moves the joints and the tip at given angles."""
        return any(parse_path(path).key == "length" for path in self.family.uncertain_paths)

    @property
    def joint_limits(self) -> None:
        """A planar problem has no joint limits (its angles and rates are free)."""
        return None

    def systems(self, theta: NDArray) -> PlanarSystems:
        params, x0 = self.family.batch(theta)
        return PlanarSystems(PlanarArm(params), x0)

    def nominal(self) -> PlanarSystems:
        params, x0 = self.family.nominal()
        return PlanarSystems(PlanarArm(params), x0)

    def tip_at(self, q: NDArray) -> NDArray:
        """The nominal arm's tip (..., 2) [m] at joint angles q (..., n)."""
        return tip_position(q, self.family.lengths)
