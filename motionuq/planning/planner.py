"""Solving a problem file's NLP: starts, deterministic warm start, worst-case tightening.

Starts (`solver.starts: K` takes the first K of `motionuq.planning.starts`'s list; the
problem is non-convex). Rescue: when none of the K starts converges, further candidates
from the list are tried, up to RESCUE_STARTS more; every start is reported.

Warm start (`solver.warm_start: deterministic`, the paper's Table 6.2): the starts are
run on the deterministic problem (4) (with the effort objective when the problem's own has
no deterministic meaning, e.g. pure terminal variance), and the uncertain problem (17)
starts from the best deterministic plan (falling back to the start list if that run does
not converge). An objective with terminal variance is approached by a short continuation
through the uncertain effort design (`_variance_continuation`).

Worst case (`constraints.mode: worst-case`): the surrogate's own error is accounted for by
certify-and-tighten: after each solve the plan is checked on the true dynamics (support
grid plus TIGHTEN_CHECK_SAMPLES random systems, fine time grid); while some system breaks a
constraint by more than half the certification tolerance, a margin of that size is added
to every geometric constraint and the solve is repeated from the current plan
(MAX_TIGHTENING rounds). A torque over a limit (joint-path plans) and a joint angle or rate
past its limit (a URDF's) count alike, each with its own tolerance (`torque_tolerance`,
JOINT_TOLERANCE = 1e-4 rad or rad/s) and its own margin on its rows. A plan that passes
is checked once more on the systems that `motionuq certify` draws by default (its seed,
CERTIFY_SAMPLES random systems plus the support grid), so a `converged` worst-case plan is
one that the default `certify` finds breaking nothing by more than its tolerance.
Whenever the returned plan is known to break a constraint by more than that tolerance (a
tightened re-solve failed, the rounds ran out, or the final check found a violation) its
status is `not-certified`, with the worst violation in the message; the margin reported is
the one the returned plan was solved with.

Hard limits (SPEC, "Robot tasks"): a URDF's joint position and velocity limits hold for
every system at every instant, in every mode. A plan that certify finds with any system
beyond one (by more than RESOLUTION, on its check grid) is never `converged`: in
worst-case and chance modes the rounds add a joint margin until none is (`_verdict`), and
a plan the final check still finds beyond one is `not-certified`; in sigma mode (and for
a deterministic problem) nothing is tightened, but a converged plan of a robot with joint
limits is checked once (`hard_limit_check`: a closed loop's tracked motion on the systems
`motionuq certify` draws by default, that certification stored in the file, and so is an
open-loop torque plan's motion, the nominal arm's alone when nothing is uncertain; a
planned path that every system follows on certify's check grid), and the plan is
`not-certified`
when some system leaves a joint limit (exit 1, as every status but `converged`).

Chance (`constraints.mode: chance`): the same rounds, with the verdict on the share of
random systems that break a constraint (CERTIFY_SAMPLES a round, `chance_samples(p)` in
the final check: 10,000 at p = 0.99): certified when the upper end of its 95 %
Clopper-Pearson interval is at most 1 - p; otherwise a margin of half the worst
violation (at least the tolerance) is added to the chance row and the
solve repeated; a plan whose interval still exceeds 1 - p is `not-certified`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from motionuq.checks.binomial import clopper_pearson
from motionuq.checks.certify import (
    JOINT_TOLERANCE,
    RESOLUTION,
    TOLERANCE,
    CertifyResult,
    certify,
    joint_limit_excess,
    torque_rounding,
    torque_tolerance,
)
from motionuq.errors import SimulationError
from motionuq.nlp import steprule
from motionuq.nlp.assemble import Built, planning_problem
from motionuq.nlp.formulation import check_grid
from motionuq.parallel import Runner
from motionuq.planning.slsqp import (
    ProgressCallback,
    SolveResult,
    best_of,
    run_slsqp_as_configured,
)
from motionuq.planning.starts import RESCUE_STARTS, start_candidates

MAX_TIGHTENING = 4
TIGHTEN_CHECK_SAMPLES = 200
CERTIFY_SAMPLES = 2000  # the default of `motionuq certify`: the final check of a worst-case plan
CHANCE_SYSTEMS_PER_TAIL = 100  # chance mode certifies on 100 / (1 - p) random systems ...
MAX_CHANCE_SAMPLES = 20_000  # ... at most this many


def chance_samples(probability: float) -> int:
    """Random systems a chance design is certified on: CHANCE_SYSTEMS_PER_TAIL / (1 - p)
    (10,000 at p = 0.99, where a true share of 0.5 % then shows p with 95 % confidence:
    the Clopper-Pearson upper end is about 0.65 %), at least CERTIFY_SAMPLES, at most
    MAX_CHANCE_SAMPLES."""
    wanted = math.ceil(CHANCE_SYSTEMS_PER_TAIL / (1.0 - probability) - 1e-9)
    return int(min(MAX_CHANCE_SAMPLES, max(CERTIFY_SAMPLES, wanted)))


@dataclass(frozen=True)
class StartRecord:
    """One SLSQP run of a solve: the start it came from and how it ended.

    label: the start (`zero-torque`, `inverse-dynamics`, ...); phase: `deterministic` or
    `uncertain`; rescue: tried because none of the first `solver.starts` converged;
    objective: the scalarised objective at its end; max_violation [m or rad] (<= 0
    feasible); seconds: wall time.
    """

    label: str
    status: str
    objective: float
    max_violation: float
    iterations: int
    seconds: float
    phase: str
    rescue: bool

    def as_section(self) -> dict:
        """The result file's `starts/NN` attributes."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class TighteningRound:
    """One certify-and-tighten round: the margin [m] the plan was solved with, the worst
    violation [m] certify found on the true dynamics (NaN: the re-solve did not converge,
    so nothing was certified), the status of that plan's solve and, in chance mode, the
    share of random systems breaking a constraint with the upper end of its 95 %
    Clopper-Pearson interval (NaN in worst-case mode); torque_margin [N m]: the margin on
    the statistical torque limits of a joint-path plan; joint_margin [rad, rad/s]: the
    margin on the joint-limit rows."""

    round: int
    margin: float
    worst_violation: float
    status: str
    share_violating: float = float("nan")
    share_upper: float = float("nan")
    torque_margin: float = 0.0
    joint_margin: float = 0.0

    def as_section(self) -> dict:
        """The result file's `tightening/NN` attributes."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class _Verdict:
    """What certify says of a plan: certified (stop), broken (known to break what the mode
    promises), the margin increments for the next round, geometric [m], on the torque
    limits [N m] and on the joint limits [rad, rad/s], and the reason in words."""

    certified: bool
    broken: bool
    increment: float
    reason: str
    share: float = float("nan")
    upper: float = float("nan")
    torque_increment: float = 0.0
    joint_increment: float = 0.0


def _covered(covered: float, overall: float) -> float:
    """A violation over the covered systems, the overall one when it is not recorded."""
    return overall if math.isnan(covered) else covered


def _verdict(built: Built, check: CertifyResult) -> _Verdict:
    """Worst-case mode: certified when no system inside the coverage box (the support
    grid and the random systems inside; every system when all inputs are bounded) breaks
    a constraint by more than half the tolerance, broken beyond the tolerance. Chance
    mode: certified when the upper end of the 95 % Clopper-Pearson interval of the
    violating share is at most 1 - p, broken otherwise (p is not shown to hold); the next
    margin adds half the worst violation.
    Joint limits are the exception: every system drawn counts for them, in or out of the
    box. Torque limits count for joint-path plans (the torque a system needs, or asks of its
    drives, over a limit), with `torque_tolerance` and a torque margin of their own; an
    open-loop plan's torques are the plan's, clipped to the limits. Joint limits are hard
    (every plan): in worst-case mode a system past one by more than certify's RESOLUTION
    is not certified, broken beyond JOINT_TOLERANCE; they get a joint margin of their own
    (the excess and half JOINT_TOLERANCE): a geometric margin [m] cannot move a joint
    angle [rad] off its limit."""
    geometric = max(check.geometric_violation, 0.0)
    torque = max(check.torque_violation, 0.0) if built.is_inverse else 0.0
    torque_tol = torque_tolerance(*built.torque_limits)
    joint = max(check.joint_limit_violation, 0.0)
    hard = joint > RESOLUTION  # a hard limit (SPEC): no system may pass it at all
    if built.constraints.mode != "chance":
        # Worst-case promises the systems inside the coverage box (all of them when every
        # input is bounded): the verdict reads those.
        geometric = max(_covered(check.covered_geometric_violation, check.geometric_violation),
                        0.0)
        torque = max(_covered(check.covered_torque_violation, check.torque_violation),
                     0.0) if built.is_inverse else 0.0
        # A joint limit is hard (SPEC): every system counts, inside the box or not.
        reasons = []
        if geometric > TOLERANCE / 2:
            reasons.append(f"a system breaks a constraint on the true dynamics by "
                           f"{geometric:.4g} m (tolerance {TOLERANCE:g} m)")
        if torque > torque_tol / 2:
            reasons.append(f"a system needs {torque:.4g} N m beyond a torque limit on the "
                           f"true dynamics (tolerance {torque_tol:.3g} N m)")
        if hard:
            reasons.append(f"a system leaves a joint limit on the true dynamics by "
                           f"{joint:.4g} rad or rad/s (a hard limit)")
        return _Verdict(
            certified=not reasons,
            broken=geometric > TOLERANCE or torque > torque_tol or hard,
            increment=geometric + TOLERANCE / 2 if geometric > TOLERANCE / 2 else 0.0,
            torque_increment=torque + torque_tol / 2 if torque > torque_tol / 2 else 0.0,
            joint_increment=joint + JOINT_TOLERANCE / 2 if joint > RESOLUTION else 0.0,
            reason="; ".join(reasons),
        )
    allowed = 1.0 - built.constraints.probability
    # Only a kind of constraint some system breaks (certify's resolution) gets a margin.
    torque_broken = torque > torque_rounding(*built.torque_limits)
    joint_broken = joint > RESOLUTION
    n = check.random_systems
    k = round(check.share_violating_random * n)
    _, upper = clopper_pearson(k, n)
    return _Verdict(
        certified=upper <= allowed and not hard,
        broken=upper > allowed or hard,
        increment=max(geometric / 2, TOLERANCE) if geometric > RESOLUTION or not (
            torque_broken or joint_broken) else 0.0,
        torque_increment=max(torque / 2, torque_tol) if torque_broken else 0.0,
        joint_increment=max(joint / 2, JOINT_TOLERANCE) if joint_broken else 0.0,
        reason=f"{k} of {n} random systems break a constraint on the true dynamics (95 % "
        f"Clopper-Pearson upper bound {upper:.4g} > 1 - p = {allowed:g}; worst by "
        f"{check.worst_violation:.4g} m" + (f", torque by {torque:.4g} N m" if torque else "")
        + (f", a joint limit by {joint:.4g} rad or rad/s" if joint else "")
        + ")"
        + (f"; {_hard_limit_reason(check)}" if hard else ""),
        share=k / n,
        upper=upper,
    )


def _hard_limit_reason(check: CertifyResult) -> str:
    """In words: how many systems certify finds beyond a hard (joint) limit, and by how
    much."""
    beyond = round(check.share_joint_limit_exceeding * check.systems)
    checked = (f"the first {check.systems} systems checked (the check stops at the first "
               "chunk with one; `motionuq certify` checks every system)" if check.stopped_early
               else f"{check.systems} systems")  # fmt: skip
    return (f"{beyond} of {checked} leave a joint position or velocity limit on the true "
            f"dynamics (by up to {check.joint_limit_violation:.4g} rad or rad/s; a hard "
            "limit)")


def hard_limit_check(
    built: Built, result: SolveResult, certification: CertifyResult | None,
    runner: Runner | None,
) -> tuple[SolveResult, CertifyResult | None]:
    """The hard-limit rule (module docstring) for a converged plan of a robot with joint
    limits. Its certification, when it has one (worst-case, chance), decides. Otherwise:
    a closed loop with uncertain parameters (its tracked motion, uncertain) is certified
    on the systems `motionuq certify` draws by default (CERTIFY_SAMPLES, the problem's
    seed) and that certification returned; a planned path that every system follows (the
    inverse formulation, and the deterministic closed loop, whose nominal arm tracks it
    exactly) is checked on certify's check grid itself, the same for every system
    (`path_limit_excess`). A plan found beyond a joint limit (by more than RESOLUTION) is
    `not-certified`. An open-loop plan (forward: each system's motion under the planned
    torques is its own) is certified as a closed loop is, on the nominal arm alone when
    nothing is uncertain; a plan whose certification the reference integrator cannot
    integrate is `inaccurate` (no verdict on its limits). Returns the plan and the
    certification (None: none was made)."""
    if result.status != "converged" or built.joint_limits is None:
        return result, certification
    tracked = built.is_closed_loop and built.is_uncertain
    if certification is None and (tracked or not built.is_inverse):
        try:
            # Stopped at the first chunk with a system beyond a limit: the verdict is then
            # `not-certified` whatever the rest shows (`motionuq certify` checks them all).
            certification = certify(built, result.control_points, CERTIFY_SAMPLES, built.seed,
                                    runner, stop_at_hard_limit=True)  # fmt: skip
        except SimulationError as error:
            # No verdict on the hard limits without the true motion: never `converged`.
            return dataclasses.replace(result, status="inaccurate", message=(
                f"{result.message}; inaccurate: replayed on the true dynamics (the reference "
                "integrator) for the hard-limit check, the reference integrator could not "
                f"follow the planned systems ({error}): the plan's statistics and "
                "constraints do not describe the robot")), None
    if certification is not None:
        if certification.share_joint_limit_exceeding > 0.0:
            reason = _hard_limit_reason(certification)
        else:
            return result, certification
    elif built.is_inverse:
        excess = path_limit_excess(built, result.control_points)
        if not excess > RESOLUTION:
            return result, certification
        reason = (f"the planned path, which every system follows, leaves a joint position or "
                  f"velocity limit by {excess:.4g} rad or rad/s on certify's check grid (a "
                  "hard limit)")
    else:
        return result, certification
    return dataclasses.replace(
        result, status="not-certified", message=f"{result.message}; not certified: {reason}"
    ), certification


def path_limit_excess(built: Built, control_points: NDArray) -> float:
    """The largest excess [rad or rad/s] of a planned joint path (n_ctrl, n) over the joint
    limits on certify's check grid (`check_grid`): max of lower - q, q - upper, |qd| -
    v_max (<= 0: within), as certify computes it for every system that follows the path."""
    fine = check_grid(built.grid)
    spline = built.spline.spline(control_points)
    states = np.concatenate([spline(fine), spline.derivative()(fine)], axis=-1)
    return float(joint_limit_excess(states[None], built.joint_limits)[0])


@dataclass
class PlanOutcome:
    """The final solve, the deterministic warm start (if any), every start and timings [s].

    margin [m]: the margin on every geometric constraint that `result` was solved with
    (torque_margin [N m]: on the statistical torque limits of a joint-path plan);
    certification: the final check of a worst-case or chance plan on the systems the
    default `motionuq certify` draws, or the hard-limit check of a sigma-mode or
    deterministic plan of a robot with joint limits (`hard_limit_check`; None when there
    was none or it was not reached);
    joint_margin [rad, rad/s]: on the joint-limit rows.
    """

    result: SolveResult
    deterministic: SolveResult | None
    starts: list[StartRecord] = field(default_factory=list)
    tightening: list[TighteningRound] = field(default_factory=list)
    timing: dict = field(default_factory=dict)
    margin: float = 0.0
    certification: CertifyResult | None = None
    torque_margin: float = 0.0
    joint_margin: float = 0.0
    implicit_step: float | None = None
    """[s] The implicit closed loop's step the plan was solved with (`Built.implicit_step`)."""


