"""`propagation`: one value-only uncertain propagation of the paper problem.

configs/paper/uncertain-effort.yaml: n_cp = 18 collocation samples of the payload mass,
a 101-point grid, the file's initial guess as the plan. Timed:

- `propagation`: `ForwardFormulation.outputs(P)` (one batched fixed-step integration of the 18
  arms, kinematics, distances) plus the LSCM statistics of every output (coefficients,
  mean, std of states, tip, wall and obstacle distances); target median <= 20 ms;
- `outputs`: `ForwardFormulation.outputs(P)` alone; `plan_record`: `plan_stats.plan_record`
  (everything a result file holds, LOO errors and the resolved YAML included);
- `naive_rk45`, `naive_dop853`: the straightforward way (`benchmarks.naive`): 18
  separate `solve_ivp` calls, RK45 at its default tolerances and DOP853 at rtol 1e-10,
  plus the same statistics; their ratios to `propagation`;
- `numba_compile`: the first call of the compiled kernel in a fresh process with an
  empty numba cache (compilation), and `numba_cache_load` the same with the cache on
  disk (what every later process pays once), each minus the warm call time.

Accuracy beside the speed: the largest joint-angle error [rad] over samples and grid of
ours and of the default-tolerance RK45 against the DOP853 rtol 1e-10 reference.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from benchmarks import common
from benchmarks.naive import DEFAULT, REFERENCE, NaivePropagation

NAME = "propagation"
TARGET_S = 0.020
CONFIG = "uncertain-effort"

# Run in a fresh interpreter: import, build, first (compiling) call, a warm call.
_FIRST_CALL = """
import json, os, sys, time
os.environ["OPENBLAS_NUM_THREADS"] = "1"
from motionuq.nlp import assemble
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem
built = assemble.build(load_problem(sys.argv[1]))
propagator = assemble.formulation(built)
plan = initial_plan(built)
start = time.perf_counter(); propagator.outputs(plan); first = time.perf_counter() - start
start = time.perf_counter(); propagator.outputs(plan); warm = time.perf_counter() - start
print(json.dumps({"first": first, "warm": warm}))
"""


def _first_call(cache_dir: str) -> dict[str, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, OPENBLAS_NUM_THREADS="1")
    done = subprocess.run(
        [sys.executable, "-c", _FIRST_CALL, str(common.config(CONFIG))],
        env=env, capture_output=True, text=True, check=True, cwd=common.ROOT,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def numba_first_call(repeats: int) -> dict:
    """One-time costs of the compiled kernel [s]: compilation into an empty cache, and
    loading from the disk cache, each in a fresh process, minus the warm call."""
    compile_s, load_s = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="motionuq-numba-") as cache:
            cold = _first_call(cache)
            compile_s.append(cold["first"] - cold["warm"])
            cached = _first_call(cache)
            load_s.append(cached["first"] - cached["warm"])
    return {**common.timings("numba_compile", compile_s),
            **common.timings("numba_cache_load", load_s)}  # fmt: skip


def statistics(fit, outputs) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Mean and std (LSCM, eq. 16) of states, tip, wall and obstacle distances."""
    stats = {}
    for name in ("states", "tip", "wall", "obstacles"):
        coefficients = fit.coefficients(getattr(outputs, name))
        stats[name] = (coefficients[0], np.sqrt(np.sum(coefficients[1:] ** 2, axis=0)))
    return stats


def _naive(propagation: NaivePropagation, plan: np.ndarray) -> tuple[np.ndarray, dict]:
    """One naive value-only propagation: per-sample states, then their statistics."""
    states = propagation.states(plan)
    return states, propagation.statistics(states)


