"""Pareto sweep between effort (5) and terminal variance (20), resumable point by point.

Two methods (`SWEEP_METHODS`), the same anchors and chains:

- `weighted`: points k = 0..K-1 carry weights w_k = 1 - k/(K-1) on the scalarised objective
      w * effort / E0 + (1 - w) * terminal_variance / V0,
  normalised by the two anchor designs (E0: the effort of the pure-effort design w = 1,
  V0: the terminal variance of the pure-variance design w = 0), so that the weights mean
  something; the two ends are the pure designs.
- `epsilon` (epsilon-constraint): the same two anchors; with s_max, s_min their terminal
  tip-error std norms ||sigma_e(t_f)|| [m], interior point k minimises effort alone
  (effort / E0) subject to ||sigma_e(t_f)|| <= eps_k,
      eps_k = s_min + lambda_k (s_max - s_min),  lambda_k = 1 - k/(K-1)
  (the numbers of `sweep_weights`, stored as the sweep's weights). The points are evenly
  spaced along the std, and the constraint reaches the parts of a front that no weighted
  sum can (non-convex ones), where the weighted sweep jumps.

How the chain is split. The anchors come first: point 0 warm-started as `motionuq solve`
would (the deterministic optimum), point K-1 reached from point 0 by a short continuation
in the weight (`ANCHOR_CONTINUATION`). The interior is
then walked by two chains that meet in the middle, one from each anchor, each point
warm-started from its neighbour in the chain. The two chains advance in lock step, one
point each per step, in parallel when `workers >= 2`. This split is fixed (it does not
depend on the number of workers), so a sweep gives the same numbers for any `--workers`.

Resumable: `run_sweep` takes the points solved so far and hands every new one to a save
callback as soon as it is done; the sweep file around it is `motionuq.commands.pareto`'s.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.errors import SimulationError, SpecError
from motionuq.nlp import steprule
from motionuq.nlp.assemble import build, planning_problem
from motionuq.parallel import Runner
from motionuq.planning.planner import plan
from motionuq.planning.record import judge_accuracy, plan_record
from motionuq.planning.slsqp import run_slsqp_as_configured
from motionuq.records import ParetoPoint, PlanRecord
from motionuq.spec import Problem

SWEEP_METHODS = ("weighted", "epsilon")


def check_method(method: str) -> str:
    """The sweep method, or a SpecError naming `--method` (exit 2)."""
    if method not in SWEEP_METHODS:
        raise SpecError(
            f"unknown sweep method {method!r}; valid: {', '.join(SWEEP_METHODS)}",
            key_path="--method",
        )
    return method


def sweep_weights(n_points: int) -> NDArray:
    """Weights on effort, from 1 (pure effort) to 0 (pure terminal variance)."""
    if n_points < 2:
        raise SpecError(f"a sweep needs at least 2 points, got {n_points}", key_path="--points")
    return 1.0 - np.arange(n_points) / (n_points - 1)


def chains(n_points: int) -> tuple[list[int], list[int]]:
    """The two interior chains: from point 1 upwards and from point K-2 downwards."""
    interior = list(range(1, n_points - 1))
    half = (len(interior) + 1) // 2
    return interior[:half], interior[half:][::-1]


def point_problem(problem: Problem) -> Problem:
    """The sweep's problem: effort and terminal variance only (weights set per point)."""
    objective = dataclasses.replace(
        problem.objective, effort=1.0, terminal_variance=1.0, terminal_mean_error=0.0, power=0.0
    )
    return dataclasses.replace(problem, objective=objective)


@dataclass(frozen=True, eq=False)
class PointTask:
    """One point's solve (a picklable task): the sweep's problem, the weight w on effort
    (lambda_k of an epsilon point), the normalisations E0 [N^2 m^2] and V0 [m^2] of effort
    and terminal variance, the warm start x0 (n_ctrl, n) [N m] and, for an epsilon point,
    the bound eps [m] on the terminal tip-error std norm (None: a weighted point)."""

    problem: Problem
    weight: float
    effort_scale: float
    variance_scale: float
    x0: NDArray
    epsilon: float | None = None


def solve_point(task: PointTask) -> PlanRecord:
    """One solve from the warm start `task.x0`: the scalarised objective of the weight, or
    (`task.epsilon` set) effort alone under ||terminal tip-error std|| <= epsilon."""
    problem, weight = task.problem, task.weight
    effort_scale, variance_scale, x0 = task.effort_scale, task.variance_scale, task.x0
    built = steprule.with_step(build(problem), task.x0)  # an implicit loop's, along x0
    if task.epsilon is None:
        weights = {
            "effort": weight / effort_scale,
            "terminal_variance": (1.0 - weight) / variance_scale,
        }
        nlp = planning_problem(built, weights=weights)
    else:
        weights = {"effort": 1.0 / effort_scale}
        nlp = planning_problem(built, weights=weights, max_terminal_std=task.epsilon)
    started = time.perf_counter()
    result = run_slsqp_as_configured(built, nlp, x0)
    timing = {
        "wall_seconds": time.perf_counter() - started,
        "iterations": result.iterations,
        "function_evaluations": result.function_evaluations,
        "gradient_evaluations": result.gradient_evaluations,
    }
    record = plan_record(
        built, result.control_points, result.status, result.message, timing, problem=nlp
    )
    record.objective["weight"] = float(weight)
    if task.epsilon is not None:
        record.objective["epsilon"] = float(task.epsilon)
    return judge_accuracy(record, built.max_loo_error)


