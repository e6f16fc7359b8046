"""SLSQP on the NLPs (4) and (17), with exact gradients, scaling, starts and warm start.

SLSQP sees x = P / tau_max_j (control points of order one, per joint), the objective divided by
its magnitude at the start, distances divided by a tenth of the arm's reach, terminal
residuals in rad and rad/s as they are, joint-limit rows in rad and in units of the
joint's velocity limit. The scaling never reaches what is reported:
every reported number is recomputed from the plan in physical units.

A failed solve is a value, not an exception: `SolveResult.status` is one of `converged`,
`not-converged` (iteration limit, line search stopped), `infeasible` (SLSQP finished, or
stopped, with a constraint violated) or `failed` (the dynamics could not be integrated,
or SLSQP broke down), with a message.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from motionuq.errors import SimulationError
from motionuq.nlp.assemble import Built
from motionuq.nlp.program import Evaluation, PlanningProblem

FEASIBILITY_TOLERANCE = 1e-6  # [m] distances, [rad] / [rad/s] terminal residuals
_SLSQP_MESSAGES_NOT_CONVERGED = {8, 9}
_SLSQP_INFEASIBLE = {4}
ANGLE_SCALE = 1.0  # [rad] the scale of a joint-path control point (inverse formulation)

ProgressCallback = Callable[[dict], None]


@dataclass
class SolveResult:
    """Outcome of one SLSQP run (or the best of several starts).

    control_points (n_ctrl, n) [N m]; evaluation: the problem at that plan (physical
    units); counters: SLSQP iterations, function and gradient evaluations; seconds: wall
    time; starts: one summary dict per start tried.
    """

    control_points: NDArray
    status: str
    message: str
    evaluation: Evaluation | None
    iterations: int = 0
    function_evaluations: int = 0
    gradient_evaluations: int = 0
    seconds: float = 0.0
    propagations: int = 0

    @property
    def max_violation(self) -> float:
        return max_violation(self.evaluation)


def max_violation(evaluation: Evaluation | None) -> float:
    """Largest violation over the constraints [m or rad]; <= 0 feasible (SPEC)."""
    if evaluation is None:
        return float("inf")
    worst = -np.min(evaluation.inequality) if evaluation.inequality.size else -np.inf
    residual = np.max(np.abs(evaluation.equality)) if evaluation.equality.size else -np.inf
    # An equality counts as violated beyond the feasibility tolerance.
    return float(max(worst, residual - FEASIBILITY_TOLERANCE))


class _Scaled:
    """Caches one propagation per x and exposes SLSQP's scaled fun / jac / constraints."""

    def __init__(
        self,
        problem: PlanningProblem,
        torque_scale: NDArray,
        length_scale: float,
        shape: tuple[int, int],
    ) -> None:
        self.problem = problem
        self.torque_scale = torque_scale
        self.length_scale = length_scale
        self.shape = shape
        self.objective_scale = 1.0
        self.eager_gradients = True
        self._x: NDArray | None = None
        self._evaluation: Evaluation | None = None
        self._has_gradient = False
        self.function_evaluations = 0
        self.gradient_evaluations = 0
        self.propagations = 0
        self.last_failure: str | None = None
        self._good: Evaluation | None = None

    def plan(self, x: NDArray) -> NDArray:
        return self.problem.formulation.plan_of(np.asarray(x) * self.torque_scale)

    def row_scale(self, evaluation: Evaluation) -> NDArray | float:
        """The scale of every inequality row: the length scale, the torque-limit rows of
        a joint-path plan their joint's limit magnitude [N m], the joint-limit rows 1 rad
        (positions) and the joint's velocity limit [rad/s] (velocities)."""
        if evaluation.torque_rows is None and evaluation.joint_rows is None:
            return self.length_scale
        scale = np.full(evaluation.inequality.size, self.length_scale)
        if evaluation.torque_rows is not None:
            scale[evaluation.torque_rows] = self.problem.torque_row_scale()
        if evaluation.joint_rows is not None:
            scale[evaluation.joint_rows] = self.problem.joint_row_scale()
        return scale

    def evaluation(self, x: NDArray, gradient: bool) -> Evaluation:
        same = self._x is not None and np.array_equal(x, self._x)
        if same and (self._has_gradient or not gradient):
            return self._evaluation
        # SLSQP asks for the gradient at nearly every point where it evaluates the
        # functions, and one propagation with sensitivities also yields the values:
        # computing both at once saves a separate value-only propagation per iteration.
        gradient = gradient or self.eager_gradients
        self.propagations += 1
        try:
            evaluation = self.problem.evaluate(self.plan(x), with_gradient=gradient)
        except SimulationError as error:
            if self._good is None:
                raise
            # A trial point whose dynamics cannot be integrated: tell SLSQP it is far
            # worse and far more infeasible than the last point, so its line search backs
            # off; the last error is kept for the message if the solve ends there.
            self.last_failure = str(error)
            evaluation = self._penalty(self._good)
            gradient = True
        else:
            self._good = evaluation
        self._x, self._evaluation, self._has_gradient = np.array(x), evaluation, gradient
        return evaluation

    def _penalty(self, reference: Evaluation) -> Evaluation:
        big = 1e6
        return Evaluation(
            terms=dict(reference.terms),
            total=reference.total + big * self.objective_scale,
            inequality=np.full_like(reference.inequality, -big * self.length_scale),
            equality=np.full_like(reference.equality, big),
            total_gradient=np.zeros(self.problem.n_x),
            inequality_jacobian=np.zeros((reference.inequality.size, self.problem.n_x)),
            equality_jacobian=np.zeros((reference.equality.size, self.problem.n_x)),
        )

    def fun(self, x: NDArray) -> float:
        return self.evaluation(x, False).total / self.objective_scale

    def jac(self, x: NDArray) -> NDArray:
        return self.evaluation(x, True).total_gradient * (self.torque_scale / self.objective_scale)

    def ineq(self, x: NDArray) -> NDArray:
        evaluation = self.evaluation(x, False)
        return evaluation.inequality / self.row_scale(evaluation)

    def ineq_jac(self, x: NDArray) -> NDArray:
        evaluation = self.evaluation(x, True)
        scale = np.reshape(self.row_scale(evaluation), (-1, 1))
        return evaluation.inequality_jacobian * (self.torque_scale / scale)

    def eq(self, x: NDArray) -> NDArray:
        return self.evaluation(x, False).equality

    def eq_jac(self, x: NDArray) -> NDArray:
        return self.evaluation(x, True).equality_jacobian * self.torque_scale


