"""`port`: motionuq against the straightforward port, side by side on the same runs.

The port (`benchmarks.naive`): one `solve_ivp` per sample (RK45, rtol 1e-6, atol 1e-6),
a per-sample right-hand side evaluating the torque B-spline with scipy's BSpline, the
same objective and constraints
(effort on the grid; mean - k std of the obstacle and wall distances from the LSCM fit
over the 18 samples with motionuq's `built.gpc.fit.pseudo_inverse`; the mean terminal
state as equalities), handed to scipy SLSQP with its own finite-difference gradients
(no `jac`), default `ftol`, capped at `MAX_ITERATIONS` iterations and `TIME_LIMIT_S` of
wall time (the record says whether a cap was hit).

Runs, each from the same start for both:
- `deterministic`: configs/paper/deterministic.yaml from zero torque; ours is
  `motionuq.planning.slsqp.run_slsqp` on `assemble.planning_problem(built, deterministic=True)`;
- `uncertain`: configs/paper/uncertain-effort.yaml from the deterministic optimum of
  our deterministic solve (`planner.plan` on deterministic.yaml); ours is
  `motionuq.planning.slsqp.run_slsqp` on `assemble.planning_problem(built)`. Skipped for the port by
  `--quick` (it takes minutes).

The same port at solve_ivp's default tolerances (rtol 1e-3, atol 1e-6, as Matlab's
ode45) runs beside it as `port_default_tol_*`: it is faster per propagation, but its
trajectories are off by ~0.06 rad and its finite-difference gradients noisier; SLSQP
ends at plans that meet the constraints only in the port's own inaccurate dynamics. So
the headline speed-up is against the rtol 1e-6 port, which reaches our optimum.

Both final plans are re-evaluated by motionuq's own problem (accurate fixed-step
integration, exact constraints) so their objectives and violations compare on one
scale. Target: ours at least 10x faster than the port on each run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks import common
from benchmarks.naive import (
    DEFAULT,
    PORT,
    Integration,
    NaivePropagation,
    PortProblem,
    solve_port,
)
from motionuq.planning.slsqp import FEASIBILITY_TOLERANCE, max_violation

NAME = "port"
MAX_ITERATIONS = 100
TIME_LIMIT_S = 600.0
TARGET_SPEEDUP = 10.0
# Key prefix -> integration of the port variant; the first is the headline.
VARIANTS: dict[str, Integration] = {"port": PORT, "port_default_tol": DEFAULT}


def _judge(problem, control_points: np.ndarray) -> dict:
    """A plan as motionuq sees it: objective and largest violation (<= 0 feasible)."""
    evaluation = problem.evaluate(control_points)
    return {"objective": evaluation.total, "max_violation": max_violation(evaluation)}


def _ours(name: str, problem, x0, low, high, solver, repeats: int) -> tuple[dict, object]:
    from motionuq.planning.slsqp import run_slsqp

    def once():
        return run_slsqp(problem, x0, low, high, solver.max_iterations, solver.tolerance)

    common.log(f"{NAME}: ours {name} x{repeats}")
    seconds, result = common.repeat(once, repeats, warmup=0)
    record = common.timings(f"ours_{name}", seconds)
    record.update(
        {
            f"ours_{name}_status": result.status,
            f"ours_{name}_iterations": result.iterations,
            f"ours_{name}_propagations": result.propagations,
            f"ours_{name}_objective": result.evaluation.total if result.evaluation else None,
            f"ours_{name}_max_violation": result.max_violation,
        }
    )
    return record, result


def _port(
    variant: str, name: str, built, deterministic: bool, judge, x0, low, high, repeats: int
) -> dict:
    """Time one port variant on one run; keys `{variant}_{name}_*`."""
    spec = built.problem
    propagation = NaivePropagation(built, deterministic, VARIANTS[variant])
    prefix = f"{variant}_{name}"
    seconds, outcome = [], None
    for k in range(repeats):
        common.log(f"{NAME}: {variant} {name} ({k + 1}/{repeats})")
        problem = PortProblem(
            propagation,
            spec.constraints.sigma_factor,
            np.array(spec.task.qf, dtype=float),
            np.array(spec.task.qdf, dtype=float),
        )
        outcome = solve_port(problem, x0, low, high, MAX_ITERATIONS, TIME_LIMIT_S)
        seconds.append(outcome["seconds"])
    record = common.timings(prefix, seconds)
    record[f"{prefix}_integration"] = VARIANTS[variant].describe()
    for key in ("status", "slsqp_status", "message", "iterations", "function_evaluations",
                "propagations", "hit_iteration_cap", "hit_time_cap",
                "own_max_violation"):  # fmt: skip
        record[f"{prefix}_{key}"] = outcome[key]
    judged = judge(outcome["control_points"])
    record[f"{prefix}_objective"] = judged["objective"]
    record[f"{prefix}_max_violation"] = judged["max_violation"]
    record[f"{prefix}_feasible"] = bool(judged["max_violation"] <= FEASIBILITY_TOLERANCE)
    record[f"{prefix}_seconds_per_propagation"] = float(np.median(seconds)) / max(
        outcome["propagations"], 1
    )
    return record


def _compare(record: dict, variant: str, name: str) -> None:
    """Speed-up of ours over a port variant on one run, and whether it meets the target.

    A port that hit a cap would have needed longer: the speed-up is then a lower bound.
    """
    suffix = "" if variant == "port" else variant.removeprefix("port")
    speedup = record[f"{variant}_{name}_median_s"] / record[f"ours_{name}_median_s"]
    capped = (
        record[f"{variant}_{name}_hit_iteration_cap"] or record[f"{variant}_{name}_hit_time_cap"]
    )
    record[f"speedup{suffix}_{name}"] = speedup
    record[f"speedup{suffix}_{name}_is_lower_bound"] = bool(capped)
    record[f"pass_speedup{suffix}_{name}"] = bool(speedup >= TARGET_SPEEDUP)


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/port.json`, return the record.

    Ours and the deterministic ports run 3 times (quick: 1); each uncertain port runs
    once (capped at MAX_ITERATIONS and TIME_LIMIT_S; skipped by quick).
    """
    from motionuq.nlp import assemble
    from motionuq.planning.planner import plan
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    n_repeats = repeats or (1 if quick else 3)
    record = common.machine()
    record.update(
        {
            "benchmark": NAME,
            "port_integration": PORT.describe(),
            "port_default_tol_integration": DEFAULT.describe(),
            "port_gradients": "scipy SLSQP finite differences (2-point, no jac)",
            "port_max_iterations": MAX_ITERATIONS,
            "port_time_limit_s": TIME_LIMIT_S,
            "port_ftol": "scipy default (1e-6)",
            "target_speedup": TARGET_SPEEDUP,
        }
    )
    # Warm the compiled kernel so that no timed solve pays for loading it.
    warm = assemble.build(load_problem(common.config("uncertain-effort")))
    assemble.planning_problem(warm).evaluate(initial_plan(warm), with_gradient=True)

    # Deterministic, from zero torque.
    built = assemble.build(load_problem(common.config("deterministic")))
    low, high = assemble.torque_bounds(built.problem)
    zero = np.zeros((built.spline.n_ctrl, built.model.n_joints))
    problem = assemble.planning_problem(built, deterministic=True)
    record["deterministic_config"] = "configs/paper/deterministic.yaml"
    record["deterministic_start"] = "zero torque"
    ours, _ = _ours("deterministic", problem, zero, low, high, built.problem.solver, n_repeats)
    record.update(ours)
    for variant in VARIANTS:
        record.update(
            _port(variant, "deterministic", built, True, lambda p, q=problem: _judge(q, p),
                  zero, low, high, n_repeats)
        )  # fmt: skip
        _compare(record, variant, "deterministic")

    # Uncertain, from the deterministic optimum of our deterministic solve.
    common.log(f"{NAME}: warm start (planner.plan on deterministic.yaml)")
    warm_start = plan(built).result.control_points
    built = assemble.build(load_problem(common.config("uncertain-effort")))
    problem = assemble.planning_problem(built)
    record["uncertain_config"] = "configs/paper/uncertain-effort.yaml"
    record["uncertain_start"] = "deterministic optimum of planner.plan(deterministic.yaml)"
    ours, _ = _ours("uncertain", problem, warm_start, low, high, built.problem.solver, n_repeats)
    record.update(ours)
    record["port_uncertain_skipped"] = bool(quick)
    if not quick:
        for variant in VARIANTS:
            record.update(
                _port(variant, "uncertain", built, False, lambda p, q=problem: _judge(q, p),
                      warm_start, low, high, 1)
            )  # fmt: skip
            _compare(record, variant, "uncertain")
    common.write(NAME, record, out_dir)
    return record


