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

Also the Panda closed-loop certify (`_panda`): configs/robots/panda-table.yaml with its
closed loop's PD gains, the path its initial plan; one chunk of 250 payload masses (quick:
50) integrated on the check grid by both engines (compiled: the per-system DOP853 on the
compiled ABA; scipy: the stacked DOP853 on Pinocchio's ABA), CPU time per system; then
(not quick) the whole 2,400-system certify by the compiled engine on two workers.

Targets (issue 20): certify of the chance design <= 1 s on 2 cores; the Panda closed-loop
certify (2,400 systems) <= 5 s.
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
PANDA_CONFIG = "configs/robots/panda-table.yaml"
PANDA_CONTROLLER = ("controller={kind: pd, kp: [600, 600, 600, 600, 250, 150, 50], "
                    "kd: [50, 50, 50, 20, 20, 20, 10]}")  # the file's closed loop
PANDA_SYSTEMS = 250  # one certify chunk
PANDA_QUICK = 50
PANDA_CERTIFY = 2400  # 2,000 random systems + the 400-point support grid
PANDA_TARGET_S = 5.0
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
    record.update(_panda(quick))
    record["target_compiled_workers2_median_s"] = TARGET_S
    record["pass_compiled_workers2"] = bool(record["compiled_workers2_median_s"] <= TARGET_S)
    common.write(NAME, record, out_dir)
    return record


def _panda(quick: bool) -> dict:
    """The Panda closed-loop certify: its reference integration of one chunk of
    PANDA_SYSTEMS (quick: PANDA_QUICK) payload masses by both engines, alternating (CPU
    time per system, the compiled kernel's steps a system, the largest state difference
    between them), then (not quick) a whole certify of PANDA_CERTIFY systems of the
    initial plan by the compiled reference on two workers, timed, beside the projection
    scipy's per-system time gives (per system x 2,400 / 2)."""
    import numpy as np

    from motionuq.checks import replay
    from motionuq.checks.certify import certify
    from motionuq.nlp import assemble
    from motionuq.parallel import Runner
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    built = assemble.build(load_problem(common.ROOT / PANDA_CONFIG, (PANDA_CONTROLLER,)))
    plan = initial_plan(built)
    law = replay.tracking_law(built, plan)
    count = PANDA_QUICK if quick else PANDA_SYSTEMS
    systems = built.model.systems(np.linspace(0.5, 2.5, count)[:, None])
    fine = np.linspace(0.0, built.duration, 10 * (len(built.grid) - 1) + 1)
    systems.reference_run(law.tabulated(), fine[:3], 1e-10, 1e-12)  # compile or cache load
    states, cpu = {}, {}
    for engine in ENGINES:
        common.log(f"{NAME}: Panda chunk of {count}, {engine}")
        begin = time.process_time()
        states[engine] = replay.closed_loop_states(_with_reference(built, engine), systems,
                                                   law, fine)  # fmt: skip
        cpu[engine] = (time.process_time() - begin) / count
    _, steps = systems.reference_run(law.tabulated(), fine, 1e-10, 1e-12)
    record = {
        "panda_config": PANDA_CONFIG, "panda_controller": PANDA_CONTROLLER,
        "panda_systems": count, "panda_load": os.getloadavg()[0],
        "panda_mean_steps": float(np.mean(steps)),
        "panda_max_state_difference": float(np.max(np.abs(states["compiled"]
                                                          - states["scipy"]))),
        **{f"panda_{engine}_cpu_per_system_s": cpu[engine] for engine in ENGINES},
        "panda_scipy_certify_2400_projected_s": cpu["scipy"] * PANDA_CERTIFY / 2,
        "target_panda_certify_s": PANDA_TARGET_S,
    }  # fmt: skip
    if not quick:
        common.log(f"{NAME}: Panda certify of {PANDA_CERTIFY} systems, compiled, 2 workers")
        runner = Runner(2)
        certify(built, plan, 20, seed=2, runner=runner)  # warm the workers
        record["panda_certify_load"] = os.getloadavg()[0]
        begin = time.perf_counter()
        result = certify(built, plan, PANDA_CERTIFY - 400, seed=2, runner=runner)
        record["panda_certify_s"] = time.perf_counter() - begin
        record["panda_certify_systems"] = result.systems
    seconds = record.get("panda_certify_s", cpu["compiled"] * PANDA_CERTIFY / 2)
    record["panda_certify_measured"] = not quick
    record["pass_panda_certify"] = bool(seconds <= PANDA_TARGET_S)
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
    for engine in ENGINES:
        out.append((f"Panda closed-loop reference, {engine}, CPU per system "
                    f"({record['panda_systems']})",
                    f"{record[f'panda_{engine}_cpu_per_system_s'] * 1e3:.0f} ms",
                    f"{record['panda_mean_steps']:.0f} steps a system (compiled); load "
                    f"{record['panda_load']:.1f}"))  # fmt: skip
    out.append(("Panda reference: compiled vs scipy, largest state difference",
                f"{record['panda_max_state_difference']:.1e}", "rad, rad/s"))
    if record["panda_certify_measured"]:
        out.append((f"Panda closed-loop certify {record['panda_certify_systems']} systems, "
                    "compiled, 2 workers", f"{record['panda_certify_s']:.1f} s",
                    f"load {record['panda_certify_load']:.1f}; target <= "
                    f"{record['target_panda_certify_s']:.0f} s: "
                    + ("pass" if record["pass_panda_certify"] else "FAIL")))  # fmt: skip
    out.append(("Panda closed-loop certify 2,400 systems, scipy, 2 cores (projected)",
                f"{record['panda_scipy_certify_2400_projected_s']:.0f} s",
                "per system x 2,400 / 2"))  # fmt: skip
    for way in ("compiled", "numpy"):
        out.append((f"geometry check CPU per system, {way}",
                    f"{record[f'check_{way}_cpu_per_system_s'] * 1e6:.0f} us",
                    f"identical: {record['check_identical']}"))  # fmt: skip
    return out
