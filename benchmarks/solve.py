"""`solve`: the paper's full optimisations, as `motionuq solve` runs them (`planner.plan`).

- `deterministic`: configs/paper/deterministic.yaml, the NLP (4) with the planner's
  starts (and rescue starts when the first does not converge); target median <= 2 s;
- `uncertain_total`: configs/paper/uncertain-effort.yaml, the NLP (17) warm-started
  from the deterministic optimum, the deterministic solve included (the paper's Table
  6.2 "uOpt (total)"); target median <= 10 s; its phases are recorded as
  `uncertain_deterministic_phase` and `uncertain_phase`;
- `terminal_variance`: configs/paper/terminal-variance.yaml, the same with the terminal
  variance (20) as the objective (no target).

Ratios beside the paper's Table 6.2 (Matlab, 8 cores, PARFOR): uOpt / dOpt = 5071 / 1709
= 2.97 (uncertain part alone over the deterministic solve) and uOpt (total) / dOpt =
6780 / 1709 = 3.97. Solves are deterministic (same iterates every repeat); only the
timing varies, which the record checks (`*_same_result_every_repeat`).
"""

from __future__ import annotations

import time
from pathlib import Path

from benchmarks import common

NAME = "solve"
TARGETS_S = {"deterministic": 2.0, "uncertain_total": 10.0}
CASES = {
    "deterministic": "deterministic",
    "uncertain_total": "uncertain-effort",
    "terminal_variance": "terminal-variance",
}
PAPER_S = {"dOpt": 1709.0, "uOpt": 5071.0, "uOpt_total": 6780.0}


def _outcome_summary(outcome) -> dict:
    result = outcome.result
    evaluation = result.evaluation
    summary = {
        "status": result.status,
        "message": result.message,
        "iterations_final_run": result.iterations,
        "iterations_all_runs": outcome.timing.get("iterations"),
        "starts_tried": outcome.timing.get("starts_tried"),
        "propagations": outcome.timing.get("propagations"),
        "objective": evaluation.total if evaluation is not None else None,
        "objective_terms": dict(evaluation.terms) if evaluation is not None else {},
        "max_violation": result.max_violation,
    }
    if outcome.deterministic is not None and outcome.deterministic.evaluation is not None:
        summary["warm_start_status"] = outcome.deterministic.status
        summary["warm_start_objective"] = outcome.deterministic.evaluation.total
    return summary


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/solve.json`, return the record (3 repeats; quick: 1)."""
    from motionuq.nlp import assemble
    from motionuq.planning.planner import plan
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    n_repeats = repeats or (1 if quick else 3)
    record = common.machine()
    record["benchmark"] = NAME
    # Warm the compiled kernel so that no timed solve pays for loading it.
    warm = assemble.build(load_problem(common.config("uncertain-effort")))
    assemble.planning_problem(warm).evaluate(initial_plan(warm), with_gradient=True)
    for name, config in CASES.items():
        built = assemble.build(load_problem(common.config(config)))
        seconds, phases, summaries = [], {"deterministic_seconds": [], "uncertain_seconds": []}, []
        for k in range(n_repeats):
            common.log(f"{NAME}: {name} ({k + 1}/{n_repeats})")
            start = time.perf_counter()
            outcome = plan(built)
            seconds.append(time.perf_counter() - start)
            for phase in phases:
                if phase in outcome.timing:
                    phases[phase].append(outcome.timing[phase])
            summaries.append(_outcome_summary(outcome))
        record[f"{name}_config"] = f"configs/paper/{config}.yaml"
        record.update(common.timings(name, seconds))
        if name != "deterministic":
            record.update(
                common.timings(f"{name}_deterministic_phase", phases["deterministic_seconds"])
            )
            record.update(common.timings(f"{name}_uncertain_phase", phases["uncertain_seconds"]))
        last = summaries[-1]
        record.update({f"{name}_{key}": value for key, value in last.items()})
        record[f"{name}_same_result_every_repeat"] = all(
            s["objective"] == last["objective"] and s["status"] == last["status"] for s in summaries
        )
    for name, target in TARGETS_S.items():
        record[f"target_{name}_median_s"] = target
        record[f"pass_{name}"] = bool(record[f"{name}_median_s"] <= target)
    deterministic = record["deterministic_median_s"]
    record["ratio_uncertain_phase_to_deterministic"] = (
        record["uncertain_total_uncertain_phase_median_s"] / deterministic
    )
    record["ratio_uncertain_total_to_deterministic"] = (
        record["uncertain_total_median_s"] / deterministic
    )
    record["paper_seconds_parallel"] = PAPER_S
    record["paper_ratio_uncertain_to_deterministic"] = PAPER_S["uOpt"] / PAPER_S["dOpt"]
    record["paper_ratio_uncertain_total_to_deterministic"] = PAPER_S["uOpt_total"] / PAPER_S["dOpt"]
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = []
    for name in CASES:
        note = common.verdict(record, name)
        status = f"{record[f'{name}_status']}, J={record[f'{name}_objective']:.6g}"
        out.append((f"{name} solve", common.cell(record, name), f"{status}; {note}".strip("; ")))
    out.append(
        (
            "  uOpt/dOpt (uncertain part / det.)",
            f"{record['ratio_uncertain_phase_to_deterministic']:.2f}",
            f"paper {record['paper_ratio_uncertain_to_deterministic']:.2f}",
        )
    )
    out.append(
        (
            "  uOpt total / dOpt",
            f"{record['ratio_uncertain_total_to_deterministic']:.2f}",
            f"paper {record['paper_ratio_uncertain_total_to_deterministic']:.2f}",
        )
    )
    return out
