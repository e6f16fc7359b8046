"""Plain records of what a command computed; `motionuq.output.hdf5` writes and reads them.

Shapes use n_t grid times, n joints, n_b basis terms, n_cp collocation points, n_p
uncertain parameters, n_obs obstacles, n_states = 2n ([q, qd]). Deterministic records
have n_b = n_cp = 1, n_p = 0 and zero standard deviations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

# converged: SLSQP converged and nothing known breaks a constraint or rests on a rejected
# surrogate; not-converged: iteration limit or stalled line search; infeasible: SLSQP ended
# with a constraint violated; not-certified: a constraint is broken on the true dynamics
# (certify-and-tighten could not repair it); inaccurate: a statistic rests on a gPC
# surrogate whose leave-one-out error exceeds `uncertainty.max_loo_error`; failed: the
# dynamics could not be integrated; simulated: `motionuq simulate` (no optimisation).
STATUSES = (
    "converged",
    "not-converged",
    "infeasible",
    "not-certified",
    "inaccurate",
    "failed",
    "simulated",
)


@dataclass
class GpcRecord:
    """The gPC expansion behind the statistics (paper eqs. 8, 15-16).

    multi_indices (n_b, n_p); nodes (n_cp, n_p) standard collocation points; weights
    (n_cp,) fit weights (ones for an unweighted fit); coefficients (n_b, n_t, n_states)
    of the relative states; loo_error (n_t, n_states) leave-one-out error of each fit
    (normalised, 0 where the output is constant); paths (n_p,) the parameter paths;
    distributions (n_p,) their names; condition_number of the weighted collocation matrix.
    """

    multi_indices: NDArray
    nodes: NDArray
    weights: NDArray
    coefficients: NDArray
    loo_error: NDArray
    paths: tuple[str, ...] = ()
    distributions: tuple[str, ...] = ()
    condition_number: float = 1.0


@dataclass
class PlanRecord:
    """One plan and its statistics: the content of a result file (SPEC "Result file").

    control_points (n_ctrl, n) [N m]; knots (n_ctrl + degree + 1,); time (n_t,) [s];
    torque (n_t, n) [N m] (the nominal arm's); torque_mean, torque_std (n_t, n) [N m] of the
    uncertain torques (the inverse formulation), else None; q_mean, q_std, qd_mean, qd_std
    (n_t, n); tip_mean, tip_std (n_t, n_dim) [m] (n_dim = 2 planar, 3 spatial);
    terminal_error_mean, terminal_error_std (n_dim,) [m] of e = tip_ref - tip(t_f) (eqs.
    19-20); wall_mean, wall_std (n_t, n_wall) [m] distances to the wall (planar: of joints
    1..n; spatial: of every collision sphere to every half-space); obstacle_mean,
    obstacle_std (n_t, n_bodies, n_obs) [m] (planar: the n links; spatial: the spheres).
    objective: each term's value and `total`; constraints: `max_violation` [m, rad, rad/s
    or N m] (<= 0 feasible), `joint_violation` [rad or rad/s] of the joint limits and
    others; timing: `wall_seconds`, `function_evaluations`, `gradient_evaluations`,
    `iterations`, ...; attrs: anything else to store as root
    attributes (versions, problem hash, seed). sections: named groups of attrs
    (`monte_carlo`, `certify`, `sobol`, ...) and arrays (name -> {attr or array}).
    """

    problem_yaml: str
    status: str
    message: str
    control_points: NDArray
    knots: NDArray
    degree: int
    time: NDArray
    torque: NDArray
    q_mean: NDArray
    q_std: NDArray
    qd_mean: NDArray
    qd_std: NDArray
    tip_mean: NDArray
    tip_std: NDArray
    terminal_error_mean: NDArray
    terminal_error_std: NDArray
    wall_mean: NDArray
    wall_std: NDArray
    obstacle_mean: NDArray
    obstacle_std: NDArray
    gpc: GpcRecord
    objective: dict[str, float] = field(default_factory=dict)
    constraints: dict[str, float] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    sections: dict[str, dict[str, Any]] = field(default_factory=dict)
    created: str = ""
    torque_mean: NDArray | None = None  # (n_t, n) [N m] when the torques are uncertain
    torque_std: NDArray | None = None  # (n_t, n) [N m] (the inverse formulation)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"unknown status {self.status!r}; valid: {STATUSES}")

    @property
    def n_joints(self) -> int:
        return int(np.shape(self.control_points)[1])


@dataclass
class ParetoPoint:
    """One solved point of a sweep: its weight w on effort (1 - w on terminal variance),
    or in an epsilon sweep lambda_k and the bound epsilon [m] on its terminal tip-error
    std norm (NaN for weighted points and for the two anchors, which have no bound)."""

    index: int
    weight: float
    plan: PlanRecord
    epsilon: float = float("nan")

    @property
    def effort(self) -> float:
        return float(self.plan.objective.get("effort", np.nan))

    @property
    def terminal_variance(self) -> float:
        return float(self.plan.objective.get("terminal_variance", np.nan))


@dataclass
class ParetoRecord:
    """A Pareto sweep: the resolved problem, the planned weights (lambda_k of an epsilon
    sweep), the points solved so far and the method (`weighted` or `epsilon`)."""

    problem_yaml: str
    weights: NDArray
    points: dict[int, ParetoPoint] = field(default_factory=dict)
    attrs: dict[str, Any] = field(default_factory=dict)
    method: str = "weighted"


@dataclass(frozen=True)
class ExportHeader:
    """What an exported trajectory says about itself (`motionuq export`, every format).

    status, message: the result's (`forced` True when a plan that is not `converged` was
    exported with `--force`); problem_sha256: SHA-256 of the resolved problem; name,
    robot (a robot of example-robot-data, a URDF path, or `planar-serial, N links`),
    kind (`system.kind`), formulation, controller (`none` or `pd`); kp [N m/rad], kd
    [N m s/rad] (n,) of a closed loop, else None; rate_hz [1/s], duration_s [s], samples
    (rate × duration + 1); motion and effort_source: how the columns were made (module
    docstring of `motionuq.commands.export`); torque_lower, torque_upper [N m],
    position_lower, position_upper [rad], velocity_limit [rad/s] (n,) each, None where
    the arm has no such limit; source: the result file; motionuq_version.
    """

    status: str
    message: str
    forced: bool
    problem_sha256: str
    name: str
    robot: str
    kind: str
    formulation: str
    controller: str
    kp: tuple[float, ...] | None
    kd: tuple[float, ...] | None
    rate_hz: float
    duration_s: float
    samples: int
    motion: str
    effort_source: str
    torque_lower: tuple[float, ...]
    torque_upper: tuple[float, ...]
    position_lower: tuple[float | None, ...] | None
    position_upper: tuple[float | None, ...] | None
    velocity_limit: tuple[float | None, ...] | None
    source: str
    motionuq_version: str


@dataclass(frozen=True)
class SampledPlan:
    """A plan sampled at a controller's rate: n_k = rate × duration + 1 sample times
    time (n_k,) [s] from 0 to t_f (the last exactly t_f); positions [rad], velocities
    [rad/s], accelerations [rad/s^2] and effort [N m], each (n_k, n); joint_names (n,)."""

    header: ExportHeader
    joint_names: tuple[str, ...]
    time: NDArray
    positions: NDArray
    velocities: NDArray
    accelerations: NDArray
    effort: NDArray