def _port_note(record: dict, prefix: str) -> str:
    caps = [c for c in ("iteration", "time") if record[f"{prefix}_hit_{c}_cap"]]
    return (
        f"{record[f'{prefix}_status']}, J={record[f'{prefix}_objective']:.6g}, "
        f"viol={record[f'{prefix}_max_violation']:.2g}"
        + (f", hit {'+'.join(caps)} cap" if caps else "")
    )


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = []
    for name in ("deterministic", "uncertain"):
        ours = (
            f"{record[f'ours_{name}_status']}, J={record[f'ours_{name}_objective']:.6g}, "
            f"viol={record[f'ours_{name}_max_violation']:.2g}"
        )
        out.append((f"ours {name}", common.cell(record, f"ours_{name}"), ours))
        for variant in VARIANTS:
            prefix = f"{variant}_{name}"
            label = f"{variant} {name} ({VARIANTS[variant].describe()})"
            if f"{prefix}_status" not in record:
                out.append((label, "skipped (--quick)", ""))
                continue
            out.append((label, common.cell(record, prefix), _port_note(record, prefix)))
            suffix = "" if variant == "port" else variant.removeprefix("port")
            speedup = record[f"speedup{suffix}_{name}"]
            bound = ">= " if record[f"speedup{suffix}_{name}_is_lower_bound"] else ""
            verdict = "pass" if record[f"pass_speedup{suffix}_{name}"] else "FAIL"
            out.append(
                ("  speed-up of ours", f"{bound}{speedup:.1f}x",
                 f"target >= {TARGET_SPEEDUP:g}x: {verdict}")
            )  # fmt: skip
    return out