def _run_starts(
    built: Built,
    deterministic: bool,
    candidates: list[tuple[str, NDArray]],
    n_starts: int,
    progress: ProgressCallback | None,
    phase: str,
    margin: float = 0.0,
) -> tuple[SolveResult, list[StartRecord], list[SolveResult]]:
    objective = built.objective
    weights = None
    if deterministic and not (objective.effort or objective.power or objective.terminal_mean_error):
        weights = {"effort": 1.0}  # the variance of a deterministic arm is 0: use effort
    problem = planning_problem(built, deterministic=deterministic, weights=weights, margin=margin)
    results: list[SolveResult] = []
    summaries: list[StartRecord] = []
    limit = min(len(candidates), n_starts + RESCUE_STARTS)
    for k, (label, x0) in enumerate(candidates[:limit]):
        if k >= n_starts and any(r.status == "converged" for r in results):
            break
        result = run_slsqp_as_configured(
            built, problem, x0, progress=progress, label=f"{phase}:{label}"
        )
        results.append(result)
        summaries.append(
            StartRecord(
                label=label,
                status=result.status,
                objective=result.evaluation.total
                if result.evaluation is not None
                else float("nan"),
                max_violation=result.max_violation,
                iterations=result.iterations,
                seconds=result.seconds,
                phase=phase,
                rescue=k >= n_starts,
            )
        )
    return best_of(results), summaries, results


