"""A plan's statistics on the task grid, gathered into a `PlanRecord` (what a result file holds).

One value-only propagation over the collocation samples (or the nominal arm) gives every
output per sample; each is fitted by LSCM (eq. 16) and summarised by its mean c_0 and std
sqrt(sum_{j>=1} c_j^2). The terminal tip error is e = tip_ref - tip(t_f) (eqs. 19-20),
tip_ref the tip at q_f with nominal parameters, so mean(e) = tip_ref - mean(tip(t_f)) and
std(e) = std(tip(t_f)).

The same collocation systems are replayed once on the true dynamics (the adaptive
reference integrator of `motionuq.checks.replay`, rtol 1e-10; a closed loop without the
drives' saturation, which the plan's own model does not have either: how often the
drives saturate is certify's and Monte Carlo's to report) and the largest difference of
their states from the planner's fixed-step propagation is recorded (attr
`replay_state_error` [rad or rad/s]; 0 when nothing is integrated: the inverse
formulation's states are its path). A converged plan whose replay differs by more than
REPLAY_TOLERANCE, or whose dynamics the reference integrator cannot follow, is not a plan
of the robot: `judge_accuracy` makes it `inaccurate` (an open-loop torque plan of a robot
that falls under gravity is the case in point: measured on
tests/data/urdf-problems/panda.yaml, formulation forward, the two integrations of its
best plan differ by 72 rad, of its default guess at 11 grid points by 2e-3 rad; the paper
problem's plans by 2e-9 rad/s, a closed loop's by 4e-8).
"""

from __future__ import annotations

import dataclasses
import hashlib
import platform
from datetime import UTC, datetime

import numpy as np
import scipy

from motionuq.checks.replay import TrackingLaw, closed_loop_states, true_trajectories
from motionuq.errors import SimulationError
from motionuq.nlp import steprule
from motionuq.nlp.assemble import Built, planning_problem
from motionuq.nlp.forward import SampleOutputs
from motionuq.nlp.program import Evaluation, PlanningProblem
from motionuq.planning.planner import PlanOutcome
from motionuq.planning.slsqp import max_violation
from motionuq.records import GpcRecord, PlanRecord
from motionuq.spec import dump_problem
from motionuq.spec.schema import Task
from motionuq.uq.lscm import LSCMFit
from motionuq.uq.sobol import sobol_indices

REPLAY_TOLERANCE = steprule.REPLAY_TOLERANCE  # [rad, rad/s] (module docstring)


def problem_hash(problem_yaml: str) -> str:
    """SHA-256 of the resolved problem text (identifies what was solved)."""
    return hashlib.sha256(problem_yaml.encode()).hexdigest()


def provenance(problem_yaml: str, seed: int) -> dict:
    """Root attributes recording what produced a file."""
    return {
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "python_version": platform.python_version(),
        "problem_sha256": problem_hash(problem_yaml),
        "seed": int(seed),
    }


