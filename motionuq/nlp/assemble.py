"""The one place that reads problem-spec fields and builds the numerical objects.

problem file -> `motionuq.spec.Problem` -> arm model and environment (`motionuq.models`,
by the problem's kind), decision spline, gPC collocation, formulation, PlanningProblem.
Everything downstream takes these objects, not the spec.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.models import ArmModel, Environment, build_environment, build_model
from motionuq.models.base import JointFeedback, JointLimits, joint_limits_of
from motionuq.nlp.closedloop import ClosedLoopFormulation
from motionuq.nlp.forward import ForwardFormulation
from motionuq.nlp.inverse import InverseFormulation
from motionuq.nlp.program import ConstraintSettings, GpcSetup, PlanningProblem
from motionuq.nlp.splines import ClampedSpline
from motionuq.spec import (
    DEFAULT_MAX_LOO_ERROR,
    Constraints,
    Objective,
    Problem,
    Solver,
    UncertainParameter,
    collocation_size,
)
from motionuq.uq.basis import OrthonormalBasis, hyperbolic_indices
from motionuq.uq.collocation import collocation_nodes
from motionuq.uq.distributions import Distribution, JointDistribution, make_distribution
from motionuq.uq.lscm import LSCMFit

# Worst-case constraints: the surrogate is minimised over this many points per uncertain
# parameter (1-D), or this many points in all (several parameters; corners included).
WORST_CASE_POINTS_1D = 201
WORST_CASE_POINTS_ND_LOG2 = 9  # 512 Sobol points
# Chance constraints: the surrogate is sampled at this many scrambled Sobol points (fixed
# seed: the problem's), so a probability of 0.99 rests on a tail of 41 systems.
CHANCE_POINTS = 4096
# The default integration step when the problem gives none: at most duration / this.
DEFAULT_STEPS_PER_TASK = 200


@dataclass(frozen=True)
class Built:
    """The numerical objects of one problem, and the settings read from it.

    `problem` is kept for what is written to files (its resolved YAML, its name); every
    setting the numerics need is one of the properties below, read here and only here.
    """

    problem: Problem
    model: ArmModel
    environment: Environment
    spline: ClampedSpline
    grid: NDArray
    gpc: GpcSetup | None
    sample_workers: int = 1
    """Cores an uncertain formulation may split its batch's motion over (`solve --workers`;
    `motionuq.models.split`: the same numbers, sooner)."""
    implicit_step: float | None = None
    """[s] The implicit closed loop's regular step, fixed by the step rule along a plan
    (`motionuq.nlp.steprule.with_step`); None: the knot rule's (`implicit.accurate_step`)."""

    @property
    def is_uncertain(self) -> bool:
        return self.problem.is_uncertain

    @property
    def is_inverse(self) -> bool:
        """The inverse formulation: the decision spline is the joint path."""
        return self.problem.formulation == "inverse"

    @property
    def feedback(self) -> JointFeedback | None:
        """The PD gains of `controller` (closed loop), None for an open-loop plan."""
        controller = self.problem.controller
        if controller is None:
            return None
        return JointFeedback(np.array(controller.kp, float), np.array(controller.kd, float))

    @property
    def is_closed_loop(self) -> bool:
        """A joint path tracked by PD feedback (`formulation: inverse` with a controller)."""
        return self.problem.controller is not None

    @property
    def paths(self) -> tuple[str, ...]:
        """The uncertain parameter paths (n_p,), () for a deterministic problem."""
        return self.problem.uncertainty.paths if self.problem.is_uncertain else ()

    @property
    def joint(self) -> JointDistribution:
        """The joint distribution of the uncertain inputs (uncertain problems only)."""
        return joint_distribution(self.problem)

    @property
    def torque_limits(self) -> tuple[NDArray, NDArray]:
        """Lower and upper torque limits (n_joints,) [N m]."""
        return torque_bounds(self.problem)

    @property
    def joint_limits(self) -> JointLimits | None:
        """The joints' position [rad] and velocity [rad/s] limits (n_joints,) each, from the
        model (a URDF's), None when the arm has none (a planar arm)."""
        return joint_limits_of(self.model)

    @property
    def q_target(self) -> NDArray:
        """Terminal joint angles q_f (n_joints,) [rad]."""
        return np.array(self.problem.task.qf, dtype=float)

    @property
    def qd_target(self) -> NDArray:
        """Terminal joint rates qd_f (n_joints,) [rad/s]."""
        return np.array(self.problem.task.qdf, dtype=float)

    @property
    def duration(self) -> float:
        """t_f [s]."""
        return float(self.problem.task.duration)

    @property
    def constraints(self) -> Constraints:
        return self.problem.constraints

    @property
    def objective(self) -> Objective:
        return self.problem.objective

    @property
    def solver(self) -> Solver:
        return self.problem.solver

    @property
    def seed(self) -> int:
        return int(self.problem.numerics.seed)

    @property
    def reference(self) -> str:
        """The true-dynamics reference integrator, `numerics.reference`."""
        return self.problem.numerics.reference

    @property
    def max_loo_error(self) -> float:
        """Largest accepted leave-one-out error of a converged plan's surrogate
        (`uncertainty.max_loo_error`; see `motionuq.planning.record.outcome_record`)."""
        uncertainty = self.problem.uncertainty
        return DEFAULT_MAX_LOO_ERROR if uncertainty is None else float(uncertainty.max_loo_error)