def plan(
    built: Built,
    progress: ProgressCallback | None = None,
    warm_start: NDArray | None = None,
    runner: Runner | None = None,
) -> PlanOutcome:
    """Solve the problem's NLP as configured (see the module docstring).

    warm_start: control points (n_ctrl, n) to start the uncertain problem from instead of
    the deterministic warm start (the plan of a lower order, `motionuq.planning.order`);
    runner: where certify-and-tighten integrates its true-dynamics systems (default: this
    process); with n_workers >= 2, also how many of this machine's cores (at most
    os.cpu_count()) an uncertain formulation may split its batch's motion over
    (`Built.sample_workers`). The numbers do not depend on it.
    """
    cores = 1
    if runner is not None and runner.backend != "serial":
        cores = min(runner.n_workers, os.cpu_count() or 1)
    if cores >= 2 and built.sample_workers < 2:
        # The uncertain phase may integrate its batch on as many of this machine's cores
        # (the same numbers; `motionuq.models.split`).
        built = dataclasses.replace(built, sample_workers=cores)
    solver = built.solver
    candidates = start_candidates(built)
    started = time.perf_counter()
    timing: dict = {}
    deterministic_result = None
    starts: list[StartRecord] = []
    all_runs: list[SolveResult] = []
    uncertain = built.is_uncertain
    if not uncertain or (warm_start is None and solver.warm_start == "deterministic"):
        t0 = time.perf_counter()
        deterministic_result, summaries, runs = _run_starts(
            built, True, candidates, solver.starts, progress, "deterministic"
        )
        timing["deterministic_seconds"] = time.perf_counter() - t0
        starts += summaries
        all_runs += runs
        if not uncertain:
            deterministic_result, certification = hard_limit_check(
                built, deterministic_result, None, runner
            )
            timing["wall_seconds"] = time.perf_counter() - started
            _add_counters(timing, all_runs)
            return PlanOutcome(deterministic_result, None, starts, [], timing,
                               certification=certification)  # fmt: skip
    t0 = time.perf_counter()
    if warm_start is not None:
        built = _step_along(built, warm_start, timing)
        uncertain_candidates = [("previous-order", np.asarray(warm_start, dtype=float))]
        uncertain_candidates += candidates
        n_first = 1
    elif deterministic_result is not None and deterministic_result.status != "failed":
        warm = deterministic_result.control_points
        built = _step_along(built, warm, timing)
        if built.objective.terminal_variance > 0:
            warm, runs = _variance_continuation(built, warm)
            all_runs += runs
        uncertain_candidates = [("deterministic-optimum", warm)]
        uncertain_candidates += candidates
        n_first = 1
    else:
        built = _step_along(built, candidates[0][1], timing)
        uncertain_candidates, n_first = candidates, solver.starts
    final, summaries, runs = _run_starts(
        built, False, uncertain_candidates, n_first, progress, "uncertain"
    )
    starts += summaries
    all_runs += runs
    tightening: list[TighteningRound] = []
    margin = 0.0
    certification = None
    torque_margin = joint_margin = 0.0
    if built.constraints.mode in ("worst-case", "chance") and final.status == "converged":
        final, tightening, (margin, torque_margin, joint_margin), runs, certification = (
            _tighten(built, final, progress, runner)
        )
        all_runs += runs
    final, certification = hard_limit_check(built, final, certification, runner)
    timing["uncertain_seconds"] = time.perf_counter() - t0
    timing["wall_seconds"] = time.perf_counter() - started
    _add_counters(timing, all_runs)
    return PlanOutcome(
        final, deterministic_result, starts, tightening, timing, margin, certification,
        torque_margin, joint_margin, built.implicit_step,
    )


