"""`uncertainty.order: auto`: the lowest gPC order whose statistics meet a requested accuracy.

From AUTO_START_ORDER up, the problem is solved at order p (the first order as `solve`
does, every later one warm-started from the previous plan) and the plan's statistics are
compared with those of the same plan at order p + 1. The error estimate of order p is

    e_p = 2 max_quantities max_entries |s_p - s_p+1| / spread_quantity,

over the statistics s the objective and the constraints are built from (`QUANTITIES`):
the mean and std of the tip at t_f (terminal error and variance, eqs. 19-20), the mean of
the state at t_f (the terminal conditions), the mean and std of every wall and obstacle
distance at t > 0 (the constraints, eqs. 23-24), the mean and std of qd over the grid
when the objective has the power term (18), the mean and std of the torques over the grid
when they differ between samples (a joint-path plan: its effort and its torque-limit
rows), and the mean and std of q and qd at t > 0 of the joints with finite limits (the
joint-limit rows); spread_quantity is that quantity's largest std at order p + 1. The
factor 2
turns the change into a bound on the error itself when the error falls at least by half
per order (e_p = |s_p - s_exact| <= |s_p - s_p+1| + |s_p+1 - s_exact| <= 2 |s_p - s_p+1|;
docs/gpc-convergence.md shows the paper problem's tip std falling 2x per order). The
cross-check is the surrogate's own leave-one-out estimate: order p is accepted when
e_p <= tolerance and its pooled LOO error is below `uncertainty.max_loo_error`. The order
is capped by MAX_AUTO_ORDER and by the propagation size limit; if no order meets the
tolerance, the last one is kept and the record's status says `inaccurate`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from motionuq.models.base import JointLimits
from motionuq.nlp.assemble import Built, build, planning_problem
from motionuq.parallel import Runner
from motionuq.planning.planner import PlanOutcome, plan
from motionuq.planning.record import max_output_loo_error, outcome_record
from motionuq.planning.slsqp import ProgressCallback
from motionuq.records import PlanRecord
from motionuq.spec import MAX_AUTO_ORDER, Problem
from motionuq.spec.schema import MAX_PROPAGATION_ELEMENTS, propagation_elements

CONVERGENCE_FACTOR = 2.0  # e_p = CONVERGENCE_FACTOR * |s_p - s_(p+1)| / spread (docstring)


@dataclass(frozen=True)
class OrderTrial:
    """One order tried: its error estimate (relative to the spread), its pooled LOO error
    and the status of its solve."""

    order: int
    estimate: float
    loo_error: float
    status: str


@dataclass
class OrderSelection:
    """The orders tried, in order, and the one chosen (the last solved)."""

    tolerance: float
    max_loo_error: float
    trials: list[OrderTrial] = field(default_factory=list)

    @property
    def chosen(self) -> OrderTrial:
        return self.trials[-1]

    @property
    def met(self) -> bool:
        """True when the chosen order meets the tolerance and its LOO error is accepted."""
        chosen = self.chosen
        return chosen.estimate <= self.tolerance and chosen.loo_error <= self.max_loo_error

    def as_section(self) -> dict:
        """The result file's `order_selection` group."""
        return {
            "requested": "auto",
            "tolerance": self.tolerance,
            "max_loo_error": self.max_loo_error,
            "chosen_order": self.chosen.order,
            "chosen_estimate": self.chosen.estimate,
            "met": self.met,
            "orders": [t.order for t in self.trials],
            "estimates": [t.estimate for t in self.trials],
            "loo_errors": [t.loo_error for t in self.trials],
            "statuses": [t.status for t in self.trials],
        }


def at_order(problem: Problem, order: int) -> Problem:
    """The problem with a fixed gPC order (the rest unchanged)."""
    uncertainty = dataclasses.replace(problem.uncertainty, order=order, auto_order=False)
    return dataclasses.replace(problem, uncertainty=uncertainty)


def _fits(problem: Problem, order: int) -> bool:
    """True when the propagation of `order` fits the size limit that the problem file's
    own order is checked against (`spec.crosschecks.check_size`)."""
    uncertainty = problem.uncertainty
    elements = propagation_elements(
        uncertainty.n_parameters, order, uncertainty.collocation.factor,
        problem.task.time_points, problem.n_joints,
    )
    return elements <= MAX_PROPAGATION_ELEMENTS


QUANTITIES = (
    "terminal tip", "terminal state", "wall", "obstacles", "power", "torque", "joint limits"
)  # fmt: skip


def quantity_statistics(
    nlp, outputs, power: bool, joint_limits: JointLimits | None = None
) -> dict[str, tuple[NDArray, NDArray]]:
    """The statistics (mean, std or None) of each quantity of `QUANTITIES` that the problem
    has, from per-sample outputs of one plan (joint_limits: the arm's, for the joint-limit
    rows)."""

    def stats(values: NDArray) -> tuple[NDArray, NDArray]:
        return nlp.mean_std(nlp.coefficients(values))

    found = {
        "terminal tip": stats(outputs.tip[:, -1]),
        "terminal state": (stats(outputs.states[:, -1])[0], None),
    }
    if outputs.wall.size:
        found["wall"] = stats(outputs.wall[:, 1:])
    if outputs.obstacles.size:
        found["obstacles"] = stats(outputs.obstacles[:, 1:])
    if power:
        found["power"] = stats(outputs.qd)
    torque = getattr(outputs, "torque", None)
    if torque is not None and torque.shape[0] > 1:  # per sample, not the plan's own
        found["torque"] = stats(torque)
    if joint_limits is not None:
        n = joint_limits.n_joints
        limited = np.isfinite(joint_limits.lower) | np.isfinite(joint_limits.upper)
        rates = n + np.flatnonzero(np.isfinite(joint_limits.velocity))
        columns = np.concatenate([np.flatnonzero(limited), rates])
        if columns.size:
            found["joint limits"] = stats(outputs.states[:, 1:][..., columns])
    return found