def run(
    quick: bool = False,
    out_dir: Path | None = None,
    repeats: int | None = None,
    measure_compile: bool = True,
) -> dict:
    """Measure, write `out_dir/propagation.json`, return the record.

    repeats: timed calls per fast timing (default 50, quick 15); the slow ones (DOP853,
    numba compilation) get fewer. measure_compile=False skips the subprocesses (its keys
    are then null).
    """
    from motionuq.nlp import assemble
    from motionuq.planning.record import plan_record
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    fast = repeats or (15 if quick else 50)
    medium = repeats or (5 if quick else 15)
    slow = repeats or (1 if quick else 3)
    record = common.machine()
    built = assemble.build(load_problem(common.config(CONFIG)))
    propagator = assemble.formulation(built)
    problem = assemble.planning_problem(built)
    plan = initial_plan(built)
    fit = built.gpc.fit
    record.update(
        {
            "benchmark": NAME,
            "config": f"configs/paper/{CONFIG}.yaml",
            "plan": "the problem's initial guess (planning.starts.initial_plan)",
            "n_samples": propagator.n_samples,
            "n_grid": len(built.grid),
            "n_steps": propagator.integrator.n_steps,
            "integration_method": propagator.integrator.method,
            "naive_rk45_integration": DEFAULT.describe(),
            "naive_dop853_integration": REFERENCE.describe(),
        }
    )

    def ours():
        return statistics(fit, propagator.outputs(plan))

    common.log(f"{NAME}: ours")
    seconds, ours_stats = common.repeat(ours, fast, warmup=2)
    record.update(common.timings("propagation", seconds))
    seconds, outputs = common.repeat(lambda: propagator.outputs(plan), fast)
    record.update(common.timings("outputs", seconds))
    seconds, _ = common.repeat(
        lambda: plan_record(built, plan, "simulated", "", problem=problem), medium
    )
    record.update(common.timings("plan_record", seconds))

    common.log(f"{NAME}: naive solve_ivp per sample")
    rk45 = NaivePropagation(built, integration=DEFAULT)
    seconds, (rk45_states, _) = common.repeat(lambda: _naive(rk45, plan), medium, warmup=0)
    record.update(common.timings("naive_rk45", seconds))
    dop853 = NaivePropagation(built, integration=REFERENCE)
    seconds, (reference_states, reference_stats) = common.repeat(
        lambda: _naive(dop853, plan), slow, warmup=0
    )
    record.update(common.timings("naive_dop853", seconds))
    ours_median = record["propagation_median_s"]
    record["ratio_naive_rk45_to_ours"] = record["naive_rk45_median_s"] / ours_median
    record["ratio_naive_dop853_to_ours"] = record["naive_dop853_median_s"] / ours_median

    n = propagator.n_joints
    reference_q = reference_states[..., :n]
    record["max_q_error_ours_rad"] = float(np.max(np.abs(outputs.q - reference_q)))
    record["max_q_error_naive_rk45_rad"] = float(np.max(np.abs(rk45_states[..., :n] - reference_q)))
    record["max_tip_std_error_ours_m"] = float(
        np.max(np.abs(ours_stats["tip"][1] - reference_stats["tip"][1]))
    )

    if measure_compile:
        common.log(f"{NAME}: numba first call in fresh processes")
        record.update(numba_first_call(slow))
        record["numba_compile_measured"] = True
    else:
        for name in ("numba_compile", "numba_cache_load"):
            record.update({f"{name}_{k}": None for k in ("median_s", "min_s", "max_s", "repeats")})
        record["numba_compile_measured"] = False

    record["target_propagation_median_s"] = TARGET_S
    record["pass_propagation"] = bool(ours_median <= TARGET_S)
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    """Table rows: what, median (min-max), target / note."""
    ratio_rk45 = record["ratio_naive_rk45_to_ours"]
    ratio_dop = record["ratio_naive_dop853_to_ours"]
    out = [
        ("propagation (outputs + LSCM stats)", common.cell(record, "propagation"),
         common.verdict(record, "propagation")),
        ("  outputs only", common.cell(record, "outputs"), ""),
        ("  plan_record", common.cell(record, "plan_record"), ""),
        ("naive solve_ivp RK45 default x18", common.cell(record, "naive_rk45"),
         f"{ratio_rk45:.1f}x ours"),
        ("naive solve_ivp DOP853 1e-10 x18", common.cell(record, "naive_dop853"),
         f"{ratio_dop:.1f}x ours"),
    ]  # fmt: skip
    if record.get("numba_compile_measured"):
        out.append(("numba compile (first call, fresh)", common.cell(record, "numba_compile"), ""))
        out.append(("numba cache load (first call)", common.cell(record, "numba_cache_load"), ""))
    return out
