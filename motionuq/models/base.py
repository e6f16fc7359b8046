"""The arm-model interface: what propagation, the NLP, certify and the figures ask of an arm.

An `ArmModel` is a family of arms: nominal parameters, the uncertain parameter paths it
accepts and a way to realise a batch of arms from samples of them (`Systems`). A batch
integrates its forward dynamics with forward sensitivities (`Systems.motion`), evaluates
its right-hand side for the reference integrator and its inverse dynamics, and places the
points that carry its geometry. An `Environment` turns those points into signed distances.
Nothing above `motionuq.models` knows which implementation it holds: the kind named in
the problem file picks one from `motionuq.models.MODEL_KINDS`.

Shapes, ensemble axis first: n_s samples (arms of a batch), n_t grid times, n joints,
n_pts geometry points, n_dim workspace dimensions (2 planar, 3 spatial), n_col = 1 +
n_dir columns (the value, then its tangents along the n_dir decision directions).
States are x = [q, qd] (..., 2n) [rad, rad/s]; torques tau (..., n) [N m]; positions [m].
Sign convention of every distance: positive is clear, negative a collision.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual

if TYPE_CHECKING:
    from motionuq.models.integrate import FixedStepIntegrator


@dataclass(frozen=True)
class JointFeedback:
    """Joint-space PD feedback: the joints receive tau = drive - kp q - kd qd.

    kp (n,) [N m/rad], kd (n,) [N m s/rad]. A PD controller tracking q_ref(t) with
    feedforward tau_ff(t) drives the arm with drive = tau_ff + kp q_ref + kd qd_ref
    (`motionuq.nlp.closedloop`).
    """

    kp: NDArray
    kd: NDArray


@dataclass(frozen=True)
class JointLimits:
    """The position and velocity limits of the planned joints, each (n,).

    lower, upper [rad] (-inf / +inf where a joint has none); velocity [rad/s], the bound
    on |qd| (+inf where none). Every plan keeps q within [lower, upper] and |qd| <=
    velocity at every grid time after t = 0 (`motionuq.nlp.program`), and `certify`
    checks them on the true dynamics.
    """

    lower: NDArray
    upper: NDArray
    velocity: NDArray

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "velocity"):
            value = np.array(getattr(self, name), dtype=float).reshape(-1)
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if not self.lower.shape == self.upper.shape == self.velocity.shape:
            raise ValueError("joint limits: lower, upper and velocity must have one shape")
        if np.any(np.isnan(self.lower) | np.isnan(self.upper) | np.isnan(self.velocity)):
            raise ValueError("joint limits: NaN (use +-inf for none)")
        if np.any(self.lower > self.upper) or np.any(self.velocity < 0):
            raise ValueError("joint limits: lower > upper or a negative velocity limit")

    @property
    def n_joints(self) -> int:
        return int(self.lower.size)

    @property
    def is_finite_anywhere(self) -> bool:
        """Whether any limit is finite (only finite limits are constraints)."""
        return bool(
            np.isfinite(self.lower).any()
            or np.isfinite(self.upper).any()
            or np.isfinite(self.velocity).any()
        )


def joint_limits_of(model: Any) -> JointLimits | None:
    """The model's `ArmModel.joint_limits`, None for a model without the property (one
    written against the interface before it had joint limits: no limits) or without a
    finite limit."""
    limits = getattr(model, "joint_limits", None)
    if limits is None or not limits.is_finite_anywhere:
        return None
    return limits


def integrates_per_sample(systems: Any) -> bool:
    """Whether the batch's `motion` is every sample's own arithmetic, so that any part of
    the batch integrates to the same bits as it does in the whole (what
    `motionuq.models.split` needs): the Systems' optional attribute `integrates_per_sample`,
    False when absent (the generic `FixedStepIntegrator` forms its stages by BLAS products
    over the whole flattened batch, whose rounding depends on where a sample sits)."""
    return bool(getattr(systems, "integrates_per_sample", False))


@runtime_checkable
class HasJointOrigins(Protocol):
    """A model that can place its joints (optional; the spatial model has it): the 3-D
    workspace figure draws the robot as a stick figure through these points."""

    def joint_origins(self, q: NDArray) -> NDArray:
        """The origins of the n planned joints, base to tip, then the end-effector point,
        (..., n + 1, n_dim) [m], of the nominal arm at joint angles q (..., n) [rad]."""
        ...


class Motion(Protocol):
    """The integrated batch on the grid, as real (value, tangent) pairs.

    states: [q, qd] (n_s, n_t, 2n[, n_dir]); points: the geometry points (n_s, n_t, n_pts,
    n_dim[, n_dir]); tip: the end-effector (n_s, n_t, n_dim[, n_dir]). Tangents are None
    when the motion was integrated without directions.
    """

    @property
    def states(self) -> Dual: ...

    @property
    def points(self) -> Dual: ...

    @property
    def tip(self) -> Dual: ...


class Systems(Protocol):
    """A batch of n_s realised arms, one per parameter sample, with their initial states."""

    @property
    def n_samples(self) -> int: ...

    @property
    def x0(self) -> NDArray:
        """Initial states [q, qd] (n_s, 2n)."""
        ...

    def motion(
        self,
        integrator: FixedStepIntegrator,
        torque: NDArray,
        feedback: JointFeedback | None = None,
    ) -> Motion:
        """Integrate every arm from x0 under joint torques given at the integrator's stage
        times, torque (n_steps, n_stages, n, n_col): column 0 the torque, columns 1.. its
        tangents along the decision directions (the initial state has zero tangents).
        With feedback, the joints receive torque - kp q - kd qd instead (closed loop; the
        feedback term's tangents follow the states'). The integrator may also be a
        `motionuq.models.implicit.LinearlyImplicitIntegrator` (the closed loop's W-method,
        which the model runs itself; a model without it raises TypeError). Raises
        SimulationError when a state stops being finite."""
        ...

    def state_derivative(self, x: NDArray, tau: NDArray) -> NDArray:
        """dx/dt (n_s, 2n) of states x (n_s, 2n) under torques tau broadcastable to (n_s, n)."""
        ...

    def inverse_dynamics(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        """Torques tau (..., n_s, n) [N m] that give qdd at (q, qd), each (..., n_s, n)."""
        ...

    def inverse_dynamics_jacobians(
        self, q: NDArray, qd: NDArray, qdd: NDArray
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """tau (..., n_s, n) [N m] and its Jacobians d tau / d q, d tau / d qd, d tau / d qdd
        (..., n_s, n, n) (entry [..., i, k] = d tau_i / d x_k), exact (a chain rule or the
        complex step), of q, qd, qdd each (..., n_s, n)."""
        ...

    def geometry_dual(self, q: Dual) -> tuple[Dual, Dual]:
        """`points` and `tip` with tangents of joint angles q (n_s, ..., n) with tangents
        (n_s, ..., n, n_dir): (n_s, ..., n_pts, n_dim[, n_dir]) and (n_s, ..., n_dim[,
        n_dir])."""
        ...

    def points(self, q: NDArray) -> NDArray:
        """Geometry points (n_s, ..., n_pts, n_dim) [m] of joint angles q (n_s, ..., n)."""
        ...

    def tip(self, q: NDArray) -> NDArray:
        """The end-effector (n_s, ..., n_dim) [m] of joint angles q (n_s, ..., n)."""
        ...


@dataclass(frozen=True)
class Clearances:
    """Signed distances [m] of the geometry points to the environment, per sample and time.

    wall: (n_s, n_t, n_wall[, n_dir]) to the allowed half-space(s); obstacles: (n_s, n_t,
    n_bodies, n_obs[, n_dir]) of every body to every obstacle. Empty trailing axes when the
    environment has none.
    """

    wall: Dual
    obstacles: Dual


class Environment(Protocol):
    """What the arm must stay clear of (a wall, obstacles)."""

    @property
    def n_obstacles(self) -> int: ...

    @property
    def has_wall(self) -> bool: ...

    def clearances(self, points: Dual) -> Clearances:
        """Signed distances of points (n_s, n_t, n_pts, n_dim[, n_dir]) with their tangents
        (by the chain rule) when points has tangents."""
        ...


class ArmModel(Protocol):
    """A family of arms: nominal parameters, uncertain paths, and the batches they make.

    A sample theta (n_p values, physical units, in the order of `uncertain_paths`) replaces
    the nominal values at those paths; `systems(theta)` makes one arm per sample.
    """

    @property
    def n_joints(self) -> int: ...

    @property
    def n_dim(self) -> int:
        """Workspace dimension: 2 (planar) or 3 (spatial)."""
        ...

    @property
    def uncertain_paths(self) -> tuple[str, ...]: ...

    @property
    def q0(self) -> NDArray:
        """Nominal initial joint angles (n,) [rad]."""
        ...

    @property
    def qd0(self) -> NDArray:
        """Nominal initial joint rates (n,) [rad/s]."""
        ...

    @property
    def reach(self) -> float:
        """A length scale of the arm [m] (its reach), for scaling distances."""
        ...

    @property
    def geometry_is_uncertain(self) -> bool:
        """Whether the geometry (points, tip) at given joint angles differs between the
        arms of a batch (an uncertain link length); if not, a joint path has one geometry
        for every arm (the inverse formulation computes it once)."""
        ...

    @property
    def joint_limits(self) -> JointLimits | None:
        """The position and velocity limits of the joints (None: the arm has none, as a
        planar arm; read through `joint_limits_of`)."""
        ...

    def tip_at(self, q: NDArray) -> NDArray:
        """The nominal arm's end-effector (..., n_dim) [m] at joint angles q (..., n)."""
        ...

    def systems(self, theta: NDArray) -> Systems:
        """The arms of parameter samples theta (n_s, n_p) in physical units."""
        ...

    def nominal(self) -> Systems:
        """The nominal arm (every uncertain parameter at its nominal value), a batch of one."""
        ...
