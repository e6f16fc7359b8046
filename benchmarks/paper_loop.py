"""`python -m benchmarks.paper_loop`: the paper's closed loop (reproduce's
`paper-closed-loop`: configs/paper/uncertain-effort.yaml, PD kp 100 / kd 20, 16 path
control points) planned with the explicit loop (the default: numerics.method at its
stable step) and the implicit one (its step by the step rule, `motionuq.nlp.steprule`),
alternating, REPEATS each, in one run: wall and CPU seconds of `planner.plan`, the steps,
the effort (and printed to 2 decimals, as results/reference/summary.md does), and each
loop's largest angle and rate errors against DOP853 at rtol 1e-10 on its own solution.
Issue 20's target: the default (explicit) loop's solve <= 0.7 s (`benchmarks.targets`).
Quick: one repeat."""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

import benchmarks  # noqa: F401  (sets OPENBLAS_NUM_THREADS before numpy is imported)
from benchmarks import common
from benchmarks.urdf import _accuracy

NAME = "paper_loop"
ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
REPEATS = 2


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/paper_loop.json`, return the record (REPEATS solves of each
    loop; quick: 1)."""
    from motionuq.commands.reproduce import CLOSED_LOOP, FORMS
    from motionuq.nlp import assemble
    from motionuq.planning.planner import plan
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    repeats = repeats or (1 if quick else REPEATS)

    record = common.machine()
    record["benchmark"] = NAME
    builts = {
        kind: assemble.build(load_problem(PAPER, (
            *FORMS[CLOSED_LOOP], f"numerics.closed_loop_integrator={kind}")))
        for kind in ("explicit", "implicit")
    }  # fmt: skip
    # Compile the kernels (or load them from numba's cache) before any timed solve: the
    # explicit loop's and the implicit one's are different functions.
    for built in builts.values():
        assemble.planning_problem(built).evaluate(initial_plan(built), with_gradient=True)
    outcomes: dict[str, list] = {kind: [] for kind in builts}
    wall: dict[str, list[float]] = {kind: [] for kind in builts}
    cpu: dict[str, list[float]] = {kind: [] for kind in builts}
    for k in range(repeats):
        for kind, built in builts.items():
            common.log(f"{NAME}: {kind} ({k + 1}/{repeats})")
            w, c = time.perf_counter(), time.process_time()
            outcomes[kind].append(plan(built))
            wall[kind].append(time.perf_counter() - w)
            cpu[kind].append(time.process_time() - c)
    record["load_after_solves"] = list(os.getloadavg())
    for kind, built in builts.items():
        outcome = outcomes[kind][-1]
        solved = dataclasses.replace(built, implicit_step=outcome.implicit_step)
        integrator = assemble.formulation(solved).integrator
        effort = float(outcome.result.evaluation.total)
        accuracy = _accuracy(solved, outcome.result.control_points)
        accuracy.pop("reference")
        record.update(common.timings(f"{kind}_solve", wall[kind]))
        record.update(common.timings(f"{kind}_solve_cpu", cpu[kind]))
        record.update({
            f"{kind}_status": outcome.result.status,
            f"{kind}_effort": effort,
            f"{kind}_effort_2_decimals": f"{effort:.2f}",
            f"{kind}_method": integrator.method,
            f"{kind}_steps": integrator.n_steps,
            f"{kind}_stages": integrator.n_steps * integrator.tableau.n_stages,
            f"{kind}_step_rule_s": outcome.timing.get("step_rule_seconds"),
            f"{kind}_iterations": outcome.timing.get("iterations"),
            f"{kind}_same_plan_every_repeat": all(np.array_equal(
                o.result.control_points, outcome.result.control_points)
                for o in outcomes[kind]),
            **{f"{kind}_{key}": value for key, value in accuracy.items()},
        })  # fmt: skip
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    return [
        (f"paper closed loop, {kind} solve", common.cell(record, f"{kind}_solve"),
         f"{record[f'{kind}_status']}, effort {record[f'{kind}_effort_2_decimals']}, "
         f"{record[f'{kind}_steps']} steps ({record[f'{kind}_method']})")
        for kind in ("explicit", "implicit")
    ]  # fmt: skip


if __name__ == "__main__":
    found = run()
    for key in sorted(found):
        if key.startswith(("explicit", "implicit", "load")):
            print(f"{key}: {found[key]}", file=sys.stdout)
