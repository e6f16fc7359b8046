# ruff: noqa: E501 - the summary is Markdown tables built line by line; wrapping them hurts
"""`make reproduce-paper`: the paper's three designs, a Pareto sweep and a summary.md.

    python -m motionuq.commands.reproduce --out results/paper [--workers 2] [--setup-seconds S]

Writes into the output folder: the three result files and their figures (the paper's
Figures 2-4 are `paper-deterministic-joints.png`, `paper-uncertain-effort-tip.png` and
`paper-terminal-variance-tip.png`), the sweep file and its Pareto figure, and
`summary.md`, every number of which is computed by this run (only the paper's own numbers
are typed in, as constants below).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motionuq.checks.certify import CertifyResult, certify
from motionuq.checks.montecarlo import MonteCarloComparison, compare, monte_carlo
from motionuq.commands.lockfile import LockCheck, check_lock, lock_line
from motionuq.commands.pareto import sweep
from motionuq.commands.workflows import command_runner, pareto_arrays, pareto_figure, solve
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5
from motionuq.output.atomic import write_text
from motionuq.output.report import number
from motionuq.parallel import Runner
from motionuq.planning.pareto import nondominated
from motionuq.planning.planner import chance_samples
from motionuq.records import ParetoRecord, PlanRecord
from motionuq.spec import load_problem
from motionuq.version import __version__

CONFIGS = Path(__file__).resolve().parents[2] / "configs" / "paper"
DESIGNS = ("deterministic", "uncertain-effort", "terminal-variance")
# Our addition: the uncertain effort design with worst-case instead of mean - std constraints.
WORST_CASE = "worst-case"
WORST_CASE_OVERRIDES = ("constraints.mode=worst-case", "name=paper-uncertain-worst-case")
# And with a chance constraint: at least 99 % of the realisable systems keep every constraint.
CHANCE = "chance"
CHANCE_PROBABILITY = 0.99
CHANCE_OVERRIDES = (
    "constraints.mode=chance",
    f"constraints.probability={CHANCE_PROBABILITY}",
    "name=paper-uncertain-chance",
)
ADDED = {WORST_CASE: WORST_CASE_OVERRIDES, CHANCE: CHANCE_OVERRIDES}
# The paper problem three ways (issue: formulations and controllers): today's open-loop
# torque design, the same path tracked by PD feedback at the stated default gains, and the
# inverse formulation (position control: the path followed exactly). 16 joint-path control
# points: with 12 the inverse design cannot keep its torque statistics inside +-10 N m.
CLOSED_LOOP = "closed-loop"
INVERSE = "inverse"
PATH_CONTROL_POINTS = 16
FORMS = {
    CLOSED_LOOP: ("formulation=inverse", "controller.kind=pd",
                  f"controls.control_points={PATH_CONTROL_POINTS}", "name=paper-closed-loop"),
    INVERSE: ("formulation=inverse", f"controls.control_points={PATH_CONTROL_POINTS}",
              "name=paper-inverse"),
}  # fmt: skip
FORMS_CERTIFY_SAMPLES = 500  # the closed loop's true dynamics cost ~20 ms a system

# The paper's numbers (section 6, Tables 6.1-6.2).
PAPER_EFFORT = {"deterministic": 2770.0, "uncertain-effort": 3530.0, "terminal-variance": 5910.0}
PAPER_TERMINAL_STD = {"uncertain-effort": (0.191, 0.133), "terminal-variance": (0.144, 0.114)}
PAPER_MACHINE = "workstation with 8 Intel Xeon 2.33 GHz cores, Matlab (PARFOR enabled)"
PAPER_EVALUATION_SECONDS = {"deterministic": 0.18, "uncertain": 0.64}
PAPER_SOLVE_SECONDS = {"deterministic": 1709.0, "uncertain": 5071.0, "uncertain_total": 6780.0}
MONTE_CARLO_SAMPLES = 20_000
CERTIFY_SAMPLES = 2000
SWEEP_POINTS = 11


def _say(message: str) -> None:
    print(message, flush=True)


def _median_time(function, repeats: int = 20) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def _evaluation_times() -> dict:
    """Median seconds of one function evaluation (Table 6.1) and of value + gradient."""
    problem = load_problem(CONFIGS / "uncertain-effort.yaml")
    built = build(problem)
    from motionuq.planning.starts import initial_plan

    x = initial_plan(built)
    out = {}
    for label, deterministic in (("deterministic", True), ("uncertain", False)):
        nlp = planning_problem(built, deterministic=deterministic)
        nlp.evaluate(x, True)  # warm (compiled kernel)
        out[label] = _median_time(lambda nlp=nlp: nlp.evaluate(x))
        out[label + "_with_gradient"] = _median_time(lambda nlp=nlp: nlp.evaluate(x, True))
    return out


def _warm_kernel() -> float:
    """Seconds to compile the numba kernel (or load it from its disk cache) by one value
    and gradient evaluation, so that no solve time below includes it."""
    built = build(load_problem(CONFIGS / "uncertain-effort.yaml"))
    from motionuq.planning.starts import initial_plan

    start = time.perf_counter()
    planning_problem(built).evaluate(initial_plan(built), True)
    return time.perf_counter() - start


def run(
    out_dir: Path,
    workers: int = 2,
    setup_seconds: float | None = None,
    runner: Runner | None = None,
    lock: LockCheck | None = None,
) -> Path:
    """The reproduction of the module docstring into `out_dir`; returns summary.md's path.
    The Monte Carlo checks, the certifications and the sweep run on `runner` (the
    caller's, left open), else the checks on a new `Runner(workers)` and the sweep on the
    runner `commands.pareto.sweep` builds."""
    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    _say("compiling the kernel (or loading it from the cache) ...")
    kernel_seconds = _warm_kernel()
    records = {}
    checks: dict[str, Checks] = {}
    with command_runner(runner, workers) as active:
        for design in (*DESIGNS, *ADDED):
            if design in ADDED:
                _say(f"solving uncertain-effort with {design} constraints ...")
                output = solve(CONFIGS / "uncertain-effort.yaml", out_dir, ADDED[design],
                               runner=active)
            else:
                _say(f"solving {design} ...")
                output = solve(CONFIGS / f"{design}.yaml", out_dir)
            records[design] = output.record
            _say(
                f"  {output.record.status}, effort {output.record.objective['effort']:.6g}, "
                f"{output.record.timing['wall_seconds']:.3g} s"
            )
        for form in FORMS:
            _say(f"solving uncertain-effort as {form} ...")
            output = solve(CONFIGS / "uncertain-effort.yaml", out_dir, FORMS[form], runner=active)
            records[form] = output.record
            _say(f"  {output.record.status}, effort {output.record.objective['effort']:.6g}, "
                 f"{output.record.timing['wall_seconds']:.3g} s")
        for design in (*DESIGNS, *ADDED, *FORMS):
            checks[design] = _check(design, records[design], out_dir, active)
        forms_figure = _forms_figure(records, out_dir / "paper-three-ways-tip.png")
    _say(f"Pareto sweep ({SWEEP_POINTS} points, {workers} workers) ...")
    sweep_started = time.perf_counter()
    problem = load_problem(CONFIGS / "uncertain-effort.yaml")
    # A reproduction recomputes everything: an earlier sweep file would be resumed.
    (out_dir / f"{problem.name}-pareto.h5").unlink(missing_ok=True)
    sweep_path, pareto = sweep(problem, out_dir, SWEEP_POINTS, workers=workers, runner=runner)
    sweep_seconds = time.perf_counter() - sweep_started
    pareto_figure = _pareto_figure(pareto, out_dir / f"{problem.name}-pareto.png")
    _say("timing one function evaluation ...")
    evaluation = _evaluation_times()
    compute_seconds = time.perf_counter() - started
    text = summary_markdown(
        records, checks, pareto, evaluation, sweep_seconds, compute_seconds, setup_seconds, workers,
        kernel_seconds, lock,
    )
    _say(f"wrote {forms_figure.name}")
    summary = write_text(out_dir / "summary.md", text)
    _say(
        f"wrote {summary} and {sweep_path.name}, {pareto_figure.name} "
        f"(compute {compute_seconds:.0f} s)"
    )
    return summary


@dataclass(frozen=True)
class Checks:
    """The true-dynamics checks of one design: its certification and, for the uncertain
    paper designs, the gPC-vs-Monte Carlo comparison (None otherwise)."""

    certify: CertifyResult
    monte_carlo: MonteCarloComparison | None = None

    def sections(self) -> dict[str, dict]:
        """The result file's `monte_carlo` (if any) and `certify` groups."""
        sections = {}
        if self.monte_carlo is not None:
            sections["monte_carlo"] = self.monte_carlo.as_section()
        sections["certify"] = self.certify.as_section()
        return sections


def _check(design: str, record: PlanRecord, out_dir: Path, runner: Runner) -> Checks:
    """Monte Carlo (uncertain paper designs) and certification of one design on the true
    dynamics, stored into its result file."""
    overrides = {**ADDED, **FORMS}.get(design, ())
    added = design in ADDED or design in FORMS
    file = CONFIGS / ("uncertain-effort.yaml" if added else f"{design}.yaml")
    problem = load_problem(file, overrides)
    built = build(problem)
    comparison = None
    if problem.is_uncertain and not added:
        _say(f"Monte Carlo check of {design} ({MONTE_CARLO_SAMPLES} samples) ...")
        mc = monte_carlo(built, record.control_points, MONTE_CARLO_SAMPLES, seed=1, runner=runner)
        comparison = compare(record, mc)
    # A chance design needs enough systems to show its probability (planning.planner).
    samples = chance_samples(CHANCE_PROBABILITY) if design == CHANCE else CERTIFY_SAMPLES
    if design in FORMS:
        samples = min(samples, FORMS_CERTIFY_SAMPLES)
    _say(f"certifying {design} ({samples} random systems) ...")
    result = certify(built, record.control_points, samples, seed=2, runner=runner)
    checks = Checks(result, comparison)
    hdf5.update_sections(out_dir / f"{problem.name}.h5", checks.sections())
    return checks


def _pareto_figure(pareto: ParetoRecord, path: Path) -> Path:
    references = [
        (
            f"paper: {design.replace('-', ' ')}",
            PAPER_EFFORT[design],
            float(np.hypot(*PAPER_TERMINAL_STD[design])),
        )
        for design in ("uncertain-effort", "terminal-variance")
    ]
    title = "Effort vs terminal tip-error std (paper problem, payload U[0.5, 1.5])"
    return pareto_figure(pareto, path, references, title)


def _count_distinct(efforts: np.ndarray, variances: np.ndarray, rtol: float = 1e-3) -> int:
    """Points that differ from every other kept point by more than rtol in effort or variance."""
    kept: list[tuple[float, float]] = []
    for e, v in sorted(zip(efforts, variances, strict=True)):
        if all(abs(e - ke) > rtol * abs(ke) or abs(v - kv) > rtol * abs(kv) for ke, kv in kept):
            kept.append((e, v))
    return len(kept)


def _f(x: float, digits: int = 4) -> str:
    return number(float(x), digits)


def summary_markdown(
    records: dict[str, PlanRecord],
    checks: dict[str, Checks],
    pareto,
    evaluation,
    sweep_seconds,
    compute_seconds,
    setup_seconds,
    workers,
    kernel_seconds: float | None = None,
    lock: LockCheck | None = None,
) -> str:
    """summary.md: its sections in order, a blank line between them."""
    sections = (
        _header_section(compute_seconds, setup_seconds, kernel_seconds, lock),
        _choices_section(),
        _designs_section(records),
        _monte_carlo_section(checks),
        _certification_section(records, checks),
        *([_forms_section(records, checks)] if all(f in records for f in FORMS) else []),
        _pareto_section(pareto, sweep_seconds, workers),
        _timings_section(records, evaluation),
    )
    return "\n\n".join("\n".join(lines) for lines in sections) + "\n"


def _header_section(
    compute_seconds, setup_seconds, kernel_seconds, lock: LockCheck | None = None
) -> list[str]:
    """Title, versions, the lock file installed from (when the caller checked one), this
    machine beside the paper's, and how long the run took."""
    setup = (
        _f(setup_seconds, 3) + " s"
        if setup_seconds is not None
        else "not measured (already set up)"
    )
    kernel = (
        f", of which {_f(kernel_seconds, 2)} s compiling the kernel or loading it from "
        "its cache (first, excluded from every solve time below)"
        if kernel_seconds is not None
        else ""
    )
    return [
        "# Paper reproduction",
        "",
        "Generated by `make reproduce-paper` (`python -m motionuq.commands.reproduce`); every number",
        "below except the paper's own is computed by that run. Do not edit by hand.",
        "",
        f"- motionuq {__version__}, Python {platform.python_version()}, numpy {np.__version__}",
        *([lock_line(lock)] if lock is not None else []),
        f"- machine: {platform.platform()}, {os.cpu_count()} cores ({platform.processor() or 'cpu'})",
        f"- paper: {PAPER_MACHINE}",
        f"- environment set-up: {setup}; computing part of this run: {_f(compute_seconds, 3)} s{kernel}",
    ]


def _choices_section() -> list[str]:
    """What the paper fixes, what it leaves open and what configs/paper chose (fixed text)."""
    return [
        "## What the paper leaves open, and what we chose",
        "",
        "The paper fixes the arm (every parameter one: link lengths 1 m, masses 1 kg, payload 1 kg,",
        "gravity 1 m/s^2), t_f = 1.5 s, q(0) = (pi/6, pi/6), q(t_f) = (-pi/6, -pi/6), rest at both",
        "ends, torques in [-10, 10] N m, a wall and one obstacle, a 5th-order gPC with",
        "n_cp = 3 n_b = 18. It does not give the obstacle, the spline, the time grid, nor how its",
        '"uniform, unity mean, 0.5 variance" payload is meant. We chose (configs/paper/*.yaml):',
        "links as uniform rods; the wall x = 0 (arm on x >= 0); a circle of radius 0.23 m at",
        "(0.75, 0.95) m; cubic B-spline torques with 12 control points per joint; a 101-point task",
        "grid for the effort sum and the constraints; the payload U[0.5, 1.5] kg (a literal",
        "variance of 0.5 would admit negative masses); constraints mean - 1 std >= 0 on the",
        "per-sample signed distances. Absolute efforts therefore differ from the paper's; the",
        "ratios and the qualitative findings are what can be compared.",
    ]


def _designs_section(records: dict[str, PlanRecord]) -> list[str]:
    """The three paper designs' effort and terminal std beside the paper's, the ratios
    between them, and whether the paper's three qualitative findings hold."""
    det, unc, var = (records[d] for d in DESIGNS)
    effort = {d: records[d].objective["effort"] for d in DESIGNS}
    lines = [
        "## The three designs",
        "",
        "| design | status | effort J [(N m)^2] | paper J | terminal tip-error std [m] | paper std [m] |",
        "|---|---|---:|---:|---|---|",
    ]
    for design in DESIGNS:
        record = records[design]
        std = record.terminal_error_std
        paper_std = PAPER_TERMINAL_STD.get(design)
        lines.append(
            f"| {design} | {record.status} | {_f(effort[design], 6)} | {_f(PAPER_EFFORT[design])} | "
            f"[{_f(std[0], 3)}, {_f(std[1], 3)}] | "
            f"{f'[{paper_std[0]}, {paper_std[1]}]' if paper_std else '0 (deterministic)'} |"
        )
    det_obstacle = float(np.min(det.obstacle_mean)) if det.obstacle_mean.size else float("nan")
    return [
        *lines,
        "",
        "| finding | ours | paper |",
        "|---|---:|---:|",
        f"| uncertain effort / deterministic effort | {_f(effort['uncertain-effort'] / effort['deterministic'])} | {_f(3530 / 2770, 3)} |",
        f"| terminal-variance effort / uncertain effort | {_f(effort['terminal-variance'] / effort['uncertain-effort'])} | {_f(5910 / 3530, 3)} |",
        f"| terminal std norm, variance design / effort design | {_f(np.hypot(*var.terminal_error_std) / np.hypot(*unc.terminal_error_std))} | {_f(np.hypot(0.144, 0.114) / np.hypot(0.191, 0.133), 3)} |",
        f"| deterministic optimum: closest obstacle distance [m] (0 = touching) | {_f(det_obstacle, 3)} | touches |",
        "",
        "The paper's three qualitative findings: the deterministic optimum touches the obstacle;",
        "the uncertain effort optimum costs more effort; the terminal-variance design has a smaller",
        "terminal std and a larger effort.",
        f"Holding here: {'yes' if abs(det_obstacle) < 1e-4 else 'no'}, "
        f"{'yes' if effort['uncertain-effort'] > effort['deterministic'] else 'no'}, "
        f"{'yes' if np.hypot(*var.terminal_error_std) < np.hypot(*unc.terminal_error_std) and effort['terminal-variance'] > effort['uncertain-effort'] else 'no'}.",
    ]


def _monte_carlo_section(checks: dict[str, Checks]) -> list[str]:
    """How far the gPC tip mean and std of the two uncertain designs are from Monte Carlo
    of the true dynamics, in metres and in Monte Carlo standard errors."""
    lines = [
        "## gPC statistics against Monte Carlo of the true dynamics",
        "",
        f"{MONTE_CARLO_SAMPLES} samples of the payload, each integrated by scipy's adaptive DOP853",
        "(rtol 1e-10); largest difference over the 101 grid times and both tip coordinates, and",
        "the same in units of the Monte Carlo standard error (SE).",
        "",
        "| design | tip mean: max error [m] | in SE | tip std: max error [m] | in SE |",
        "|---|---:|---:|---:|---:|",
    ]
    for design in DESIGNS[1:]:
        mc = checks[design].monte_carlo
        lines.append(
            f"| {design} | {_f(mc.tip_mean_max_error, 3)} | {_f(mc.tip_mean_max_error_in_se, 3)} | "
            f"{_f(mc.tip_std_max_error, 3)} | {_f(mc.tip_std_max_error_in_se, 3)} |"
        )
    return lines


def _certification_section(records: dict[str, PlanRecord], checks: dict[str, Checks]) -> list[str]:
    """Every design (the paper's three, worst-case and chance) certified on random
    payloads of the true dynamics: the share breaking a constraint, its interval and the
    worst violation; with the effort the worst-case and chance designs pay for it."""
    effort = records["uncertain-effort"].objective["effort"]
    lines = [
        "## Certification on the true dynamics",
        "",
        f"{CERTIFY_SAMPLES} random payloads plus an even grid over [0.5, 1.5] kg (ends included),",
        "each integrated by the adaptive reference integrator and checked on a time grid 10x",
        "finer than the task grid. The mean - 1 std constraints of the paper leave a share of",
        "the realisable systems in collision: that share is the price of the shortcut",
        "(`constraints.mode: worst-case` removes it).",
        "",
        f"The last rows are the uncertain effort design solved with `constraints.mode: worst-case` "
        f"(effort {_f(records[WORST_CASE].objective['effort'], 6)}, "
        f"{_f(records[WORST_CASE].objective['effort'] / effort)} times the "
        "mean - std design's) and with `constraints.mode: chance` at probability "
        f"{CHANCE_PROBABILITY:g} (effort {_f(records[CHANCE].objective['effort'], 6)}, "
        f"{_f(records[CHANCE].objective['effort'] / effort)} times; "
        f"certified on {chance_samples(CHANCE_PROBABILITY)} random systems, enough for the 95 % "
        "Clopper-Pearson interval of its share to show the probability). The interval is that "
        "of the share of random systems breaking a constraint.",
        "",
        "| design | status | systems | share breaking a constraint | 95 % interval (random) | share by > 0.1 mm | worst violation [m] | worst payload [kg] |",
        "|---|---|---:|---:|---|---:|---:|---:|",
    ]
    for design in (*DESIGNS, *ADDED):
        c = checks[design].certify
        payload = c.worst_parameters.get("payload_mass", float("nan"))
        interval = (
            f"[{_f(c.share_violating_random_low, 3)}, {_f(c.share_violating_random_high, 3)}]"
            if c.constraints_mode != "none"
            else "-"  # one nominal system: no share to estimate
        )
        lines.append(
            f"| {design} | {records[design].status} | {c.systems} | {_f(c.share_violating, 3)} | "
            f"{interval} | {_f(c.share_violating_beyond_tolerance, 3)} | "
            f"{_f(c.worst_violation, 3)} | {_f(payload, 3) if np.isfinite(payload) else '-'} |"
        )
    return lines


def _forms_section(records: dict[str, PlanRecord], checks: dict[str, Checks]) -> list[str]:
    """The paper problem three ways: open loop, PD tracking, inverse formulation."""
    from motionuq.spec.sections.controller import DEFAULT_KD, DEFAULT_KP

    rows = {"open loop (the paper's design)": "uncertain-effort",
            f"closed loop, PD kp {DEFAULT_KP:g} / kd {DEFAULT_KD:g} per joint": CLOSED_LOOP,
            "inverse formulation (position control)": INVERSE}  # fmt: skip
    lines = [
        "## The paper problem three ways",
        "",
        "The uncertain effort problem (mean - 1 std constraints, payload U[0.5, 1.5] kg) solved as",
        "today's open-loop torque plan, as a joint path tracked by PD feedback (tau = tau_ff +",
        "kp (q_ref - q) + kd (qd_ref - qd), tau_ff the nominal inverse dynamics of the path), and",
        "in the inverse formulation (every system follows the path; its torques vary). The",
        f"joint-path designs use {PATH_CONTROL_POINTS} control points. Shares are of the systems",
        "certify checks on the true dynamics (the closed loop saturating at the limits; the",
        f"path designs on {FORMS_CERTIFY_SAMPLES} random systems plus the support grid): the mean",
        "- 1 std torque limits of the path designs let the heavy payloads exceed the limits, as",
        "the paper's mean - 1 std obstacle constraint lets them touch the obstacle; worst-case",
        "mode removes both. The optimum paths touch the obstacle at the task-grid times; on",
        "certify's 10x finer grid they pass into it by the worst geometric violation shown:",
        "the inverse design's path is the same for every system, so all of them do.",
        "Figure: `paper-three-ways-tip.png`.",
        "",
        "| form | status | mean effort | terminal tip-error std [m] | share breaking obstacle or wall | worst geometric violation [mm] | share exceeding a torque limit | solve [s] |",
        "|---|---|---:|---|---:|---:|---:|---:|",
    ]
    for label, design in rows.items():
        record, c = records[design], checks[design].certify
        std = record.terminal_error_std
        lines.append(
            f"| {label} | {record.status} | {_f(record.objective['effort'], 6)} | "
            f"[{_f(std[0], 3)}, {_f(std[1], 3)}] | {_f(c.share_geometric_violating, 3)} | "
            f"{_f(1e3 * c.geometric_violation, 3)} | "
            f"{_f(c.share_torque_exceeding, 3)} | {_f(record.timing['wall_seconds'], 3)} |"
        )
    return lines


def _forms_figure(records: dict[str, PlanRecord], path: Path) -> Path:
    """The tip's mean +- std over time of the three forms, one band each."""
    from motionuq.output.figures import plot_tip_bands

    labelled = {"open loop": records["uncertain-effort"], "closed loop (PD)": records[CLOSED_LOOP],
                "inverse": records[INVERSE]}  # fmt: skip
    return plot_tip_bands(labelled, path, "The paper problem: open loop, PD tracking, inverse")


def _pareto_section(pareto: ParetoRecord, sweep_seconds, workers) -> list[str]:
    """The weighted sweep's points (weight, effort, terminal variance and std, whether
    non-dominated), how many non-dominated points are distinct, and whether effort rises
    along them as the terminal std falls."""
    arrays = pareto_arrays(pareto)
    indices, weights, statuses = arrays["index"], arrays["weight"], arrays["status"]
    efforts, variances = arrays["effort"], arrays["terminal_variance"]
    stds = arrays["terminal_error_std"]
    mask = nondominated(efforts, variances)
    # Along the non-dominated points sorted by falling terminal variance, effort must rise.
    order = np.argsort(-variances)
    front = efforts[order][mask[order]]
    monotone = bool(np.all(np.diff(front) >= -1e-9 * efforts.max()))
    distinct = _count_distinct(efforts[mask], variances[mask])
    lines = [
        f"## Pareto sweep ({len(indices)} points, {workers} workers, {_f(sweep_seconds, 3)} s)",
        "",
        "w * effort / E0 + (1 - w) * terminal variance / V0, E0 and V0 from the two anchor",
        "designs; figure `paper-uncertain-effort-pareto.png`.",
        "",
        "| w | status | effort | terminal variance [m^2] | terminal std [m] | non-dominated |",
        "|---:|---|---:|---:|---|---|",
    ]
    for k in range(len(indices)):
        lines.append(
            f"| {_f(weights[k], 2)} | {statuses[k]} | {_f(efforts[k], 6)} | {_f(variances[k], 4)} | "
            f"[{_f(stds[k][0], 3)}, {_f(stds[k][1], 3)}] | {'yes' if mask[k] else 'no'} |"
        )
    return [
        *lines,
        "",
        f"Non-dominated points: {int(np.sum(mask))}, of which distinct (differing by more than "
        f"0.1 % in effort or terminal variance): {distinct}; effort rises monotonically as the "
        f"terminal std falls along them: {'yes' if monotone else 'no'}.",
    ]


def _timings_section(records: dict[str, PlanRecord], evaluation) -> list[str]:
    """One function evaluation and the solve times beside the paper's Tables 6.1 and 6.2,
    and the uncertain-to-deterministic solve time ratios."""
    det, unc, var = (records[d] for d in DESIGNS)
    return [
        "## Times beside the paper's Tables 6.1 and 6.2",
        "",
        "| | ours (this machine) | paper (parallel) |",
        "|---|---:|---:|",
        f"| one deterministic function evaluation [s] | {_f(evaluation['deterministic'], 3)} | {PAPER_EVALUATION_SECONDS['deterministic']} |",
        f"| one uncertain function evaluation [s] | {_f(evaluation['uncertain'], 3)} | {PAPER_EVALUATION_SECONDS['uncertain']} |",
        f"| one uncertain evaluation with exact gradient [s] | {_f(evaluation['uncertain_with_gradient'], 3)} | - |",
        f"| deterministic solve [s] | {_f(det.timing['wall_seconds'], 3)} | {PAPER_SOLVE_SECONDS['deterministic']:.0f} |",
        f"| uncertain solve, deterministic warm start included [s] | {_f(unc.timing['wall_seconds'], 3)} | {PAPER_SOLVE_SECONDS['uncertain_total']:.0f} |",
        f"| uncertain phase / deterministic solve time | {_f(unc.timing['uncertain_seconds'] / det.timing['wall_seconds'], 3)} | 2.97 (uOpt/dOpt) |",
        f"| uncertain solve, warm start included / deterministic solve time | {_f(unc.timing['wall_seconds'] / det.timing['wall_seconds'], 3)} | 3.97 (uOpt total/dOpt) |",
        f"| terminal-variance solve [s] | {_f(var.timing['wall_seconds'], 3)} | - |",
        "",
        "Our solves use exact gradients (forward sensitivities) and SLSQP; the solve times",
        "include every start tried (in the result files' `starts`; on this problem the default",
        "inverse-dynamics guess exceeds the torque limits, so zero torque is tried first and",
        "converges) and the deterministic warm start of the uncertain designs.",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/paper")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--setup-seconds", type=float, default=None)
    parser.add_argument(
        "--lock", default=None, help="the constraints file make installed from ('' for none)"
    )
    args = parser.parse_args()
    lock = None if args.lock is None else check_lock(Path(args.lock) if args.lock else None)
    try:
        run(Path(args.out), args.workers, args.setup_seconds, lock=lock)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None


if __name__ == "__main__":
    main()