def _step_along(built: Built, control_points: NDArray, timing: dict) -> Built:
    """built with its implicit closed loop's step fixed by the step rule along the
    uncertain phase's first start (`motionuq.nlp.steprule`; timed as step_rule_seconds),
    for every SLSQP run that follows; built itself when it has no such loop."""
    if not steprule.needs_step(built):
        return built
    t0 = time.perf_counter()
    built = steprule.with_step(built, np.asarray(control_points, dtype=float))
    timing["step_rule_seconds"] = time.perf_counter() - t0
    return built


VARIANCE_CONTINUATION = (1.0, 0.5, 0.2)


def _variance_continuation(built: Built, x0: NDArray) -> tuple[NDArray, list[SolveResult]]:
    """A warm start for objectives with terminal variance: from the deterministic optimum,
    the uncertain effort design, then blends w effort/E + (1 - w) variance/V (E, V the
    effort design's values) for w in VARIANCE_CONTINUATION. Jumping straight from the
    deterministic optimum to a variance objective tends to stall in a poorer local optimum
    (measured on the paper problem: terminal variance 0.184 m^2 instead of 0.127 m^2)."""
    runs: list[SolveResult] = []
    scales = None
    x = x0
    for weight in VARIANCE_CONTINUATION:
        if scales is None:
            weights = {"effort": 1.0}
        else:
            weights = {"effort": weight / scales[0], "terminal_variance": (1 - weight) / scales[1]}
        result = run_slsqp_as_configured(
            built, planning_problem(built, weights=weights), x, label=f"continuation w={weight}"
        )
        runs.append(result)
        if result.status != "converged":
            break
        x = result.control_points
        if scales is None:
            scales = (
                max(result.evaluation.terms["effort"], 1e-12),
                max(result.evaluation.terms["terminal_variance"], 1e-12),
            )
    return x, runs


