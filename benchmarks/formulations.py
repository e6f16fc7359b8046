"""`formulations`: the paper problem three ways, side by side in one run.

configs/paper/uncertain-effort.yaml solved (`planner.plan`, the deterministic warm start
included) as today's open-loop torque plan, in the inverse formulation (a joint path,
uncertain torques, nothing integrated) and as a joint path tracked by PD feedback at the
default gains (closed loop: every collocation arm integrated with its sensitivities).
The joint-path forms use 16 control points (see `motionuq.commands.reproduce`). Also one
uncertain value + exact gradient of each at its initial guess.

Targets (issue: formulations and controllers): inverse uncertain solve <= 0.3 s,
closed-loop uncertain solve <= 2 s (open loop, measured beside them), one closed-loop
uncertain value + gradient <= 40 ms.
"""

from __future__ import annotations

import time
from pathlib import Path

from benchmarks import common

NAME = "formulations"
CONFIG = "uncertain-effort"
PATH_POINTS = "controls.control_points=16"
FORMS = {
    "open_loop": (),
    "inverse": ("formulation=inverse", PATH_POINTS),
    "closed_loop": ("formulation=inverse", "controller.kind=pd", PATH_POINTS),
}
TARGETS_S = {"inverse_solve": 0.3, "closed_loop_solve": 2.0, "closed_loop_gradient": 0.040}


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/formulations.json`, return the record (solves 3 repeats,
    evaluations 20; quick: 1 and 5). The forms alternate within every repeat, so a load
    change on the machine hits all three alike."""
    from motionuq.nlp import assemble
    from motionuq.planning.planner import plan
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    n_solves = repeats or (1 if quick else 3)
    n_evaluations = 5 if quick else 20
    record = common.machine()
    record["benchmark"] = NAME
    record["config"] = f"configs/paper/{CONFIG}.yaml"
    built = {form: assemble.build(load_problem(common.config(CONFIG), overrides))
             for form, overrides in FORMS.items()}  # fmt: skip
    for form, overrides in FORMS.items():
        record[f"{form}_overrides"] = list(overrides)
        problem = assemble.planning_problem(built[form])
        start = initial_plan(built[form])
        seconds, evaluation = common.repeat(
            lambda problem=problem, start=start: problem.evaluate(start, True),
            n_evaluations, warmup=2,
        )  # fmt: skip
        record.update(common.timings(f"{form}_gradient", seconds))
        record[f"{form}_n_samples"] = problem.formulation.n_samples
        record[f"{form}_n_variables"] = problem.n_x
        record[f"{form}_n_inequalities"] = int(evaluation.inequality.size)
    solves: dict[str, list[float]] = {form: [] for form in FORMS}
    outcomes = {}
    for k in range(n_solves):
        for form in FORMS:
            common.log(f"{NAME}: {form} solve ({k + 1}/{n_solves})")
            begin = time.perf_counter()
            outcomes[form] = plan(built[form])
            solves[form].append(time.perf_counter() - begin)
    for form, seconds in solves.items():
        record.update(common.timings(f"{form}_solve", seconds))
        outcome = outcomes[form]
        result = outcome.result
        record[f"{form}_status"] = result.status
        record[f"{form}_effort"] = result.evaluation.terms["effort"] if result.evaluation else None
        record[f"{form}_iterations_all_runs"] = outcome.timing.get("iterations")
        record[f"{form}_deterministic_phase_s"] = outcome.timing.get("deterministic_seconds")
        record[f"{form}_uncertain_phase_s"] = outcome.timing.get("uncertain_seconds")
    for name, target in TARGETS_S.items():
        record[f"target_{name}_median_s"] = target
        record[f"pass_{name}"] = bool(record[f"{name}_median_s"] <= target)
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = []
    for form in FORMS:
        for what in ("solve", "gradient"):
            name = f"{form}_{what}"
            note = common.verdict(record, name)
            if what == "solve":
                note = f"{record[f'{form}_status']}, effort {record[f'{form}_effort']:.6g}; {note}"
            label = f"{form} {'solve' if what == 'solve' else 'value+gradient'}"
            out.append((label, common.cell(record, name), note.strip("; ")))
    return out