def natural_objective_scale(problem: PlanningProblem, joint_scale: NDArray, reach: float) -> float:
    """A magnitude the objective has for typical plans, so SLSQP sees values of order one.

    Per term: effort n_t sum_j (0.3 tau_max_j)^2; terminal variance (0.05 reach)^2;
    terminal mean error 0.05 reach; power n_t sum_j 0.3 tau_max_j [1 rad/s]; weighted
    and summed. Fixed per
    problem (not the value at the start: a zero-torque start has zero effort), it changes
    nothing that is reported.
    """
    n_t = len(problem.formulation.grid)
    joint_scale = np.asarray(joint_scale, dtype=float)
    typical = {
        "effort": n_t * float(np.sum((0.3 * joint_scale) ** 2)),
        "terminal_variance": (0.05 * reach) ** 2,
        "terminal_mean_error": 0.05 * reach,
        "power": n_t * 0.3 * float(np.sum(joint_scale)),
    }
    return float(sum(w * typical[k] for k, w in problem.weights.items())) or 1.0


def run_slsqp(
    problem: PlanningProblem,
    x0: NDArray,
    lower: NDArray,
    upper: NDArray,
    max_iterations: int = 300,
    tolerance: float = 1e-8,
    progress: ProgressCallback | None = None,
    label: str = "",
    objective_scale: float | None = None,
    length_scale: float | None = None,
) -> SolveResult:
    """One SLSQP run from control points x0 (n_ctrl, n) with per-joint torque bounds (n,).

    A joint-path plan (inverse or closed-loop: control points [rad]): no bounds on its variables
    (its torque limits are constraint rows of the problem), each scaled by 1 rad, and its
    four end control points held at their fixed values."""
    start = time.perf_counter()
    x0 = np.asarray(x0, dtype=float)
    formulation = problem.formulation
    inverse = formulation.plans_path  # a joint path (inverse or closed-loop)
    # Per-joint torque scale: the larger limit magnitude (or the start's size if unbounded).
    joint_scale = np.maximum(np.abs(lower), np.abs(upper))
    if inverse:  # the start's nominal torques, not its angles
        fallback = max(1.0, float(np.max(np.abs(formulation.torque_on_grid(x0)))))
    else:
        fallback = max(1.0, float(np.max(np.abs(x0))))
    joint_scale = np.where(np.isfinite(joint_scale) & (joint_scale > 0), joint_scale, fallback)
    reach = formulation.model.reach
    if inverse:
        torque_scale = np.full(problem.n_x, ANGLE_SCALE)  # per variable: a typical angle
        bounds = None
        x0 = formulation.plan_of(formulation.decision_of(x0))  # the fixed ends
        x_start = formulation.decision_of(x0) / torque_scale
    else:
        torque_scale = np.tile(joint_scale, x0.shape[0])  # per variable, row-major over P
        bounds = [
            (
                lo / scale if np.isfinite(lo) else None,
                hi / scale if np.isfinite(hi) else None,
            )
            for _ in range(x0.shape[0])
            for lo, hi, scale in zip(lower, upper, joint_scale, strict=True)
        ]
        x_start = np.clip(x0, lower, upper).ravel() / torque_scale
    scaled = _Scaled(problem, torque_scale, length_scale or 0.1 * reach, x0.shape)
    try:
        first = scaled.evaluation(x_start, False)
    except SimulationError as err:
        return SolveResult(
            x0,
            "failed",
            f"the initial guess cannot be simulated: {err}",
            None,
            seconds=time.perf_counter() - start,
        )
    scaled.objective_scale = objective_scale or natural_objective_scale(problem, joint_scale, reach)
    constraints = []
    if first.inequality.size:
        constraints.append({"type": "ineq", "fun": scaled.ineq, "jac": scaled.ineq_jac})
    if first.equality.size:
        constraints.append({"type": "eq", "fun": scaled.eq, "jac": scaled.eq_jac})
    iteration = [0]

    def callback(xk: NDArray) -> None:
        iteration[0] += 1
        if progress is not None:
            ev = scaled.evaluation(xk, False)
            progress(
                {
                    "label": label,
                    "iteration": iteration[0],
                    "objective": ev.total,
                    "violation": max_violation(ev),
                }
            )

    try:
        result = minimize(
            scaled.fun,
            x_start,
            jac=scaled.jac,
            method="SLSQP",
            bounds=bounds,
            constraints=constraints,
            callback=callback,
            options={"maxiter": max_iterations, "ftol": tolerance},
        )
    except SimulationError as err:
        return SolveResult(
            x0,
            "failed",
            f"the dynamics failed during the solve: {err}",
            None,
            iteration[0],
            scaled.function_evaluations,
            scaled.gradient_evaluations,
            time.perf_counter() - start,
        )
    scaled.function_evaluations, scaled.gradient_evaluations = int(result.nfev), int(result.njev)
    plan = scaled.plan(result.x)
    if not inverse:
        plan = np.clip(plan, lower, upper)
    try:
        final = problem.evaluate(plan)
    except SimulationError as err:
        return SolveResult(
            plan,
            "failed",
            f"the solution cannot be simulated: {err}",
            None,
            int(result.nit),
            scaled.function_evaluations,
            scaled.gradient_evaluations,
            time.perf_counter() - start,
        )
    violation = max_violation(final)
    feasible = violation <= FEASIBILITY_TOLERANCE
    code = int(result.status)
    if code == 0:
        status = "converged" if feasible else "infeasible"
    elif code in _SLSQP_MESSAGES_NOT_CONVERGED:
        status = "not-converged" if feasible else "infeasible"
    elif code in _SLSQP_INFEASIBLE:
        status = "infeasible"
    else:
        status = "failed"
    message = f"SLSQP: {result.message} (status {code}); max violation {violation:.3g}"
    return SolveResult(
        plan,
        status,
        message,
        final,
        int(result.nit),
        scaled.function_evaluations,
        scaled.gradient_evaluations,
        time.perf_counter() - start,
        scaled.propagations + 1,
    )