def _tighten(
    built: Built, result: SolveResult, progress: ProgressCallback | None, runner: Runner | None
) -> tuple[
    SolveResult,
    list[TighteningRound],
    tuple[float, float, float],
    list[SolveResult],
    CertifyResult | None,
]:
    """Certify-and-tighten rounds for worst-case and chance constraints (module docstring).

    Returns the plan, the rounds, the margins the plan was solved with (geometric [m], on
    the torque limits [N m], on the joint limits [rad, rad/s]), every extra SLSQP run and
    the final check (None when the plan did not reach it). The plan's status is
    `not-certified` whenever certify finds it breaking what its mode promises (`_verdict`).
    """
    margin = torque_margin = joint_margin = 0.0
    rounds: list[TighteningRound] = []
    runs: list[SolveResult] = []
    # Chance mode needs enough systems for its interval (200 with none violating still
    # leave an upper bound of 1.8 %): its rounds check CERTIFY_SAMPLES systems, its final
    # check `chance_samples`.
    chance = built.constraints.mode == "chance"
    n_check = CERTIFY_SAMPLES if chance else TIGHTEN_CHECK_SAMPLES
    n_final = chance_samples(built.constraints.probability) if chance else CERTIFY_SAMPLES

    def not_certified(verdict: _Verdict, why: str) -> SolveResult:
        return dataclasses.replace(
            result,
            status="not-certified",
            message=f"{result.message}; not certified: {verdict.reason}; {why}",
        )

    for round_index in range(MAX_TIGHTENING + 1):
        check = certify(built, result.control_points, n_check, seed=built.seed + 1, runner=runner)
        verdict = _verdict(built, check)
        rounds.append(
            TighteningRound(
                round_index, margin, check.worst_violation, result.status,
                verdict.share, verdict.upper, torque_margin, joint_margin,
            )
        )
        if verdict.certified:
            break
        if round_index == MAX_TIGHTENING:
            if verdict.broken:
                result = not_certified(verdict, f"after {MAX_TIGHTENING} tightening rounds")
            break
        tightened_margin = margin + verdict.increment
        tightened_torque = torque_margin + verdict.torque_increment
        tightened_joint = joint_margin + verdict.joint_increment
        candidate = run_slsqp_as_configured(
            built,
            planning_problem(
                built,
                margin=tightened_margin,
                torque_margin=tightened_torque,
                joint_margin=tightened_joint,
            ),
            result.control_points,
            progress=progress,
            label=f"tighten-{round_index + 1}",
        )
        runs.append(candidate)
        if candidate.status != "converged":
            rounds.append(
                TighteningRound(
                    round_index + 1, tightened_margin, float("nan"), candidate.status,
                    torque_margin=tightened_torque, joint_margin=tightened_joint,
                )
            )
            if verdict.broken:
                result = not_certified(
                    verdict,
                    f"the re-solve with a margin of {tightened_margin:.4g} m ended "
                    f"{candidate.status}",
                )
            break
        result, margin = candidate, tightened_margin
        torque_margin, joint_margin = tightened_torque, tightened_joint
    certification = None
    if result.status == "converged":
        # The final check: the systems `motionuq certify` draws by default.
        certification = certify(built, result.control_points, n_final, built.seed, runner)
        final = _verdict(built, certification)
        if final.broken:
            result = not_certified(final, "found by the final check on the default systems")
    return result, rounds, (margin, torque_margin, joint_margin), runs, certification


def _add_counters(timing: dict, results: list[SolveResult]) -> None:
    """Totals over every SLSQP run of the solve (all starts, phases and rounds)."""
    timing["iterations"] = int(sum(r.iterations for r in results))
    timing["function_evaluations"] = int(sum(r.function_evaluations for r in results))
    timing["gradient_evaluations"] = int(sum(r.gradient_evaluations for r in results))
    timing["propagations"] = int(sum(r.propagations for r in results))
    timing["starts_tried"] = len(results)
