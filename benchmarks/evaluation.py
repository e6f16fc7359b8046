"""`evaluation`: one evaluation of the NLP, what SLSQP asks for at every iterate.

`PlanningProblem.evaluate(P, with_gradient)` on configs/paper/uncertain-effort.yaml at
the file's initial guess: one propagation of the 18 collocation samples (with the
forward sensitivities along all n_ctrl * n_joints = 24 control-point directions when a
gradient is asked for), every objective term, every constraint and their exact
Jacobians. Timed: `uncertain_gradient` (target median <= 100 ms), `uncertain_value`,
and the deterministic problem (4) (the nominal arm alone) both ways.
"""

from __future__ import annotations

from pathlib import Path

from benchmarks import common

NAME = "evaluation"
TARGET_S = 0.100
CONFIG = "uncertain-effort"
PAPER_UNCERTAIN_S = 0.64
PAPER_DETERMINISTIC_S = 0.18


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/evaluation.json`, return the record."""
    from motionuq.nlp import assemble
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    n_repeats = repeats or (10 if quick else 30)
    record = common.machine()
    built = assemble.build(load_problem(common.config(CONFIG)))
    plan = initial_plan(built)
    uncertain = assemble.planning_problem(built)
    deterministic = assemble.planning_problem(built, deterministic=True)
    sample = uncertain.evaluate(plan, with_gradient=True)
    record.update(
        {
            "benchmark": NAME,
            "config": f"configs/paper/{CONFIG}.yaml",
            "plan": "the problem's initial guess (planning.starts.initial_plan)",
            "n_samples": uncertain.formulation.n_samples,
            "n_variables": int(plan.size),
            "n_inequalities": int(sample.inequality.size),
            "n_equalities": int(sample.equality.size),
        }
    )
    cases = {
        "uncertain_gradient": (uncertain, True),
        "uncertain_value": (uncertain, False),
        "deterministic_gradient": (deterministic, True),
        "deterministic_value": (deterministic, False),
    }
    for name, (problem, gradient) in cases.items():
        common.log(f"{NAME}: {name}")
        seconds, _ = common.repeat(
            lambda problem=problem, gradient=gradient: problem.evaluate(plan, gradient),
            n_repeats,
            warmup=2,
        )
        record.update(common.timings(name, seconds))
    record["target_uncertain_gradient_median_s"] = TARGET_S
    record["pass_uncertain_gradient"] = bool(record["uncertain_gradient_median_s"] <= TARGET_S)
    # The paper's Table 6.1 (Matlab, 8 cores, PARFOR on): seconds per function evaluation.
    record["paper_uncertain_evaluation_s"] = PAPER_UNCERTAIN_S
    record["paper_deterministic_evaluation_s"] = PAPER_DETERMINISTIC_S
    for name in cases:
        paper = PAPER_UNCERTAIN_S if name.startswith("uncertain") else PAPER_DETERMINISTIC_S
        record[f"ratio_paper_to_ours_{name}"] = paper / record[f"{name}_median_s"]
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    return [
        ("uncertain value + gradient", common.cell(record, "uncertain_gradient"),
         common.verdict(record, "uncertain_gradient")),
        ("uncertain value only", common.cell(record, "uncertain_value"),
         f"paper 0.64 s: {record['ratio_paper_to_ours_uncertain_value']:.0f}x ours"),
        ("deterministic value + gradient", common.cell(record, "deterministic_gradient"), ""),
        ("deterministic value only", common.cell(record, "deterministic_value"), ""),
    ]  # fmt: skip