def terminal_std_norm(point: ParetoPoint) -> float:
    """||sigma_e(t_f)|| [m] of a solved point: the norm of its terminal tip-error std."""
    return float(np.linalg.norm(np.asarray(point.plan.terminal_error_std, dtype=float)))


def epsilon_bounds(weights: NDArray, s_max: float, s_min: float) -> NDArray:
    """eps_k = s_min + lambda_k (s_max - s_min) [m] of the epsilon sweep (lambda_k the
    weights, 1 at the effort anchor, 0 at the variance anchor)."""
    return s_min + np.asarray(weights, dtype=float) * (s_max - s_min)


def _anchor_effort(problem: Problem) -> PlanRecord:
    """The pure-effort design, solved as `motionuq solve` does (warm start, starts)."""
    objective = dataclasses.replace(problem.objective, effort=1.0, terminal_variance=0.0)
    built = build(dataclasses.replace(problem, objective=objective))
    outcome = plan(built)
    result = outcome.result
    built = dataclasses.replace(built, implicit_step=outcome.implicit_step)
    record = plan_record(
        built, result.control_points, result.status, result.message, dict(outcome.timing)
    )
    record.objective["weight"] = 1.0
    return judge_accuracy(record, built.max_loo_error)


ANCHOR_CONTINUATION = (0.5, 0.2, 0.0)


def _anchor_variance(problem: Problem, effort_anchor: ParetoPoint) -> PlanRecord:
    """The pure terminal-variance design, reached by continuation from the effort design
    (w = 0.5, 0.2, then 0, each warm-started from the previous, with both terms
    normalised by the effort design's values): a cold jump to w = 0 tends to stall in a
    poorer local optimum."""
    effort0 = max(effort_anchor.effort, 1e-12)
    variance_scale = max(effort_anchor.terminal_variance, 1e-12)
    x = effort_anchor.plan.control_points
    record = None
    for weight in ANCHOR_CONTINUATION:
        record = solve_point(PointTask(problem, weight, effort0, variance_scale, x))
        if record.status == "converged":
            x = record.control_points
    return record


def run_sweep(
    problem: Problem,
    weights: NDArray,
    done: dict[int, ParetoPoint],
    save: Callable[[ParetoPoint], None],
    runner: Runner,
    method: str = "weighted",
) -> None:
    """Solve every point of the sweep that `done` lacks (see the module docstring).

    problem: the sweep's problem (`point_problem`); weights (K,) on effort (lambda_k of
    the epsilon method); done: the points solved so far (index -> point), completed in
    place; save: called with every newly solved point as soon as it is done (in this
    process, never in a worker); runner: where the two chains' points run (at most two at
    a time); method: one of `SWEEP_METHODS`.
    """
    check_method(method)
    n_points = len(weights)
    bounds: dict[int, float] = {}  # epsilon method: index -> eps_k [m] of the interior

    def record_point(index: int, plan_record_: PlanRecord) -> None:
        point = ParetoPoint(
            index=index,
            weight=float(weights[index]),
            plan=plan_record_,
            epsilon=bounds.get(index, float("nan")),
        )
        done[index] = point
        save(point)

    last = n_points - 1
    if 0 not in done:
        record_point(0, _anchor_effort(problem))
    effort0 = max(done[0].effort, 1e-12)
    if last not in done:
        record_point(last, _anchor_variance(problem, done[0]))
    variance0 = max(done[last].terminal_variance, 1e-12)
    if method == "epsilon":
        s_max, s_min = terminal_std_norm(done[0]), terminal_std_norm(done[last])
        if not (np.isfinite(s_max) and np.isfinite(s_min)):
            raise SimulationError(
                "the epsilon sweep needs the terminal std of both anchors, but "
                f"point 0 is {done[0].plan.status} and point {last} is "
                f"{done[last].plan.status} ({done[last].plan.message})"
            )
        eps = epsilon_bounds(weights, s_max, s_min)
        bounds.update({k: float(eps[k]) for k in range(1, last)})
    up, down = chains(n_points)
    lanes = [(up, 0), (down, last)]

    def next_tasks() -> tuple[list[PointTask], list[int]]:
        """The next unsolved point of each chain, warm-started from its solved neighbour."""
        tasks, targets = [], []
        for chain, anchor in lanes:
            previous = anchor
            for index in chain:
                if index not in done:
                    x0 = done[previous].plan.control_points
                    tasks.append(
                        PointTask(
                            problem,
                            float(weights[index]),
                            effort0,
                            variance0,
                            x0,
                            bounds.get(index),
                        )
                    )
                    targets.append(index)
                    break
                previous = index
        return tasks, targets

    tasks, targets = next_tasks()
    while tasks:
        # Each point is saved as soon as it is done, so a point finished by one worker is
        # kept when the other worker dies.
        for slot, record in runner.imap_unordered(solve_point, tasks):
            record_point(targets[slot], record)
        tasks, targets = next_tasks()


def nondominated(efforts: NDArray, variances: NDArray) -> NDArray:
    """Mask of the points no other point beats in both effort and terminal variance."""
    efforts, variances = np.asarray(efforts), np.asarray(variances)
    mask = np.ones(len(efforts), dtype=bool)
    for i in range(len(efforts)):
        better = (efforts <= efforts[i]) & (variances <= variances[i])
        strictly = (efforts < efforts[i]) | (variances < variances[i])
        mask[i] = not np.any(better & strictly)
    return mask
