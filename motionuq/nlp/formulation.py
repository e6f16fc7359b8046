"""The formulation interface: what the decision variables of the NLP mean.

A formulation turns the decision variables x (the free control points of one spline,
flattened row-major into n_x = n_dir directions d = c * n_joints + j) into the
per-sample outputs the objective terms and constraints are built from, with their
tangents along every direction. The nonlinear program (`motionuq.nlp.program`) knows only
this interface. Two implement it: the paper's forward formulation (`motionuq.nlp.forward`:
open-loop torque splines, uncertain states; every control point is a decision variable)
and the inverse formulation (`motionuq.nlp.inverse`: a deterministic joint path, uncertain
torques by inverse dynamics; the four end control points are fixed, so the decision
vector is the interior ones), and the closed-loop formulation (`motionuq.nlp.closedloop`:
the same joint path tracked by PD feedback, uncertain states and torques). A plan is
always the full control points (n_ctrl, n_joints); `plan_of` and `decision_of` map
between it and the decision vector x (n_x,).

Outputs, ensemble axis first (n_s samples, n_t grid times): states [q, qd] (n_s, n_t, 2n)
[rad, rad/s]; points, the model's geometry points (n_s, n_t, n_pts, n_dim) [m]; tip
(n_s, n_t, n_dim) [m]; wall (n_s, n_t, n_wall) and obstacles (n_s, n_t, n_bodies, n_obs)
signed distances [m] (positive clear); torque, the joint torques (n_s, n_t, n) [N m] (a
leading axis of one when they are the same for every sample: the forward formulation's
planned torques; per sample in the inverse formulation, where they follow from the path);
limit_states, the states on the joint-limit grid (n_s, n_f, 2n) when a formulation keeps
its joint limits on a grid finer than the task grid (`check_grid`: the closed loop's
tracked motion), else None.

The check grid (`check_grid`): certify replays a plan on a grid FINE_FACTOR times finer
than the task grid, so that a violation between grid times is reported, not hidden; the
closed loop's statistical joint-limit rows are imposed on the same times.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.errors import SimulationError
from motionuq.models.base import ArmModel, Systems, integrates_per_sample
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.split import SplitSystems
from motionuq.nlp.splines import ClampedSpline

FINE_FACTOR = 10
"""The check grid has FINE_FACTOR intervals in every task-grid interval (`check_grid`)."""


def check_grid(grid: NDArray) -> NDArray:
    """The check grid (FINE_FACTOR (n_t - 1) + 1,) [s] of a uniform task grid (n_t,) [s]:
    evenly spaced from grid[0] to grid[-1] (certify's times), every FINE_FACTOR-th time
    the task grid's own (they agree to the last bit or two of the evenly spaced ones)."""
    grid = np.asarray(grid, dtype=float)
    fine = np.linspace(grid[0], grid[-1], FINE_FACTOR * (len(grid) - 1) + 1)
    fine[::FINE_FACTOR] = grid
    return fine


class _OutputViews:
    """The q and qd of outputs that have `states` (see SampleOutputs)."""

    states: NDArray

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
    """Every sample's outputs on the grid, values only (shapes in the module docstring)."""

    states: NDArray
    points: NDArray
    tip: NDArray
    wall: NDArray
    obstacles: NDArray
    torque: NDArray | None = None
    limit_states: NDArray | None = None


@dataclass(frozen=True)
class SampleTangents(_OutputViews):
    """Every sample's outputs on the grid with their tangents, as real `Dual` pairs.

    states_dual, points_dual, tip_dual, wall_dual, obstacles_dual, torque_dual,
    limit_states_dual: the fields of `SampleOutputs` (same units and value shapes) with
    tangents (..., n_dir). The attributes
    of `SampleOutputs` (`states`, `points`, `tip`, `wall`, `obstacles`) are here in the
    complex-step form (value + i h tangent, direction axis second), built on first access.
    """

    states_dual: Dual
    points_dual: Dual
    tip_dual: Dual
    wall_dual: Dual
    obstacles_dual: Dual
    torque_dual: Dual | None = None
    limit_states_dual: Dual | None = None

    @cached_property
    def limit_states(self) -> NDArray | None:
        return None if self.limit_states_dual is None else self.limit_states_dual.complex_step()

    @cached_property
    def torque(self) -> NDArray | None:
        return None if self.torque_dual is None else self.torque_dual.complex_step()

    @cached_property
    def states(self) -> NDArray:
        return self.states_dual.complex_step()

    @cached_property
    def points(self) -> NDArray:
        return self.points_dual.complex_step()

    @cached_property
    def tip(self) -> NDArray:
        return self.tip_dual.complex_step()

    @cached_property
    def wall(self) -> NDArray:
        return self.wall_dual.complex_step()

    @cached_property
    def obstacles(self) -> NDArray:
        return self.obstacles_dual.complex_step()


def sample_systems(
    model: ArmModel, theta: NDArray, workers: int = 1
) -> tuple[NDArray, Systems]:
    """theta as floats (n_s, n_p) and the model's batch of arms for it: one arm per sample,
    or the nominal arm when n_p = 0 (then exactly one sample). workers >= 2: a batch of two
    or more arms that integrates sample by sample (`integrates_per_sample`) integrates its
    motion in up to that many parts on as many cores once motions are expensive
    (`motionuq.models.split`; the numbers are the same, bit for bit)."""
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    if not theta.shape[1] and theta.shape[0] != 1:
        raise ValueError("a deterministic problem has exactly one sample")
    if not theta.shape[1]:
        return theta, model.nominal()
    systems = model.systems(theta)
    if workers >= 2 and len(theta) >= 2 and integrates_per_sample(systems):
        return theta, SplitSystems(model, theta, workers, systems)
    return theta, systems


def inverse_dynamics_dual(systems: Systems, q: Dual, qd: Dual, qdd: Dual) -> Dual:
    """Torques (..., n_s, n) [N m] of q, qd, qdd (..., n_s, n) with their tangents (...,
    n_s, n, n_dir) by the chain rule through the model's inverse-dynamics Jacobians:
    dtau = J_q dq + J_qd dqd + J_qdd dqdd (values alone when q has no tangent)."""
    if q.tangent is None:
        return Dual(systems.inverse_dynamics(q.value, qd.value, qdd.value))
    tau, j_q, j_qd, j_qdd = systems.inverse_dynamics_jacobians(q.value, qd.value, qdd.value)
    tangent = j_q @ q.tangent + j_qd @ qd.tangent + j_qdd @ qdd.tangent
    return Dual(tau, tangent)


def with_parameters(
    error: SimulationError, paths: tuple[str, ...], theta: NDArray
) -> SimulationError:
    """The same error, naming the uncertain parameter values (paths -> theta row) of the
    failing sample (unchanged when it names none, or for the nominal arm)."""
    if error.sample is None or not paths or theta.shape[-1] != len(paths):
        return error
    values = dict(zip(paths, theta[error.sample], strict=True))
    message = str(error).split("; ")[0]
    return SimulationError(message, sample=error.sample, time=error.time, parameters=values)


class Formulation(Protocol):
    """Decision variables -> per-sample outputs with tangents (see the module docstring)."""

    @property
    def name(self) -> str:
        """`forward` (open-loop torques), `inverse` (a joint path, torques by inverse
        dynamics) or `closed-loop` (a joint path tracked by PD feedback)."""
        ...

    @property
    def plans_path(self) -> bool:
        """The decision spline is the joint path (its ends fixed; torques per sample)."""
        ...

    @property
    def model(self) -> ArmModel: ...

    @property
    def spline(self) -> ClampedSpline:
        """The decision spline (its knots and degree are the result file's /solution)."""
        ...

    @property
    def grid(self) -> NDArray:
        """The task grid (n_t,) [s]."""
        ...

    @property
    def integrator(self) -> FixedStepIntegrator | None:
        """The fixed-step integrator of the propagation (None when nothing is integrated)."""
        ...

    @property
    def n_samples(self) -> int: ...

    @property
    def n_joints(self) -> int: ...

    @property
    def n_directions(self) -> int:
        """n_x: the number of decision variables."""
        ...

    @property
    def grid_design(self) -> NDArray:
        """B (n_t, n_ctrl): the decision spline on the grid, spline(grid) = B @ x."""
        ...

    def outputs(
        self, control_points: NDArray, with_directions: bool = False
    ) -> SampleOutputs | SampleTangents:
        """Every sample's outputs for the decision variables (n_ctrl, n_joints)."""
        ...

    def torque_on_grid(self, control_points: NDArray) -> NDArray:
        """The nominal torques (n_t, n_joints) [N m] on the grid."""
        ...

    def plan_of(self, x: NDArray) -> NDArray:
        """The plan, control points (n_ctrl, n_joints), of the decision vector x (n_dir,)."""
        ...

    def decision_of(self, control_points: NDArray) -> NDArray:
        """The decision vector x (n_dir,) of a plan (n_ctrl, n_joints)."""
        ...