def distribution(parameter: UncertainParameter) -> Distribution:
    """The uq distribution of one uncertain parameter of the spec."""
    return make_distribution(parameter.distribution, parameter.params)


def joint_distribution(problem: Problem) -> JointDistribution:
    return JointDistribution([distribution(p) for p in problem.uncertainty.parameters])


def decision_spline(problem: Problem) -> ClampedSpline:
    """The spline of the decision variables (the torques, eq. 3) on [0, duration]."""
    return ClampedSpline(
        problem.task.duration, problem.controls.degree, problem.controls.control_points
    )


def time_grid(problem: Problem) -> NDArray:
    return np.linspace(0.0, problem.task.duration, problem.task.time_points)


def gpc_setup(problem: Problem) -> GpcSetup | None:
    """Basis, collocation points (n_cp = ceil(factor * n_b)) and the factored LSCM fit."""
    if not problem.is_uncertain:
        return None
    uncertainty = problem.uncertainty
    joint = joint_distribution(problem)
    truncation = uncertainty.truncation
    indices = hyperbolic_indices(
        joint.n_p, uncertainty.order, truncation.q_norm, truncation.max_interaction
    )
    basis = OrthonormalBasis(joint, indices)
    n_cp = max(basis.n_b, collocation_size(basis.n_b, uncertainty.collocation.factor))
    rng = np.random.default_rng(problem.numerics.seed)
    nodes, weights = collocation_nodes(basis, n_cp, uncertainty.collocation.rule, rng)
    fit = LSCMFit(basis, nodes, weights)
    return GpcSetup(
        basis=basis, fit=fit, nodes=nodes, theta=joint.to_physical(nodes), paths=uncertainty.paths
    )


def build(problem: Problem, model: ArmModel | None = None) -> Built:
    """The numerical objects of a problem; `model` replaces the one its kind names."""
    return Built(
        problem=problem,
        model=build_model(problem) if model is None else model,
        environment=build_environment(problem),
        spline=decision_spline(problem),
        grid=time_grid(problem),
        gpc=gpc_setup(problem),
    )


def max_step(problem: Problem) -> float:
    """Largest integration step [s]: the file's, else duration / DEFAULT_STEPS_PER_TASK."""
    if problem.numerics.max_step is not None:
        return float(problem.numerics.max_step)
    return problem.task.duration / DEFAULT_STEPS_PER_TASK


def formulation(
    built: Built, deterministic: bool = False
) -> ForwardFormulation | InverseFormulation | ClosedLoopFormulation:
    """The formulation (the problem's `formulation` and `controller`) over the collocation
    samples, or over the nominal arm alone.

    The nominal arm tracks a closed-loop plan exactly (its feedforward is its own inverse
    dynamics, its start the path's), so the deterministic closed-loop problem is the
    inverse formulation's, solved without integrating anything: same objective and
    constraints, to the integration error of the closed loop."""
    nominal = deterministic or built.gpc is None
    theta = np.empty((1, 0)) if nominal else built.gpc.theta
    task = built.problem.task
    if built.is_closed_loop and not nominal:
        return ClosedLoopFormulation(
            built.model,
            built.spline,
            built.grid,
            theta,
            built.environment,
            q0=built.model.q0,
            qd0=built.model.qd0,
            qf=np.array(task.qf, dtype=float),
            qdf=np.array(task.qdf, dtype=float),
            feedback=built.feedback,
            method=built.problem.numerics.method,
            max_step=max_step(built.problem),
            workers=1 if nominal else built.sample_workers,
            integrator=built.problem.numerics.closed_loop_integrator,
            implicit_step=built.implicit_step,
        )
    if built.is_inverse:
        return InverseFormulation(
            built.model,
            built.spline,
            built.grid,
            theta,
            built.environment,
            q0=built.model.q0,
            qd0=built.model.qd0,
            qf=np.array(task.qf, dtype=float),
            qdf=np.array(task.qdf, dtype=float),
        )
    return ForwardFormulation(
        built.model,
        built.spline,
        built.grid,
        theta,
        built.environment,
        method=built.problem.numerics.method,
        max_step=max_step(built.problem),
        workers=1 if nominal else built.sample_workers,
    )