def plan_record(
    built: Built,
    control_points: np.ndarray,
    status: str,
    message: str,
    timing: dict | None = None,
    problem: PlanningProblem | None = None,
    deterministic: bool = False,
) -> PlanRecord:
    """Statistics of the plan P (n_ctrl, n) for the problem; see the module docstring."""
    control_points = np.asarray(control_points, dtype=float)
    if problem is None and not deterministic:
        # An implicit closed loop not solved here: its step by the rule along this plan.
        built = steprule.with_step(built, control_points)
    problem = problem or planning_problem(built, deterministic=deterministic)
    evaluation: Evaluation = problem.evaluate(control_points, all_terms=True)
    outputs = evaluation.outputs
    n = built.model.n_joints

    def stats(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        coefficients = problem.coefficients(values)
        mean, std = problem.mean_std(coefficients)
        return coefficients, np.asarray(mean.real), np.asarray(std.real)

    state_coefficients, state_mean, state_std = stats(outputs.states)
    _, tip_mean, tip_std = stats(outputs.tip)
    _, wall_mean, wall_std = stats(outputs.wall)
    _, obstacle_mean, obstacle_std = stats(outputs.obstacles)
    gpc = problem.gpc
    if gpc is not None:
        loo = pooled_loo_error(gpc.fit, outputs.states)
        gpc_record = GpcRecord(
            multi_indices=np.asarray(gpc.basis.multi_indices),
            nodes=np.asarray(gpc.nodes),
            weights=np.asarray(
                gpc.fit.weights if gpc.fit.weights is not None else np.ones(gpc.fit.n_cp)
            ),
            coefficients=state_coefficients,
            loo_error=loo,
            paths=tuple(gpc.paths),
            distributions=tuple(str(d) for d in gpc.basis.distribution.marginals),
            condition_number=float(gpc.fit.condition_number),
        )
    else:
        gpc_record = GpcRecord(
            multi_indices=np.zeros((1, 0), dtype=np.int64),
            nodes=np.zeros((1, 0)),
            weights=np.ones(1),
            coefficients=state_coefficients,
            loo_error=np.zeros(state_mean.shape),
        )
    torque = problem.formulation.torque_on_grid(control_points)
    low, high = built.torque_limits
    torque_violation = float(np.max(np.maximum(torque - high, low - torque)))
    torque_mean = torque_std = None
    torque_rows = evaluation.torque_rows
    if problem.path_plan and gpc is not None:
        # Uncertain torques (a joint-path plan: inverse or closed-loop): their gPC mean, std.
        samples = outputs.torque_dual.value if hasattr(outputs, "torque_dual") else outputs.torque
        torque_mean, torque_std = problem.mean_std(problem.coefficients(samples))
    if torque_rows is not None:  # the statistical torque limits are the constraint
        torque_violation = float(-np.min(evaluation.inequality[torque_rows]))
    terminal_residual = (
        float(np.max(np.abs(evaluation.equality))) if evaluation.equality.size else 0.0
    )
    # The constraint statistic itself (mean - k std, or the worst case over the point set
    # in worst-case mode), smallest over the grid times that are constrained (t > 0: the
    # initial pose is the problem's, checked at load, and may be uncertain).
    clearance = [np.min(problem.statistic(outputs.obstacles)[1:])] if obstacle_mean.size else []
    wall_clear = [np.min(problem.statistic(outputs.wall)[1:])] if wall_mean.size else []
    # The geometric rows come first; the torque and joint limits and the terminal std
    # bound (the epsilon sweep's), when set, follow them and are no geometric constraint.
    std_bound = problem.settings.max_terminal_std
    geometric = evaluation.inequality[evaluation.geometric_rows]
    joint_rows = evaluation.joint_rows
    joints = evaluation.inequality[joint_rows] if joint_rows is not None else np.zeros(0)
    constraints = {
        "max_violation": max(max_violation(evaluation), torque_violation),
        "geometric_violation": float(-np.min(geometric)) if geometric.size else float("-inf"),
        "torque_violation": torque_violation,
        # The joint-limit rows, worst [rad or rad/s] (-inf: none): a statistic over the grid,
        # or for a planned path (inverse) its convex hull, HULL_SLACK and margin inside.
        "joint_violation": float(-np.min(joints)) if joints.size else float("-inf"),
        "terminal_residual": terminal_residual,
        "min_obstacle_statistic": float(clearance[0]) if clearance else float("inf"),
        "min_wall_statistic": float(wall_clear[0]) if wall_clear else float("inf"),
        "mode": problem.settings.mode,
        "sigma_factor": float(problem.settings.sigma_factor),
    }
    if std_bound is not None:
        constraints["max_terminal_std"] = float(std_bound)  # [m]
        constraints["terminal_std_slack"] = float(evaluation.inequality[-1])  # [m], >= 0 kept
    objective = dict(evaluation.terms)
    objective["total"] = evaluation.total
    problem_yaml = dump_problem(built.problem)
    integrator = problem.formulation.integrator
    attrs = provenance(problem_yaml, built.seed)
    attrs.update(
        {
            "n_b": int(gpc_record.multi_indices.shape[0]),
            "n_cp": int(gpc_record.nodes.shape[0]),
            "deterministic": bool(gpc is None),
            "integration_method": integrator.method if integrator is not None else "none",
            "integration_steps": int(integrator.n_steps) if integrator is not None else 0,
            "max_loo_error": float(np.max(gpc_record.loo_error)) if gpc is not None else 0.0,
            "max_loo_error_outputs": max_output_loo_error(gpc.fit, outputs)
            if gpc is not None
            else 0.0,
            "loo_reliable": bool(gpc.fit.loo_reliable) if gpc is not None else True,
            "replay_state_error": replay_state_error(built, problem, control_points, outputs),
        }
    )
    if problem.path_plan:
        attrs["formulation"] = built.problem.formulation
        controller = built.problem.controller
        attrs["controller"] = "none" if controller is None else controller.kind
    sections = {}
    if gpc is not None and gpc.basis.n_p >= 2:
        sections["sobol"] = sobol_section(problem, outputs)
    if built.problem.task.resolution is not None:
        sections["task"] = target_section(built.problem.task)
    tip_target = problem.tip_target
    return PlanRecord(
        problem_yaml=problem_yaml,
        status=status,
        message=message,
        control_points=control_points,
        knots=built.spline.knots,
        degree=built.spline.degree,
        time=built.grid,
        torque=torque,
        q_mean=state_mean[:, :n],
        q_std=state_std[:, :n],
        qd_mean=state_mean[:, n:],
        qd_std=state_std[:, n:],
        tip_mean=tip_mean,
        tip_std=tip_std,
        terminal_error_mean=tip_target - tip_mean[-1],
        terminal_error_std=tip_std[-1],
        wall_mean=wall_mean,
        wall_std=wall_std,
        obstacle_mean=obstacle_mean,
        obstacle_std=obstacle_std,
        gpc=gpc_record,
        objective=objective,
        constraints=constraints,
        timing=dict(timing or {}),
        attrs=attrs,
        sections=sections,
        created=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        torque_mean=torque_mean,
        torque_std=torque_std,
    )


def target_section(task: Task) -> dict:
    """The ``/task`` attrs of a qf resolved from ``task.target`` (SPEC "Result file"):
    ``qf_from_target`` (n,) [rad]; ``target_residual`` [m], the distance of the target's
    point at qf from its position; ``target_orientation_residual`` [rad], the rotation
    angle left to its orientation (None: none asked); ``target_frame``; ``target_seed``,
    the start of the inverse kinematics that found qf (0: q0, k >= 1: the k-th random one;
    None: the file gave target.qf) of ``target_seeds`` tried."""
    resolution = task.resolution
    assert resolution is not None and task.target is not None
    return {
        "qf_from_target": [float(value) for value in task.qf],
        "target_residual": float(resolution.position_residual),
        "target_orientation_residual": resolution.orientation_residual,
        "target_frame": str(task.target.frame),
        "target_seed": resolution.seed,
        "target_seeds": int(resolution.seeds),
    }


_CONSTANT_RELATIVE_VARIANCE = 1e-24  # below it (relative to the mean square) a quantity is constant


def replay_state_error(
    built: Built, problem: PlanningProblem, control_points: np.ndarray, outputs: SampleOutputs
) -> float:
    """The largest difference [rad or rad/s] over the problem's samples (the collocation
    systems, or the nominal arm), grid times and states between the propagation's states
    (outputs.states, (n_s, n_t, 2n)) and the true dynamics of the same systems under the
    plan (`true_trajectories`); 0 when the formulation integrates nothing, inf when the
    reference integrator cannot follow the dynamics."""
    if problem.formulation.integrator is None:
        return 0.0
    theta = problem.gpc.theta if problem.gpc is not None else np.empty((1, 0))
    try:
        if built.is_closed_loop:
            # The PD law unsaturated: the plan's propagation does not saturate either.
            feedback, n = built.feedback, built.model.n_joints
            law = TrackingLaw(built.spline.spline(control_points), built.model.nominal(),
                              feedback.kp, feedback.kd, np.full(n, -np.inf), np.full(n, np.inf))
            systems = built.model.systems(theta) if theta.shape[1] else built.model.nominal()
            states = np.moveaxis(closed_loop_states(built, systems, law, built.grid), 1, 0)
        else:
            states = true_trajectories(built, control_points, theta, built.grid).states
    except SimulationError:
        return float("inf")
    difference = np.abs(np.asarray(states) - np.asarray(outputs.states).real)
    return float(np.max(difference)) if np.all(np.isfinite(difference)) else float("inf")


def pooled_loo_error(fit: LSCMFit, values: np.ndarray) -> np.ndarray:
    """Leave-one-out error of each state's fit pooled over the task grid, shape (n_t, k).

    e_k = r_k / (1 - h_kk) (hat-matrix closed form) at every grid time; per state the
    ratio sum_t sum_k w_k e_k^2 / sum_t sum_k w_k (v - mean_w v)^2, so that instants where
    a state hardly varies (t = 0) do not dominate. The value is broadcast along time to
    keep the file layout (n_t, n_states).
    """
    values = np.asarray(values, dtype=float)  # (n_cp, n_t, k)
    residual = values - fit.predict(values)
    leverage = np.maximum(1.0 - fit.leverage, np.finfo(float).eps)[:, None, None]
    weights = (fit.weights if fit.weights is not None else np.ones(fit.n_cp))[:, None, None]
    weights = weights / np.sum(weights)
    loo = residual / leverage
    centred = values - np.sum(weights * values, axis=0)
    numerator = np.sum(weights * loo**2, axis=(0, 1))
    denominator = np.sum(weights * centred**2, axis=(0, 1))
    # A quantity the same for every sample to rounding (the inverse formulation's path, a
    # tip without uncertain lengths) has nothing to fit: its error is 0, not noise / noise.
    scale = np.sum(weights * values**2, axis=(0, 1))
    varies = denominator > _CONSTANT_RELATIVE_VARIANCE * scale
    ratio = np.where(varies, numerator / np.where(varies, denominator, 1), 0)
    return np.broadcast_to(ratio, values.shape[1:]).copy()


def max_output_loo_error(fit: LSCMFit, outputs: SampleOutputs) -> float:
    """The largest pooled leave-one-out error (`pooled_loo_error`) over every quantity the
    objective and the constraints are built from: the states (terminal conditions, power),
    the per-sample torques of a joint-path plan (effort, torque limits), the tip (terminal
    error and variance) and the wall and obstacle distances. A quantity the same for every
    sample (the inverse formulation's states) counts 0."""
    worst = 0.0
    torque = outputs.torque
    per_sample = torque if torque is not None and torque.shape[0] == fit.n_cp else None
    for values in (outputs.states, per_sample, outputs.tip, outputs.wall, outputs.obstacles):
        if values is not None and values.size:
            flat = np.asarray(values).reshape(values.shape[0], values.shape[1], -1)
            worst = max(worst, float(np.max(pooled_loo_error(fit, flat))))
    return worst


def sobol_section(problem: PlanningProblem, outputs: SampleOutputs) -> dict:
    """First-order and total Sobol indices (from the gPC coefficients) of the terminal tip
    error (x, y, and z for a spatial robot) and of the smallest obstacle clearance over the
    task (per sample)."""
    gpc = problem.gpc
    n_dim = outputs.tip.shape[-1]
    names = [f"terminal_error_{axis}" for axis in "xyz"[:n_dim]]
    per_sample = [outputs.tip[:, -1, d] for d in range(n_dim)]
    if outputs.obstacles.size:
        names.append("min_obstacle_clearance")
        per_sample.append(np.min(outputs.obstacles.reshape(outputs.obstacles.shape[0], -1), 1))
    values = np.stack(per_sample, axis=1)  # (n_cp, n_outputs)
    coefficients = problem.coefficients(values)
    first, total = sobol_indices(gpc.basis.multi_indices, coefficients)
    return {
        "paths": list(gpc.paths),
        "outputs": names,
        "first": np.asarray(first.T),  # (n_outputs, n_p)
        "total": np.asarray(total.T),
    }


def failed_record(
    built: Built, control_points: np.ndarray, message: str, timing: dict | None = None
) -> PlanRecord:
    """A record with status `failed` for a plan whose dynamics cannot be integrated:
    the plan, the grid and the torques are real, every statistic is NaN."""
    control_points = np.asarray(control_points, dtype=float)
    n_t, n, n_dim = len(built.grid), built.model.n_joints, built.model.n_dim
    n_obs = built.environment.n_obstacles
    n_wall = n if built.environment.has_wall else 0
    nan = np.full
    gpc = built.gpc
    n_b = gpc.basis.n_b if gpc is not None else 1
    problem_yaml = dump_problem(built.problem)
    attrs = provenance(problem_yaml, built.seed)
    attrs["deterministic"] = gpc is None
    return PlanRecord(
        problem_yaml=problem_yaml,
        status="failed",
        message=message,
        control_points=control_points,
        knots=built.spline.knots,
        degree=built.spline.degree,
        time=built.grid,
        torque=built.spline.design_matrix(built.grid) @ control_points,
        q_mean=nan((n_t, n), np.nan),
        q_std=nan((n_t, n), np.nan),
        qd_mean=nan((n_t, n), np.nan),
        qd_std=nan((n_t, n), np.nan),
        tip_mean=nan((n_t, n_dim), np.nan),
        tip_std=nan((n_t, n_dim), np.nan),
        terminal_error_mean=nan(n_dim, np.nan),
        terminal_error_std=nan(n_dim, np.nan),
        wall_mean=nan((n_t, n_wall), np.nan),
        wall_std=nan((n_t, n_wall), np.nan),
        obstacle_mean=nan((n_t, n, n_obs), np.nan),
        obstacle_std=nan((n_t, n, n_obs), np.nan),
        gpc=GpcRecord(
            multi_indices=np.asarray(gpc.basis.multi_indices) if gpc else np.zeros((1, 0), int),
            nodes=np.asarray(gpc.nodes) if gpc else np.zeros((1, 0)),
            weights=np.ones(gpc.fit.n_cp if gpc else 1),
            coefficients=nan((n_b, n_t, 2 * n), np.nan),
            loo_error=nan((n_t, 2 * n), np.nan),
            paths=tuple(gpc.paths) if gpc else (),
        ),
        objective={"total": float("nan")},
        constraints={"max_violation": float("nan")},
        timing=dict(timing or {}),
        attrs=attrs,
        created=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    )


def solved_record(
    built: Built, control_points: np.ndarray, status: str, message: str, timing: dict
) -> PlanRecord:
    """`plan_record`, or a `failed_record` when the plan's dynamics cannot be integrated."""
    try:
        return plan_record(built, control_points, status, message, timing)
    except SimulationError as error:
        reason = message if status == "failed" else f"{message}; {error}"
        return failed_record(built, control_points, reason, timing)


def outcome_record(built: Built, outcome: PlanOutcome) -> PlanRecord:
    """The result-file record of a solve: the plan's statistics, every start, the
    tightening rounds and the margin, and the final status.

    A converged plan whose statistics rest on a surrogate that its own error estimate
    rejects is not converged (`judge_accuracy`).
    """
    result = outcome.result
    timing = dict(outcome.timing)
    timing["iterations_final"] = result.iterations
    if outcome.implicit_step is not None:  # the record is made with the solve's own step
        built = dataclasses.replace(built, implicit_step=outcome.implicit_step)
    record = solved_record(built, result.control_points, result.status, result.message, timing)
    record.sections["starts"] = {
        f"{k:02d}": start.as_section() for k, start in enumerate(outcome.starts)
    }
    if outcome.tightening:
        record.sections["tightening"] = {
            f"{k:02d}": round_.as_section() for k, round_ in enumerate(outcome.tightening)
        }
        record.constraints["margin"] = outcome.margin
        if outcome.torque_margin:
            record.constraints["torque_margin"] = outcome.torque_margin  # [N m]
        if outcome.joint_margin:
            record.constraints["joint_margin"] = outcome.joint_margin  # [rad, rad/s]
    if outcome.certification is not None:
        record.sections["certify"] = outcome.certification.as_section()
    return judge_accuracy(record, built.max_loo_error)


def judge_accuracy(record: PlanRecord, max_loo_error: float) -> PlanRecord:
    """The record, its status `inaccurate` (in place) when it is `converged` but its
    surrogate's largest pooled leave-one-out error over the objective and constraint
    quantities exceeds max_loo_error (and the estimate is reliable, n_cp >= n_b + 2), or
    its systems replayed on the true dynamics leave the planner's propagation by more than
    REPLAY_TOLERANCE (attr `replay_state_error`, module docstring)."""
    replay = float(record.attrs.get("replay_state_error", 0.0))
    if record.status == "converged" and not replay <= REPLAY_TOLERANCE:
        record.status = "inaccurate"
        found = (
            f"the planned systems' states differ from the planner's fixed-step propagation "
            f"by up to {replay:.3g} rad or rad/s (> {REPLAY_TOLERANCE:g})"
            if np.isfinite(replay)
            else "the reference integrator could not follow the planned systems (it failed "
            "or their states left finite values)"
        )
        open_loop = record.attrs.get("formulation", "forward") == "forward"
        record.message = (
            f"{record.message}; inaccurate: replayed on the true dynamics (the reference "
            f"integrator), {found}: the plan's statistics and constraints do not describe "
            "the robot; lower numerics.max_step"
            + (" (an open-loop plan of an unstable robot may need formulation: inverse)"
               if open_loop else "")
        )
        return record
    loo = float(record.attrs.get("max_loo_error_outputs", 0.0))
    reliable = record.attrs.get("loo_reliable", True)
    if record.status == "converged" and reliable and loo > max_loo_error:
        record.status = "inaccurate"
        record.message = (
            f"{record.message}; inaccurate: the surrogate's largest leave-one-out error is "
            f"{loo:.3g} (> uncertainty.max_loo_error = {max_loo_error:g}): its statistics "
            "are not to be trusted; raise uncertainty.order"
        )
    return record