_RANK = {"converged": 0, "not-converged": 1, "infeasible": 2, "failed": 3}


def best_of(results: list[SolveResult]) -> SolveResult:
    """The best result: converged before not-converged before infeasible, then the lowest
    objective (among infeasible ones, the smallest violation)."""

    def key(r: SolveResult) -> tuple:
        total = r.evaluation.total if r.evaluation is not None else np.inf
        secondary = r.max_violation if r.status in ("infeasible", "failed") else total
        return (_RANK[r.status], secondary, total)

    return min(results, key=key)


def summary_of(result: SolveResult, label: str) -> dict:
    """One start's summary for reports."""
    return {
        "label": label,
        "status": result.status,
        "objective": result.evaluation.total if result.evaluation is not None else float("nan"),
        "max_violation": result.max_violation,
        "iterations": result.iterations,
        "seconds": result.seconds,
    }


def run_slsqp_as_configured(
    built: Built,
    problem: PlanningProblem,
    x0: NDArray,
    progress: ProgressCallback | None = None,
    label: str = "",
) -> SolveResult:
    """`run_slsqp` of `problem` from x0 with the problem file's torque limits and solver
    settings (`solver.max_iterations`, `solver.tolerance`)."""
    low, high = built.torque_limits
    solver = built.solver
    return run_slsqp(
        problem, x0, low, high, solver.max_iterations, solver.tolerance,
        progress=progress, label=label,
    )