def spreads(
    nlp, outputs, power: bool, joint_limits: JointLimits | None = None
) -> dict[str, float]:
    """Each quantity's largest std (the terminal state: its std at t_f) [its unit]."""
    terminal = nlp.mean_std(nlp.coefficients(outputs.states[:, -1]))[1]
    spread = {"terminal state": float(np.max(terminal))}
    for name, (_, std) in quantity_statistics(nlp, outputs, power, joint_limits).items():
        if std is not None:
            spread[name] = float(np.max(std))
    return spread


def relative_changes(
    a: dict[str, tuple[NDArray, NDArray]], b: dict[str, tuple[NDArray, NDArray]],
    spread: dict[str, float],
) -> dict[str, float]:
    """max |a - b| / spread of every quantity (its mean and, where it has one, its std)."""
    changes = {}
    for name, (mean_a, std_a) in a.items():
        mean_b, std_b = b[name]
        if spread[name] <= 0.0:
            continue
        change = float(np.max(np.abs(mean_a - mean_b)))
        if std_a is not None:
            change = max(change, float(np.max(np.abs(std_a - std_b))))
        changes[name] = change / spread[name]
    return changes


def order_accuracy(built: Built, finer: Built, control_points: NDArray) -> tuple[float, float]:
    """e_p of the plan (module docstring), built at order p and finer at order p + 1, and
    the pooled leave-one-out error of order p's surrogate (`max_output_loo_error`), both
    from one propagation of the plan per order."""
    power = built.objective.power > 0
    coarse_nlp, fine_nlp = planning_problem(built), planning_problem(finer)
    coarse = coarse_nlp.formulation.outputs(control_points)
    fine = fine_nlp.formulation.outputs(control_points)
    limits = built.joint_limits
    changes = relative_changes(
        quantity_statistics(coarse_nlp, coarse, power, limits),
        quantity_statistics(fine_nlp, fine, power, limits),
        spreads(fine_nlp, fine, power, limits),
    )
    estimate = CONVERGENCE_FACTOR * max(changes.values(), default=0.0)
    return estimate, max_output_loo_error(built.gpc.fit, coarse)


def plan_auto_order(
    problem: Problem,
    progress: ProgressCallback | None = None,
    say: Callable[[str], None] | None = None,
    runner: Runner | None = None,
) -> tuple[Built, PlanOutcome, OrderSelection]:
    """Solve at the lowest order that meets `uncertainty.tolerance` (module docstring).

    Returns the built problem of the chosen order, its plan and the orders tried.
    """
    uncertainty = problem.uncertainty
    selection = OrderSelection(float(uncertainty.tolerance), float(uncertainty.max_loo_error))
    order = int(uncertainty.order)
    warm: NDArray | None = None
    built = build(at_order(problem, order))
    while True:
        outcome = plan(built, progress=progress, warm_start=warm, runner=runner)
        result = outcome.result
        last = order >= MAX_AUTO_ORDER or not _fits(problem, order + 1)
        if result.status != "converged":
            selection.trials.append(OrderTrial(order, float("nan"), float("nan"), result.status))
            return built, outcome, selection
        finer = build(at_order(problem, order + 1))
        # An implicit closed loop: both orders at the step the solve fixed (its record's).
        stepped, finer_stepped = (dataclasses.replace(b, implicit_step=outcome.implicit_step)
                                  for b in (built, finer))  # fmt: skip
        estimate, loo = order_accuracy(stepped, finer_stepped, result.control_points)
        selection.trials.append(OrderTrial(order, estimate, loo, result.status))
        if say is not None:
            say(f"order {order}: error estimate {estimate:.3g}, LOO {loo:.3g}")
        if (estimate <= selection.tolerance and loo <= selection.max_loo_error) or last:
            return built, outcome, selection
        warm = result.control_points
        built, order = finer, order + 1


def solve_record(
    problem: Problem, progress: ProgressCallback | None = None, runner: Runner | None = None
) -> PlanRecord:
    """The result record of `motionuq solve`: the problem planned at its own order, or at
    the order chosen for its tolerance (`order: auto`; the `order_selection` section
    records every order tried, and a tolerance not met is `inaccurate`)."""
    if problem.uncertainty is None or not problem.uncertainty.auto_order:
        built = build(problem)
        return outcome_record(built, plan(built, progress=progress, runner=runner))
    built, outcome, selection = plan_auto_order(problem, progress, runner=runner)
    record = outcome_record(built, outcome)
    record.sections["order_selection"] = selection.as_section()
    if record.status in ("converged", "inaccurate") and not selection.met:
        chosen = selection.chosen
        record.status = "inaccurate"
        record.message = (
            f"{record.message}; inaccurate: no order up to {chosen.order} meets "
            f"uncertainty.tolerance = {selection.tolerance:g} (error estimate "
            f"{chosen.estimate:.3g}, LOO {chosen.loo_error:.3g})"
        )
    return record