def worst_case_points(built: Built) -> NDArray:
    """Standard points (n_set, n_p) over which worst-case constraints minimise the surrogate:
    an even grid (1-D) or the box corners plus a Sobol set (several parameters), over the
    support of bounded inputs and the central `coverage` box of unbounded ones."""
    joint = built.gpc.basis.distribution
    low, high = joint.standard_box(built.problem.constraints.coverage)
    n_p = joint.n_p
    if n_p == 1:
        return np.linspace(low[0], high[0], WORST_CASE_POINTS_1D)[:, None]
    from scipy.stats import qmc

    corners = np.array(np.meshgrid(*[[lo, hi] for lo, hi in zip(low, high, strict=True)]))
    corners = corners.reshape(n_p, -1).T
    sobol = qmc.Sobol(n_p, scramble=True, rng=np.random.default_rng(built.problem.numerics.seed))
    inner = low + (high - low) * sobol.random_base2(WORST_CASE_POINTS_ND_LOG2)
    return np.concatenate([corners, inner])


def chance_points(built: Built) -> NDArray:
    """Standard points (CHANCE_POINTS, n_p) at which chance constraints sample the
    surrogate: scrambled Sobol points through the inverse CDFs (seeded by the problem)."""
    from motionuq.uq.collocation import sobol_standard_points

    rng = np.random.default_rng(built.seed)
    return sobol_standard_points(built.gpc.basis, CHANCE_POINTS, rng)


def planning_problem(
    built: Built,
    deterministic: bool = False,
    weights: dict[str, float] | None = None,
    margin: float = 0.0,
    max_terminal_std: float | None = None,
    torque_margin: float = 0.0,
    joint_margin: float = 0.0,
) -> PlanningProblem:
    """The NLP (4) (deterministic) or (17) of the problem; `max_terminal_std` [m] adds
    the inequality ||terminal tip-error std|| <= max_terminal_std (the epsilon sweep);
    margin [m], torque_margin [N m] and joint_margin [rad, rad/s] tighten the geometric,
    the statistical torque and the joint-limit rows (certify-and-tighten)."""
    problem = built.problem
    gpc = None if deterministic else built.gpc
    c = problem.constraints
    settings = ConstraintSettings(
        mode=c.mode if gpc is not None else "sigma",
        sigma_factor=c.sigma_factor,
        terminal=c.terminal,
        margin=margin,
        torque_margin=torque_margin,
        joint_margin=joint_margin,
        worst_case_points=worst_case_points(built)
        if gpc is not None and c.mode == "worst-case"
        else None,
        probability=float(c.probability),
        chance_points=chance_points(built) if gpc is not None and c.mode == "chance" else None,
        max_terminal_std=None if max_terminal_std is None else float(max_terminal_std),
    )
    objective = problem.objective
    if weights is None:
        weights = {
            "effort": objective.effort,
            "terminal_variance": objective.terminal_variance,
            "terminal_mean_error": objective.terminal_mean_error,
            "power": objective.power,
        }
    qf = np.array(problem.task.qf, dtype=float)
    return PlanningProblem(
        formulation(built, deterministic=gpc is None),
        gpc,
        weights,
        settings,
        q_target=qf,
        qd_target=np.array(problem.task.qdf, dtype=float),
        tip_target=built.model.tip_at(qf),
        torque_limits=torque_bounds(problem) if built.is_inverse else None,
        joint_limits=built.joint_limits,
    )


def torque_bounds(problem: Problem) -> tuple[NDArray, NDArray]:
    """Lower and upper torque limits (n_joints,) [N m]."""
    limits = np.array(problem.controls.torque_limits, dtype=float)
    return limits[:, 0], limits[:, 1]
