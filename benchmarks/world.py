"""`world`: what an uncertain environment costs against a deterministic problem.

configs/paper/uncertain-effort.yaml with the payload's uncertainty replaced by the
obstacle centre's height, normal (0.95 m, std 2 cm) at the same order 5 (n_cp = 18):
only the distances depend on it, so one arm is integrated (forward) and one torque set
computed (inverse) for all 18 samples (`motionuq.models.world`). Timed per formulation
(forward, inverse): `PlanningProblem.evaluate(P, with_gradient=True)` of the
deterministic problem, of the obstacle-only problem and of the paper's payload-only one,
and the ratios obstacle / deterministic (the issue's "little more than a deterministic
one") and payload / deterministic.
"""

from __future__ import annotations

from pathlib import Path

from benchmarks import common

NAME = "world"
CONFIG = "uncertain-effort"
OBSTACLE = (
    "uncertainty.parameters={environment.obstacles.0.center.1: "
    "{distribution: normal, mean: 0.95, std: 0.02}}"
)


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/world.json`, return the record."""
    from motionuq.nlp import assemble
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    n_repeats = repeats or (10 if quick else 30)
    record = common.machine()
    record.update({"benchmark": NAME, "config": f"configs/paper/{CONFIG}.yaml",
                   "obstacle_override": OBSTACLE})
    for form in ("forward", "inverse"):
        extra = ("formulation=inverse", "controls.control_points=16") if form == "inverse" else ()
        payload = assemble.build(load_problem(common.config(CONFIG), extra))
        obstacle = assemble.build(load_problem(common.config(CONFIG), (*extra, OBSTACLE)))
        plan = initial_plan(payload)
        cases = {
            f"{form}_deterministic": assemble.planning_problem(payload, deterministic=True),
            f"{form}_obstacle": assemble.planning_problem(obstacle),
            f"{form}_payload": assemble.planning_problem(payload),
        }
        for name, problem in cases.items():
            common.log(f"{NAME}: {name}")
            seconds, _ = common.repeat(
                lambda problem=problem, plan=plan: problem.evaluate(plan, True),
                n_repeats, warmup=2)
            record.update(common.timings(name, seconds))
        base = record[f"{form}_deterministic_median_s"]
        for kind in ("obstacle", "payload"):
            record[f"ratio_{form}_{kind}_to_deterministic"] = (
                record[f"{form}_{kind}_median_s"] / base)
        record[f"{form}_samples"] = cases[f"{form}_obstacle"].formulation.n_samples
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = []
    for form in ("forward", "inverse"):
        for kind in ("deterministic", "obstacle", "payload"):
            name = f"{form}_{kind}"
            note = "" if kind == "deterministic" else (
                f"{record[f'ratio_{form}_{kind}_to_deterministic']:.2f}x deterministic")
            out.append((f"{form}: {kind} value + gradient", common.cell(record, name), note))
    return out
