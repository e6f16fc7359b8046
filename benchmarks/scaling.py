"""`scaling`: how the cost grows with the links, the uncertain parameters and the gPC order.

`python -m benchmarks.scaling [--quick] [--no-solve] [--cap S] [--out DIR]` writes
`benchmarks/out/scaling.json` and `benchmarks/out/scaling.png`; findings in
docs/scaling.md.

Sweeps (problems built as YAML text and loaded with `load_problem_text`):
- `links`: n in {2, 3, 4, 6} equal links of total reach 2 m, masses 1 kg, gravity 1,
  payload U[0.5, 1.5] kg (order 5: n_b = 6, n_cp = 18), hanging below a ceiling mount
  (the half-plane y <= 0) and swinging rest to rest in 1.5 s from q0 = (-pi/3, pi/(3n),
  ...) (30 deg right of straight down) to qf = (-2 pi/3, -pi/(3n), ...), viscous joint
  damping 1 N m s/rad, 12 control points per joint, per-joint torque limits ceil(1.5 x)
  the peak nominal inverse-dynamics torque of the quintic rest-to-rest path (so the plan
  used for timing, `starts.initial_plan`, is that torque, unclipped), and one circle
  out of reach (its distances are computed, it is never active), so only the arm's size
  changes the work. (Upright and undamped, as the paper's arm, SLSQP does not converge
  for n >= 3 from any start: `probe_upright_links_4`, docs/scaling.md);
- `parameters`: n_p in {1, 2, 3, 4} on the paper arm (configs/paper/uncertain-effort.yaml)
  at order 3: payload U[0.5, 1.5], links.1.length N(1, 0.02), q0.0 U[0.50, 0.55],
  links.0.mass U[0.8, 1.2], added in that order;
- `order_1d`, `order_2d`: p_o in {1..6} with the payload alone and with the payload and
  links.1.length;
- `setup`: n_p in {1..6} at order 3 (two more: links.1.mass, gravity), for the one-off
  costs: `assemble.build` (collocation nodes + LSCM factorisation),
  `assemble.planning_problem` and `plan_stats.plan_record` (what every result file costs).

Per case: n_b, n_cp, n_dir = n_ctrl * n_joints, and timings (wall, median/min/max over
repeats, and the process CPU time) of one value-only propagation
`assemble.formulation(built).outputs(P)`, one value-only and one value-and-gradient
`assemble.planning_problem(built).evaluate(P, ...)` at P = `starts.initial_plan(built)`,
a cProfile breakdown of the gradient evaluation (medians of 5 profiled calls: compiled
kernel, chain-rule and complex-step post-processing in `motionuq/propagation.py`, LSCM
fit and statistics in `motionuq/problem.py`), a prototype of the statistics' Jacobian by
the adjoint of the fit in real arithmetic (checked against the library's, see
docs/scaling.md), and one full
solve `motionuq.planning.planner.plan(built)` run in a child process that is stopped after `--cap`
seconds (default 60; the record then says `capped` and how many SLSQP iterations it did).
Log-log slopes of the measured times are fitted and set beside the expected ones.

Timings are wall-clock; the machine is shared (see `load_average_*` in the record and per
case), so the medians are quoted, and the minima are fitted too.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy (also benchmarks/__init__)

import argparse
import cProfile
import importlib
import math
import multiprocessing
import pstats
import queue
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import common

NAME = "scaling"
CONFIG = "uncertain-effort"
LINKS = (2, 3, 4, 6)
N_PARAMETERS = (1, 2, 3, 4)
ORDERS = (1, 2, 3, 4, 5, 6)
SETUP_PARAMETERS = (1, 2, 3, 4, 5, 6)
PARAMETER_ORDER = 3
LINKS_ORDER = 5
LINK_REACH = 2.0  # [m]
LINK_DAMPING = 1.0  # [N m s/rad] viscous damping of every joint of the n-link arms
LIMIT_FACTOR = 1.5  # torque limits = ceil(LIMIT_FACTOR * peak inverse-dynamics torque)
SOLVE_CAP_S = 60.0
SETUP_LIMIT_S = 180.0  # a solve's child process must be ready (imports, numba cache) by then
# Uncertain parameters of the paper arm, in the order they are added.
PARAMETERS = (
    ("payload_mass", "{distribution: uniform, low: 0.5, high: 1.5}"),
    ("links.1.length", "{distribution: normal, mean: 1.0, std: 0.02}"),
    ("q0.0", "{distribution: uniform, low: 0.50, high: 0.55}"),
    ("links.0.mass", "{distribution: uniform, low: 0.8, high: 1.2}"),
    # for the set-up sweep only
    ("links.1.mass", "{distribution: uniform, low: 0.8, high: 1.2}"),
    ("gravity", "{distribution: uniform, low: 0.9, high: 1.1}"),
)
PAPER_BLOCK = (
    "  order: 5\n  collocation: {factor: 3}\n  parameters:\n"
    "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}\n"
)
# Profiled functions: (file name, function name) -> breakdown key.
PROFILED = {
    ("kernels.py", "integrate_arm"): "kernel",
    ("propagation.py", "outputs"): "outputs",
    ("propagation.py", "_derived_with_tangents"): "post_processing",
    ("propagation.py", "complex_step"): "complex_form",  # complex-step form, on access only
    ("problem.py", "coefficients"): "lscm_fit",
    ("problem.py", "statistic"): "statistic",
    ("problem.py", "statistic_with_tangent"): "statistic",  # the gradient path's statistics
    ("problem.py", "evaluate"): "evaluate",
}


# ------------------------------------------------------------------------- problems


def paper_text(n_p: int, order: int, name: str) -> str:
    """configs/paper/uncertain-effort.yaml with the first n_p PARAMETERS at `order`."""
    text = common.config(CONFIG).read_text()
    if PAPER_BLOCK not in text or "name: paper-uncertain-effort\n" not in text:
        raise RuntimeError(f"{common.config(CONFIG)} no longer has the expected layout")
    block = f"  order: {order}\n  collocation: {{factor: 3}}\n  parameters:\n" + "".join(
        f"    {path}: {spec}\n" for path, spec in PARAMETERS[:n_p]
    )
    return text.replace(PAPER_BLOCK, block).replace(
        "name: paper-uncertain-effort\n", f"name: {name}\n"
    )


def _links_yaml(n: int, limits: list[float] | None, hanging: bool = True) -> str:
    length = LINK_REACH / n
    bend = math.pi / (3 * n)
    if hanging:  # below the mount: a swing from 30 deg right of straight down to 30 left
        q0 = [-math.pi / 3] + [bend] * (n - 1)
        qf = [-2 * math.pi / 3] + [-bend] * (n - 1)
        wall, center, damping = "[0, -1]", "[1.8, -1.8]", [LINK_DAMPING] * n
    else:  # upright (the paper's poses for n = 2), undamped: see docs/scaling.md
        q0 = [math.pi / 6] + [bend] * (n - 1)
        qf = [-x for x in q0]
        wall, center, damping = "[1, 0]", "[1.8, 1.8]", [0.0] * n
    pairs = "[-1000, 1000]" if limits is None else str([[-x, x] for x in limits])
    links = "".join(f"    - {{length: {length!r}, mass: 1.0}}\n" for _ in range(n))
    return (
        f"name: scaling-links-{n}\n"
        "system:\n  gravity: 1.0\n  links:\n" + links + "  payload_mass: 1.0\n"
        f"  joint_damping: {damping}\n"
        "uncertainty:\n"
        f"  order: {LINKS_ORDER}\n  collocation: {{factor: 3}}\n  parameters:\n"
        "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}\n"
        "task:\n  duration: 1.5\n"
        f"  q0: {q0}\n  qd0: {[0.0] * n}\n  qf: {qf}\n  qdf: {[0.0] * n}\n"
        "  time_points: 101\n"
        "controls:\n  degree: 3\n  control_points: 12\n"
        f"  torque_limits: {pairs}\n"
        f"environment:\n  wall: {{point: [0, 0], normal: {wall}}}\n"
        f"  obstacles:\n    - {{shape: circle, center: {center}, radius: 0.2}}\n"
        "objective:\n  effort: 1.0\n"
        "constraints:\n  sigma_factor: 1.0\n  mode: sigma\n"
        "solver:\n  warm_start: deterministic\n"
    )


def links_text(n: int, hanging: bool = True) -> tuple[str, list[float]]:
    """The n-link problem (module docstring) and its per-joint torque limits [N m]."""
    from motionuq.nlp import assemble
    from motionuq.nlp.splines import rest_to_rest_path
    from motionuq.planning.starts import path_torque
    from motionuq.spec import load_problem_text

    built = assemble.build(load_problem_text(_links_yaml(n, None, hanging), f"<links-{n}>"))
    task, family = built.problem.task, built.model
    path = rest_to_rest_path(task.duration, family.q0, family.qd0, task.qf, task.qdf)
    times = np.linspace(0.0, task.duration, 4 * task.time_points)
    tau = path_torque(built, path, times)
    limits = [float(math.ceil(LIMIT_FACTOR * t)) for t in np.max(np.abs(tau), axis=0)]
    return _links_yaml(n, limits, hanging), limits


# ------------------------------------------------------------------------- timing


def _repeat(fn: Callable[[], Any], repeats: int, warmup: int = 1) -> tuple[list, list, Any]:
    """Wall and process-CPU seconds of `repeats` calls after `warmup` calls; last result."""
    result = None
    for _ in range(warmup):
        result = fn()
    wall, cpu = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        result = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu, result


def _timed(record: dict, name: str, fn: Callable[[], Any], repeats: int, warmup: int = 1) -> Any:
    wall, cpu, result = _repeat(fn, repeats, warmup)
    record.update(common.timings(name, wall))
    record[f"{name}_cpu_median_s"] = float(statistics.median(cpu))
    return result


def _profile_once(fn: Callable[[], Any]) -> dict[str, float]:
    """Cumulative seconds of the PROFILED functions in one call of fn (cProfile)."""
    profiler = cProfile.Profile()
    profiler.enable()
    fn()
    profiler.disable()
    found = dict.fromkeys(PROFILED.values(), 0.0)
    for (filename, _, function), (_, _, _, cumulative, _) in pstats.Stats(profiler).stats.items():
        key = PROFILED.get((Path(filename).name, function))
        if key is not None:
            found[key] += cumulative
    return found


def _profile(fn: Callable[[], Any], calls: int) -> dict[str, float]:
    """Per PROFILED function, the median over `calls` profiled calls of fn of its
    cumulative seconds in the call; derived parts from those medians."""
    runs = [_profile_once(fn) for _ in range(calls)]
    found = {key: float(statistics.median(r[key] for r in runs)) for key in runs[0]}
    out = {f"{k}_s": v for k, v in found.items()}
    out["profiled_calls"] = calls
    # Derived parts of one gradient evaluation.
    out["propagation_other_s"] = found["outputs"] - found["kernel"] - found["post_processing"]
    out["statistics_and_assembly_s"] = found["evaluate"] - found["outputs"]
    out["kernel_share"] = found["kernel"] / found["evaluate"] if found["evaluate"] else None
    return out


# ------------------------------------------------------------------------- prototype


def _to_complex(value: np.ndarray, tangent: np.ndarray, step: float) -> np.ndarray:
    """What `Dual.complex_step` in motionuq/propagation.py does with a (value, tangent) pair
    (before the adjoint statistics, every gradient evaluation did it for every output)."""
    combined = np.moveaxis(tangent, -1, 1) * (1j * step)
    combined += value[:, None]
    return combined


def adjoint_sigma_statistic(
    pinv: np.ndarray, k: float, value: np.ndarray, tangent: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """mean - k std of per-sample outputs and its Jacobian, in real arithmetic.

    value (n_cp, *shape), tangent (n_cp, *shape, n_dir) as `_derived_with_tangents` has
    them before the complex step. With c = A# y, mean = c_0 and std = sqrt(sum c_j^2),
    d(mean - k std) = g . dy with g = A#_0 - (k / std) sum_{j>=1} c_j A#_j: one vector over
    the samples per output, so the derivative costs n_cp * n_dir per output instead of
    n_b * n_cp * n_dir (complex) for the fit of every tangent.
    """
    n_cp = value.shape[0]
    shape = value.shape[1:]
    n_dir = tangent.shape[-1]
    flat = value.reshape(n_cp, -1)
    c = pinv @ flat  # (n_b, m)
    variance = np.sum(c[1:] ** 2, axis=0)
    zero = variance <= 1e-28  # as motionuq.nlp.program._TINY_VARIANCE
    std = np.where(zero, 0.0, np.sqrt(np.where(zero, 1.0, variance)))
    inverse = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, std))
    g = pinv[0][:, None] - k * (pinv[1:].T @ c[1:]) * inverse  # (n_cp, m)
    dstat = np.einsum("sm,smd->md", g, tangent.reshape(n_cp, -1, n_dir), optimize=True)
    return (c[0] - k * std).reshape(shape), dstat.reshape(*shape, n_dir)


_BUILT: dict[int, Any] = {}


def worst_case_problem(problem: Any) -> Any:
    """The same problem with `constraints.mode: worst-case` (its built objects reused)."""
    import dataclasses

    from motionuq.nlp import assemble

    built = _BUILT.get(id(problem))
    if built is None:
        return None
    spec = built.problem
    constraints = dataclasses.replace(spec.constraints, mode="worst-case")
    changed = dataclasses.replace(built, problem=dataclasses.replace(spec, constraints=constraints))
    return assemble.planning_problem(changed)


def prototype(problem: Any, plan: np.ndarray, repeats: int) -> dict:
    """The sigma-mode constraint statistics (obstacles, wall) with their Jacobians: the
    library's (`PlanningProblem.statistic` on the complex outputs, plus the complex
    conversion of those outputs) against `adjoint_sigma_statistic` on real arrays, and
    the complex conversion of the outputs the default objective does not need over the
    grid (all joint positions, all states: only the tip and the states at t_f are used)."""
    from motionuq.dual import COMPLEX_STEP

    if problem.gpc is None or problem.settings.mode != "sigma":
        return {}
    outputs = problem.formulation.outputs(plan, with_directions=True)
    pinv = problem.gpc.fit.pseudo_inverse
    k = problem.settings.sigma_factor
    fields = {"obstacles": outputs.obstacles, "wall": outputs.wall}
    real = {
        name: (z[:, 0].real.copy(), np.ascontiguousarray(np.moveaxis(z.imag / COMPLEX_STEP, 1, -1)))
        for name, z in fields.items()
        if z.size
    }
    unused = {
        name: (z[:, 0].real.copy(), np.ascontiguousarray(np.moveaxis(z.imag / COMPLEX_STEP, 1, -1)))
        for name, z in (("points", outputs.points), ("states", outputs.states))
    }
    record: dict[str, Any] = {}

    def library() -> list:
        return [problem.statistic(z) for z in fields.values() if z.size]

    def library_conversion() -> list:
        return [_to_complex(v, t, COMPLEX_STEP) for v, t in real.values()]

    def adjoint() -> list:
        return [adjoint_sigma_statistic(pinv, k, v, t) for v, t in real.values()]

    def unused_conversion() -> list:
        return [_to_complex(v, t, COMPLEX_STEP) for v, t in unused.values()]

    # The worst-case statistic (eq. 22) on the same outputs: min over the point set of
    # the surrogate, the derivative at the minimiser.
    worst_case = worst_case_problem(problem)
    if worst_case is not None:
        _timed(
            record,
            "statistics_worst_case_library",
            lambda: [worst_case.statistic(z) for z in fields.values() if z.size],
            repeats,
        )
        record["worst_case_points"] = int(worst_case.settings.worst_case_points.shape[0])
    theirs = _timed(record, "statistics_library", library, repeats)
    _timed(record, "statistics_library_complex_conversion", library_conversion, repeats)
    ours = _timed(record, "statistics_adjoint", adjoint, repeats)
    _timed(record, "unused_complex_conversion", unused_conversion, repeats)
    worst = 0.0
    for z, (value, derivative) in zip(theirs, ours, strict=True):
        jac = np.moveaxis(z.imag / COMPLEX_STEP, 0, -1)
        scale = max(float(np.max(np.abs(jac))), 1e-300)
        worst = max(worst, float(np.max(np.abs(jac - derivative))) / scale)
        scale = max(float(np.max(np.abs(z.real[0]))), 1e-300)
        worst = max(worst, float(np.max(np.abs(z.real[0] - value))) / scale)
    record["statistics_adjoint_max_relative_difference"] = worst
    record["unused_complex_bytes"] = int(sum(16 * t.size + 16 * v.size for v, t in unused.values()))
    record["used_complex_bytes"] = int(sum(16 * t.size + 16 * v.size for v, t in real.values()))
    return record


# ------------------------------------------------------------------------- solves


def _solve_child(text: str, source: str, messages: Any) -> None:
    """Child process: warm the kernel, then `planner.plan`, reporting every iteration."""
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    try:
        from motionuq.nlp import assemble
        from motionuq.planning.planner import plan
        from motionuq.planning.starts import initial_plan
        from motionuq.spec import load_problem_text

        built = assemble.build(load_problem_text(text, source))
        guess = initial_plan(built)
        for deterministic in (True, False):  # numba cache load outside the timing
            assemble.planning_problem(built, deterministic=deterministic).evaluate(guess, True)
    except Exception as error:  # pragma: no cover - reported to the parent
        messages.put(("error", 0.0, f"set-up: {type(error).__name__}: {error}"))
        return
    messages.put(("ready", 0.0, None))
    start = time.perf_counter()

    def progress(info: dict) -> None:
        messages.put(("iteration", time.perf_counter() - start, info.get("label")))

    try:
        outcome = plan(built, progress=progress)
    except Exception as error:
        messages.put(("error", time.perf_counter() - start, f"{type(error).__name__}: {error}"))
        return
    seconds = time.perf_counter() - start
    result = outcome.result
    messages.put(
        (
            "done",
            seconds,
            {
                "status": result.status,
                "message": result.message,
                "objective": result.evaluation.total if result.evaluation is not None else None,
                "max_violation": result.max_violation,
                **{k: v for k, v in outcome.timing.items() if k != "wall_seconds"},
            },
        )
    )


def solve_capped(text: str, source: str, cap: float) -> dict:
    """One `planner.plan` in a child process, stopped after `cap` seconds of solving."""
    # A module-level function of an importable module pickles cleanly under spawn, also
    # when this file runs as __main__.
    target = importlib.import_module("benchmarks.scaling")._solve_child
    context = multiprocessing.get_context("spawn")
    messages = context.Queue()
    process = context.Process(target=target, args=(text, source, messages), daemon=True)
    process.start()
    spawned, started = time.monotonic(), None
    iterations, label, outcome = 0, None, None
    phases: dict[str, int] = {}
    load = os.getloadavg()
    try:
        while outcome is None:
            try:
                kind, seconds, payload = messages.get(timeout=1.0)
            except queue.Empty:
                if not process.is_alive():
                    outcome = {"status": "error", "message": "the solve process died"}
                elif started is not None and time.monotonic() - started > cap:
                    outcome = {
                        "status": "capped",
                        "message": f"stopped after {cap:g} s during start {label!r}",
                        "solve_s": cap,
                    }
                elif started is None and time.monotonic() - spawned > SETUP_LIMIT_S:
                    outcome = {"status": "error", "message": "set-up took too long"}
                continue
            if kind == "ready":
                started = time.monotonic()
            elif kind == "iteration":
                iterations, label = iterations + 1, payload
                phase = str(payload).split(":")[0]
                phases[phase] = phases.get(phase, 0) + 1
                if time.monotonic() - started > cap:
                    outcome = {
                        "status": "capped",
                        "message": f"stopped after {cap:g} s during start {label!r}",
                        "solve_s": seconds,
                    }
            elif kind == "done":
                outcome = {"solve_s": seconds, **payload}
            else:
                outcome = {"status": "error", "message": payload, "solve_s": seconds}
    finally:
        if process.is_alive():
            process.terminate()
            process.join(10)
            if process.is_alive():
                process.kill()
        process.join()
    outcome["iterations_seen"] = iterations
    outcome["iterations_seen_by_phase"] = phases
    if outcome.get("solve_s") and iterations:
        outcome["seconds_per_iteration"] = outcome["solve_s"] / iterations
    outcome["load_average"] = list(load)
    return outcome


def solve_case(text: str, source: str, cap: float, repeats: int) -> dict:
    """`solve_capped` `repeats` times (once if the first is capped or slower than cap / 3)."""
    runs = [solve_capped(text, source, cap)]
    first = runs[0]
    if first.get("status") not in ("capped", "error") and first["solve_s"] < cap / 3:
        runs += [solve_capped(text, source, cap) for _ in range(repeats - 1)]
    record = dict(runs[0])
    record.update(common.timings("solve", [r["solve_s"] for r in runs if "solve_s" in r]))
    record["same_status_every_repeat"] = len({r.get("status") for r in runs}) == 1
    return record


# ------------------------------------------------------------------------- one case


def measure(label: str, text: str, repeats: int, light: bool = False) -> dict:
    """Sizes, timings, cProfile breakdown and the adjoint prototype of one problem."""
    from motionuq.nlp import assemble
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem_text

    common.log(f"{NAME}: {label}")
    problem = load_problem_text(text, f"<{label}>")
    record: dict[str, Any] = {"label": label, "load_average": list(os.getloadavg())}
    built = _timed(record, "build", lambda: assemble.build(problem), max(3, repeats // 2))
    planning = _timed(
        record, "problem_setup", lambda: assemble.planning_problem(built), max(3, repeats // 2)
    )
    propagator = assemble.formulation(built)
    plan = initial_plan(built)
    gpc = built.gpc
    record.update(
        {
            "n_joints": built.model.n_joints,
            "n_p": gpc.basis.n_p if gpc else 0,
            "order": gpc.basis.order if gpc else 0,
            "n_b": gpc.basis.n_b if gpc else 1,
            "n_cp": gpc.fit.n_cp if gpc else 1,
            "n_ctrl": built.spline.n_ctrl,
            "n_dir": propagator.n_directions,
            "n_steps": propagator.integrator.n_steps,
            "n_t": len(built.grid),
        }
    )
    _timed(record, "propagation", lambda: propagator.outputs(plan), repeats)
    value = _timed(record, "evaluation_value", lambda: planning.evaluate(plan), repeats)
    record["plan_max_equality_residual"] = (
        float(np.max(np.abs(value.equality))) if value.equality.size else 0.0
    )
    record["plan_min_inequality"] = (
        float(np.min(value.inequality)) if value.inequality.size else None
    )
    record["n_inequalities"] = int(value.inequality.size)
    record["n_equalities"] = int(value.equality.size)
    if light:
        return record
    _timed(record, "evaluation_gradient", lambda: planning.evaluate(plan, True), repeats)
    record["breakdown"] = _profile(lambda: planning.evaluate(plan, True), 5)
    _BUILT[id(planning)] = built
    record["prototype"] = prototype(planning, plan, repeats)
    _BUILT.pop(id(planning), None)
    return record


def measure_setup(label: str, text: str, repeats: int) -> dict:
    """One-off costs: build, planning problem, plan_record (result-file statistics)."""
    from motionuq.nlp import assemble
    from motionuq.planning.record import plan_record
    from motionuq.planning.starts import initial_plan

    record = measure(label, text, repeats, light=True)
    from motionuq.spec import load_problem_text

    built = assemble.build(load_problem_text(text, f"<{label}>"))
    planning = assemble.planning_problem(built)
    plan = initial_plan(built)
    _timed(
        record,
        "evaluation_all_terms",
        lambda: planning.evaluate(plan, all_terms=True),
        repeats,
    )
    _timed(
        record,
        "plan_record",
        lambda: plan_record(built, plan, "simulated", "", problem=planning),
        repeats,
    )
    if built.gpc is not None:  # the power term's point set, built by the first call above
        psi, weights = planning._power_rule
        record["power_quadrature_points"] = len(weights)
        record["power_basis_bytes"] = int(psi.nbytes)
    return record


# ------------------------------------------------------------------------- fits


def slope(x: list[float], y: list[float]) -> float | None:
    """Least-squares slope of log y against log x (None with fewer than 2 points)."""
    pairs = [(a, b) for a, b in zip(x, y, strict=True) if a and b and a > 0 and b > 0]
    if len(pairs) < 2 or len({a for a, _ in pairs}) < 2:
        return None
    lx, ly = np.log([a for a, _ in pairs]), np.log([b for _, b in pairs])
    return float(np.polyfit(lx, ly, 1)[0])


def _fit(
    cases: list[dict],
    x_of: Callable[[dict], float],
    timing: str,
    expected: float,
    why: str,
    x_name: str,
) -> dict:
    def median(c: dict) -> float | None:  # breakdown entries (NAME_s) have no repeats
        value = _get(c, f"{timing}_median_s")
        return value if value is not None else _get(c, f"{timing}_s")

    cases = [c for c in cases if median(c) is not None]
    x = [x_of(c) for c in cases]
    medians = [median(c) for c in cases]
    minima = [_get(c, f"{timing}_min_s") or median(c) for c in cases]
    fit = {
        "timing": timing,
        "x": x_name,
        "x_values": x,
        "median_s": medians,
        "observed_slope_median": slope(x, medians),
        "observed_slope_min": slope(x, minima),
        "expected_slope": expected,
        "why_expected": why,
    }
    if len(x) >= 2 and x[0] and medians[0]:
        fit["observed_ratio_last_to_first"] = medians[-1] / medians[0]
        fit["expected_ratio_last_to_first"] = (x[-1] / x[0]) ** expected
    return fit


def _get(case: dict, dotted: str) -> Any:
    """case['a']['b'] for 'a.b' (breakdown and prototype entries), else case[key]."""
    node: Any = case
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def fits(record: dict) -> dict:
    links = record["links"]
    two_link = record["parameters"] + record["order_1d"] + record["order_2d"]
    two_link = sorted({c["label"]: c for c in two_link}.values(), key=lambda c: c["n_cp"])
    setup = record["setup"]

    def work(c: dict) -> float:  # kernel work per sample and stage, value + tangents
        return c["n_joints"] ** 2 * (1 + c["n_dir"])

    out = {
        "propagation_vs_links": _fit(
            links,
            lambda c: c["n_joints"],
            "propagation",
            2.0,
            "value right-hand side ~ n^2 per sample and stage (n^3/6 Cholesky minor)",
            "n",
        ),
        "gradient_vs_links": _fit(
            links,
            lambda c: c["n_joints"],
            "evaluation_gradient",
            3.0,
            "tangents ~ n^2 * n_dir per sample and stage, n_dir = 12 n",
            "n",
        ),
        "gradient_vs_links_work": _fit(
            links, work, "evaluation_gradient", 1.0, "linear in n^2 (1 + n_dir)", "n^2 (1 + n_dir)"
        ),
        "kernel_vs_links_work": _fit(
            links, work, "breakdown.kernel", 1.0, "linear in n^2 (1 + n_dir)", "n^2 (1 + n_dir)"
        ),
        "propagation_vs_n_cp": _fit(
            two_link,
            lambda c: c["n_cp"],
            "propagation",
            1.0,
            "one arm per collocation point",
            "n_cp",
        ),
        "gradient_vs_n_cp": _fit(
            two_link,
            lambda c: c["n_cp"],
            "evaluation_gradient",
            1.0,
            "one arm (and n_dir = 24 tangents) per collocation point",
            "n_cp",
        ),
        "kernel_vs_n_cp": _fit(
            two_link,
            lambda c: c["n_cp"],
            "breakdown.kernel",
            1.0,
            "one arm per collocation point",
            "n_cp",
        ),
        "post_processing_vs_n_cp": _fit(
            two_link,
            lambda c: c["n_cp"],
            "breakdown.post_processing",
            1.0,
            "kinematics and distances per sample and direction",
            "n_cp",
        ),
        "lscm_fit_vs_n_b_n_cp": _fit(
            two_link,
            lambda c: c["n_b"] * c["n_cp"],
            "breakdown.lscm_fit",
            1.0,
            "A# (n_b x n_cp) applied to every output and tangent",
            "n_b * n_cp",
        ),
        "statistics_library_vs_n_b_n_cp": _fit(
            two_link,
            lambda c: c["n_b"] * c["n_cp"],
            "prototype.statistics_library",
            1.0,
            "complex fit of every tangent: n_b n_cp n_dir per output",
            "n_b * n_cp",
        ),
        "statistics_adjoint_vs_n_cp": _fit(
            two_link,
            lambda c: c["n_cp"],
            "prototype.statistics_adjoint",
            1.0,
            "n_cp (n_b + n_dir) per output; n_dir dominates here",
            "n_cp",
        ),
        "build_vs_n_cp": _fit(
            setup,
            lambda c: c["n_cp"],
            "build",
            1.0,
            "node selection and QR: small polynomial in n_cp",
            "n_cp",
        ),
        "problem_setup_vs_power_points": _fit(
            setup,
            lambda c: c["power_quadrature_points"],
            "problem_setup",
            1.0,
            "tensor Gauss rule of (p_o + 4)^n_p points for the power term",
            "(p_o+4)^n_p",
        ),
        "plan_record_vs_n_cp": _fit(
            setup,
            lambda c: c["n_cp"],
            "plan_record",
            1.0,
            "one value-only evaluation + statistics: ~linear in n_cp",
            "n_cp",
        ),
        "plan_record_vs_power_points": _fit(
            setup,
            lambda c: c["power_quadrature_points"],
            "plan_record",
            1.0,
            "what it does grow with: the power quadrature",
            "(p_o+4)^n_p",
        ),
    }
    converged = [
        c
        for key in ("parameters", "order_1d", "order_2d")
        for c in record[key]
        if _get(c, "solve.status") == "converged"
    ]
    converged = sorted({c["label"]: c for c in converged}.values(), key=lambda c: c["n_cp"])
    if converged:
        out["uncertain_phase_vs_n_cp"] = _fit(
            [{**c, "u_s": c["solve"]["uncertain_seconds"]} for c in converged],
            lambda c: c["n_cp"], "u", 1.0,
            "uncertain phase (first run): iterations x ~n_cp each", "n_cp")  # fmt: skip
    links_solved = [c for c in record["links"] if _get(c, "solve.status") == "converged"]
    if links_solved:
        out["solve_vs_links"] = _fit(
            links_solved, lambda c: c["n_joints"], "solve.solve", 3.0,
            "cost per iteration ~ n^3; iteration counts vary by problem", "n")  # fmt: skip
    solved_1d = [c for c in record["order_1d"] if _get(c, "solve.status") in ("converged",)]
    if solved_1d:
        out["solve_vs_n_cp_order_1d"] = _fit(
            [
                {
                    **c,
                    "s_median_s": c["solve"]["solve_median_s"],
                    "s_min_s": c["solve"]["solve_min_s"],
                }
                for c in solved_1d
            ],
            lambda c: c["n_cp"],
            "s",
            1.0,
            "cost per iteration ~ n_cp (iteration counts vary by problem)",
            "n_cp",
        )
    return out


# ------------------------------------------------------------------------- figure


def figure(record: dict, path: Path) -> Path:
    """Log-log panels of the times against the varied quantities, expected slopes dashed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 9.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)

    def reference(ax: Any, x: list[float], y0: float, power: float, text: str) -> None:
        xs = np.array([min(x), max(x)], dtype=float)
        ax.plot(xs, y0 * (xs / xs[0]) ** power, "k--", lw=0.9, alpha=0.6)
        ax.annotate(text, (xs[1], y0 * (xs[1] / xs[0]) ** power), fontsize=8, alpha=0.7)

    # (a) links
    ax = axes[0, 0]
    links = record["links"]
    n = [c["n_joints"] for c in links]
    for timing, marker, name in (
        ("propagation", "o", "propagation (value)"),
        ("evaluation_value", "s", "evaluate, value"),
        ("evaluation_gradient", "^", "evaluate, value + gradient"),
    ):
        ax.plot(n, [c[f"{timing}_median_s"] for c in links], marker=marker, label=name)
    solved = [(c["n_joints"], c["solve"]) for c in links if c.get("solve")]
    for joints, s in solved:
        capped = s.get("status") != "converged"
        ax.plot(
            [joints],
            [s.get("solve_median_s", s.get("solve_s"))],
            "D",
            mfc="none" if capped else "tab:red",
            mec="tab:red",
        )
    ax.plot([], [], "D", color="tab:red", label="full solve (open: not converged / capped)")
    reference(ax, n, links[0]["propagation_median_s"], 2, "slope 2")
    reference(ax, n, links[0]["evaluation_gradient_median_s"], 3, "slope 3")
    ax.set_xscale("log")
    ax.set_xticks(n, [str(v) for v in n])
    ax.minorticks_off()
    ax.set_title("(a) number of links n (payload, order 5, n_cp = 18)")
    ax.set_xlabel("n links")

    # (b)-(c) 2-link arm against n_cp
    ax = axes[0, 1]
    sweeps = (
        ("parameters", "o", f"n_p = 1..4, order {PARAMETER_ORDER}"),
        ("order_1d", "s", "order 1..6, n_p = 1"),
        ("order_2d", "^", "order 1..6, n_p = 2"),
    )
    all_cp = []
    for key, marker, name in sweeps:
        cases = record[key]
        cp = [c["n_cp"] for c in cases]
        all_cp += cp
        for field, color, style, what in (
            ("evaluation_gradient_median_s", "tab:blue", "-", "gradient"),
            ("propagation_median_s", "tab:green", ":", "propagation"),
            ("breakdown.lscm_fit_s", "tab:purple", "-.", "LSCM fit in gradient"),
        ):
            ax.plot(cp, [_get(c, field) for c in cases], marker=marker, color=color, ls=style,
                    label=f"{what}, {name}")  # fmt: skip
    first = min(record["order_1d"], key=lambda c: c["n_cp"])
    reference(ax, all_cp, first["evaluation_gradient_median_s"], 1, "slope 1")
    reference(ax, all_cp, first["propagation_median_s"], 1, "slope 1")
    reference(ax, all_cp, _get(first, "breakdown.lscm_fit_s"), 2, "slope 2 (n_b ~ n_cp/3)")
    ax.set_title("(b, c) 2-link paper arm: collocation points n_cp")
    ax.set_xlabel("n_cp")

    # full solves against n_cp
    ax = axes[1, 0]
    if not any(c.get("solve") for key, _, _ in sweeps for c in record[key]):
        ax.text(0.5, 0.5, "no full solves in this run (--no-solve)", ha="center",
                transform=ax.transAxes)  # fmt: skip
        ax.plot([1, 100], [record["solve_cap_s"]] * 2, alpha=0)
    for key, marker, name in sweeps:
        for c in record[key]:
            s = c.get("solve")
            if not s:
                continue
            ok = s.get("status") == "converged"
            ax.plot(
                [c["n_cp"]],
                [s.get("solve_median_s", s.get("solve_s"))],
                marker,
                color="tab:red",
                mfc="tab:red" if ok else "none",
            )
            if s.get("uncertain_seconds"):
                ax.plot([c["n_cp"]], [s["uncertain_seconds"]], marker, color="tab:purple",
                        mfc="tab:purple" if ok else "none")  # fmt: skip
        ax.plot([], [], marker, color="tab:red", label=f"full solve, {name}")
        ax.plot([], [], marker, color="tab:purple", label=f"its uncertain phase, {name}")
    solved_cp = [c for c in record["order_1d"] if _get(c, "solve.uncertain_seconds")]
    if solved_cp:
        reference(
            ax,
            [c["n_cp"] for c in record["parameters"] + record["order_1d"] + record["order_2d"]],
            solved_cp[0]["solve"]["uncertain_seconds"],
            1,
            "slope 1",
        )
    ax.axhline(record["solve_cap_s"], color="0.5", lw=0.8)
    ax.set_title("full solve planner.plan, 2-link arm (deterministic warm start ~0.5 s)")
    ax.set_xlabel("n_cp")

    # set-up costs against the power quadrature size
    ax = axes[1, 1]
    setup = record["setup"]
    points = [c["power_quadrature_points"] for c in setup]
    for timing, marker, name in (
        ("problem_setup", "o", "assemble.planning_problem"),
        ("plan_record", "s", "plan_stats.plan_record"),
        ("evaluation_value", "^", "evaluate, value"),
        ("build", "v", "assemble.build (nodes + LSCM)"),
    ):
        ax.plot(points, [c[f"{timing}_median_s"] for c in setup], marker=marker, label=name)
    for c in setup:
        ax.annotate(
            f"n_p={c['n_p']}",
            (c["power_quadrature_points"], c["plan_record_median_s"]),
            fontsize=7,
            xytext=(3, 3),
            textcoords="offset points",
        )
    reference(
        ax, points, setup[-1]["problem_setup_median_s"] / points[-1] * points[0], 1, "slope 1"
    )
    ax.set_title(f"one-off costs, n_p = 1..6 at order {PARAMETER_ORDER}")
    ax.set_xlabel("power-term points: (p_o + 4)^n_p, capped at 4,096 (n_p = 5, 6)")
    for ax in axes.flat:
        if ax is not axes[0, 0]:
            ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylabel("seconds (median)")
        ax.grid(True, which="both", alpha=0.2)
        ax.legend(fontsize=7)
    fig.suptitle(
        f"motionuq cost growth ({record['timestamp']}, {record['cpu_count']} cores, "
        f"load {record['load_average_start'][0]:.1f})"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    fig.savefig(partial, format="png", dpi=110)
    partial.replace(path)
    return path


# ------------------------------------------------------------------------- run


def run(
    quick: bool = False,
    out_dir: Path | None = None,
    repeats: int | None = None,
    solves: bool = True,
    cap: float = SOLVE_CAP_S,
) -> dict:
    """Measure every sweep, write `out_dir/scaling.json` and `scaling.png`."""
    out_dir = Path(out_dir or common.OUT_DIR)
    n_repeats = repeats or (3 if quick else 7)
    record = common.machine()
    record.update(
        {
            "benchmark": NAME,
            "config": f"configs/paper/{CONFIG}.yaml",
            "plan": "starts.initial_plan(built) (inverse-dynamics torque of a quintic path)",
            "repeats": n_repeats,
            "solve_cap_s": cap,
            "solves": solves,
            "parameters_added_in_order": [p for p, _ in PARAMETERS],
        }
    )
    # Warm the compiled kernel (numba cache) before any timing.
    from motionuq.nlp import assemble
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    built = assemble.build(load_problem(common.config(CONFIG)))
    assemble.planning_problem(built).evaluate(initial_plan(built), True)

    cache: dict[str, dict] = {}

    def case(label: str, text: str, solve: bool) -> dict:
        if text not in cache:
            cache[text] = measure(label, text, n_repeats)
        result = dict(cache[text], label=label)
        if solve and solves and "solve" not in cache[text]:
            common.log(f"{NAME}: {label}: full solve (cap {cap:g} s)")
            cache[text]["solve"] = solve_case(text, label, cap, 1 if quick else 2)
        if "solve" in cache[text]:
            solved = result["solve"] = cache[text]["solve"]
            # The uncertain phase's cost per SLSQP iteration (first run) against one timed
            # gradient evaluation: above 1 is line-search evaluations plus SLSQP's own work.
            uncertain_iterations = solved.get("iterations_seen_by_phase", {}).get("uncertain")
            if solved.get("uncertain_seconds") and uncertain_iterations:
                per = solved["uncertain_seconds"] / uncertain_iterations
                solved["uncertain_seconds_per_iteration"] = per
                solved["uncertain_iteration_over_gradient_evaluation"] = (
                    per / result["evaluation_gradient_median_s"]
                )
        return result

    record["links"] = []
    record["link_torque_limits"] = {}
    for n in LINKS:
        text, limits = links_text(n)
        record["link_torque_limits"][str(n)] = limits
        record["links"].append(case(f"links-{n}", text, solve=n <= 2 or not quick))
    if solves and not quick:
        # The same 4-link arm upright and undamped (the paper's kind of pose): see
        # docs/scaling.md, the planner stops with an internal error there.
        text, _ = links_text(4, hanging=False)
        common.log(f"{NAME}: probe: upright undamped 4-link arm, full solve")
        record["probe_upright_links_4"] = solve_capped(text, "links-4-upright", cap)
    record["parameters"] = [
        case(f"n_p-{k}", paper_text(k, PARAMETER_ORDER, f"scaling-np{k}"), solve=not quick)
        for k in N_PARAMETERS
    ]
    record["order_1d"] = [
        case(f"order-{p}-1d", paper_text(1, p, f"scaling-p{p}-1d"), solve=not quick or p == 5)
        for p in ORDERS
    ]
    record["order_2d"] = [
        case(f"order-{p}-2d", paper_text(2, p, f"scaling-p{p}-2d"), solve=not quick) for p in ORDERS
    ]
    record["setup"] = [
        measure_setup(
            f"setup-n_p-{k}",
            paper_text(k, PARAMETER_ORDER, f"scaling-s{k}"),
            max(3, n_repeats // 2),
        )
        for k in (SETUP_PARAMETERS[:-1] if quick else SETUP_PARAMETERS)
    ]
    record["fits"] = fits(record)
    path = common.write(NAME, record, out_dir)
    record["figure"] = str(figure(record, out_dir / f"{NAME}.png"))
    common.write(NAME, record, out_dir)
    common.log(f"{NAME}: wrote {path} and {record['figure']}")
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = []
    for key, fit in record["fits"].items():
        observed = fit["observed_slope_median"]
        shown = "-" if observed is None else f"{observed:.2f}"
        out.append((key, f"slope {shown} (expected {fit['expected_slope']:g})", fit["x"]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.scaling",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quick", action="store_true", help="3 repeats, few solves")
    parser.add_argument("--repeats", type=int, default=None, help="timing repeats (7)")
    parser.add_argument("--no-solve", action="store_true", help="skip the full solves")
    parser.add_argument("--cap", type=float, default=SOLVE_CAP_S, help="solve cap [s] (60)")
    parser.add_argument("--out", type=Path, default=common.OUT_DIR, help="output folder")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    if load > 0.5 * (os.cpu_count() or 1):
        common.log(f"warning: load average {load:.2f}; timings will be noisy")
    record = run(args.quick, args.out, args.repeats, not args.no_solve, args.cap)
    for what, value, note in rows(record):
        print(f"{what:<34} {value:<28} {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
