"""`certify`: certification of the paper chance design, compiled reference beside scipy.

configs/paper/uncertain-effort.yaml with `constraints.mode=chance`, probability 0.99 (as
`make reproduce-paper` designs it), solved once (`planner.plan`, not timed here), then
certified on 10,000 random systems plus the 400-point support grid (10,400, the count
`planner.chance_samples` gives) by both reference integrators (`numerics.reference`:
`compiled`, the per-system DOP853 kernel; `scipy`, one stacked `solve_ivp` a chunk), on
one worker and on two (loky), alternating within every repeat so a load change hits both
alike. Every timing carries the load average just before it (`*_load`): the machine is
shared. Also `identical_shares`: whether both engines count the same systems as
breaking a constraint (every share of the result), and the CPU time per system of the
compiled kernel alone (`kernel_cpu_per_system_s`, 250 systems).

Target (issue 20): certify of the chance design <= 1 s on 2 cores.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

from benchmarks import common

NAME = "certify"
CONFIG = "uncertain-effort"
CHANCE_OVERRIDES = ("constraints.mode=chance", "constraints.probability=0.99")
TARGET_S = 1.0
ENGINES = ("compiled", "scipy")
SHARES = ("share_violating", "share_violating_random", "share_violating_beyond_tolerance",
          "share_geometric_violating", "share_torque_exceeding")  # fmt: skip


def _with_reference(built, engine: str):
    numerics = dataclasses.replace(built.problem.numerics, reference=engine)
    return dataclasses.replace(built, problem=dataclasses.replace(built.problem, numerics=numerics))


def run(quick: bool = False, out_dir: Path | None = None) -> dict:
    """Measure, write `out_dir/certify.json`, return the record (2 repeats; quick: 1)."""
    import numpy as np

    from motionuq.checks import replay
    from motionuq.checks.certify import _compiled_check, _numpy_check, certify
    from motionuq.checks.montecarlo import sample_parameters
    from motionuq.models.world import environment_of
    from motionuq.nlp import assemble
    from motionuq.parallel import Runner
    from motionuq.planning.planner import chance_samples, plan
    from motionuq.spec import load_problem

    repeats = 1 if quick else 2
    record = common.machine()
    record["benchmark"] = NAME
    record["config"] = f"configs/paper/{CONFIG}.yaml"
    record["overrides"] = list(CHANCE_OVERRIDES)
    built = assemble.build(load_problem(common.config(CONFIG), CHANCE_OVERRIDES))
    common.log(f"{NAME}: solving the chance design (not timed)")
    outcome = plan(built)
    control_points = outcome.result.control_points
    record["plan_status"] = outcome.result.status
    n_random = chance_samples(0.99)
    record["random_systems"] = n_random
    results = {}
    for workers in (1, 2):
        runner = Runner(workers)
        for engine in ENGINES:  # warm (compile or cache load, worker start)
            certify(_with_reference(built, engine), control_points, 20, seed=2, runner=runner)
        seconds: dict[str, list[float]] = {engine: [] for engine in ENGINES}
        cpu_seconds: dict[str, list[float]] = {engine: [] for engine in ENGINES}
        loads: dict[str, list[float]] = {engine: [] for engine in ENGINES}
        for k in range(repeats):
            for engine in ENGINES:
                common.log(f"{NAME}: {engine}, {workers} worker(s) ({k + 1}/{repeats})")
                loads[engine].append(os.getloadavg()[0])
                begin, begin_cpu = time.perf_counter(), time.process_time()
                results[engine] = certify(_with_reference(built, engine), control_points,
                                          n_random, seed=2, runner=runner)  # fmt: skip
                seconds[engine].append(time.perf_counter() - begin)
                cpu_seconds[engine].append(time.process_time() - begin_cpu)
        for engine in ENGINES:
            name = f"{engine}_workers{workers}"
            record.update(common.timings(name, seconds[engine]))
            record[f"{name}_load"] = loads[engine]
            if workers == 1:  # in this process: its CPU time is the run's
                record.update(common.timings(f"{engine}_cpu", cpu_seconds[engine]))
        record[f"speedup_workers{workers}"] = (
            record[f"scipy_workers{workers}_median_s"]
            / record[f"compiled_workers{workers}_median_s"])  # fmt: skip
    record["systems"] = results["compiled"].systems
    record["identical_shares"] = all(
        getattr(results["compiled"], share) == getattr(results["scipy"], share)
        for share in SHARES
    )  # exact: shares are counts over the same systems
    for engine in ENGINES:
        for share in SHARES:
            record[f"{engine}_{share}"] = getattr(results[engine], share)
    # The kernel alone: CPU time per system on one chunk.
    theta = sample_parameters(built, 250, np.random.default_rng(0))
    systems = built.model.systems(theta)
    fine = np.linspace(0.0, built.duration, 10 * (len(built.grid) - 1) + 1)
    law = replay.open_loop_law(built.spline.spline(control_points))
    cpu = []
    for _ in range(3):
        begin = time.process_time()
        _, steps = systems.reference_run(law, fine, 1e-10, 1e-12)
        cpu.append(time.process_time() - begin)
    record["kernel_cpu_per_system_s"] = min(cpu) / len(theta)
    record["kernel_mean_steps"] = float(np.mean(steps))
    # certify's check of the chunk beside the kernel: the compiled geometry check (as
    # certify runs it) and the numpy placing and clearances it replaced, the same bits.
    env = environment_of(built.model, built.environment, theta)
    true = replay.true_states(built, control_points, theta, fine)
    checks = {"compiled": lambda: _compiled_check(built, true, env),
              "numpy": lambda: _numpy_check(built, true, env)}  # fmt: skip
    found = {}
    for way, check in checks.items():
        cpu = []
        for _ in range(3):
            begin = time.process_time()
            found[way] = check()
            cpu.append(time.process_time() - begin)
        record[f"check_{way}_cpu_per_system_s"] = min(cpu) / len(theta)
    record["check_identical"] = all(
        a.tobytes() == np.ascontiguousarray(b).tobytes()
        for a, b in zip(found["compiled"], found["numpy"], strict=True)
    )  # exact: the same operations in the same order (check_kernel)
    record["target_compiled_workers2_median_s"] = TARGET_S
    record["pass_compiled_workers2"] = bool(record["compiled_workers2_median_s"] <= TARGET_S)
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = []
    for workers in (1, 2):
        for engine in ENGINES:
            name = f"{engine}_workers{workers}"
            load = ", ".join(f"{v:.1f}" for v in record[f"{name}_load"])
            note = f"load {load}; {common.verdict(record, name)}".strip("; ")
            out.append((f"certify {record['systems']} systems, {engine}, {workers} worker(s)",
                        common.cell(record, name), note))  # fmt: skip
        out.append((f"speed-up compiled / scipy, {workers} worker(s)",
                    f"{record[f'speedup_workers{workers}']:.1f}x", ""))  # fmt: skip
    out.append(("identical shares (compiled, scipy)", str(record["identical_shares"]), ""))
    for engine in ENGINES:
        out.append((f"certify CPU time, {engine}, 1 worker", common.cell(record, f"{engine}_cpu"),
                     "process_time"))  # fmt: skip
    out.append(("kernel CPU per system", f"{record['kernel_cpu_per_system_s'] * 1e6:.0f} us",
                f"{record['kernel_mean_steps']:.0f} steps a system"))  # fmt: skip
    for way in ("compiled", "numpy"):
        out.append((f"geometry check CPU per system, {way}",
                    f"{record[f'check_{way}_cpu_per_system_s'] * 1e6:.0f} us",
                    f"identical: {record['check_identical']}"))  # fmt: skip
    return out
