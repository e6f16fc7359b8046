"""`urdf`: the Panda (Pinocchio) closed-loop and inverse plans, and the straightforward port.

The problem (`PROBLEM`, defined here): tests/data/urdf-problems/panda.yaml's Franka Panda
carrying a payload whose mass is uniform on [0.5, 2.5] kg, order 4 (n_cp = 15 collocation
robots), SPEC's table / ball / box environment, 2 s, the URDF's joint position and
velocity limits and effort limits as the problem gives them, 10 control points per joint
(n_x = 42 interior path control points). Closed loop: PD tracking with the gains below,
integrated by RK4 with steps of at most `CLOSED_LOOP_STEP` (see the README: the fixed
step must keep the closed loop's fastest mode stable along the plans the solve visits,
~1100 1/s on the deterministic optimum against ~450 1/s at the end poses).

Measured side by side in one run:
- `closed_loop_gradient`: one uncertain value + exact gradient, `PlanningProblem.evaluate`
  at the initial plan (the 15 robots integrated with forward sensitivities), on one core;
  `closed_loop_gradient_2_cores`: the same with the robots' motion split over two
  processes (`solve --workers 2`, `motionuq.models.split`; alternating with the first);
- `closed_loop_solve`: `planner.plan` (the deterministic warm start included), one core;
  `closed_loop_solve_2_cores`: the same with `Runner(2)` (as `solve --workers 2`);
- `inverse_solve`: the same problem in the inverse formulation, `planner.plan`;
- the port (`benchmarks.urdf_port`: one `solve_ivp` per robot over `pin.aba` with the PD
  law, SLSQP with finite differences, the same NLP): `port_propagation` (one value-only
  uncertain propagation at the initial plan) and `port_gradient` (its finite-difference
  gradient at the initial plan, n_x + 1 propagations: measured in full mode, the
  propagation times n_x + 1 in quick mode, `port_gradient_is_estimate`). The ratios:
  `speedup_gradient` = port gradient / our value + gradient, and `speedup_solve_lower_bound`
  = (our solve's uncertain-phase iterations x the port's seconds per SLSQP iteration, one
  gradient and one line-search propagation) / our uncertain phase: a lower bound on the
  port's solve (it assumes the port needs no more iterations than ours). The port's SLSQP
  (`benchmarks.urdf_port.solve_port`) is never run here: one iteration is ~2 gradients
  (SLSQP evaluates the gradient at the start and at the first iterate), minutes each.
Also recorded: the fixed-step integration's largest joint-angle error against the
adaptive reference (DOP853, rtol 1e-10) on the closed-loop solution, and the port's; and
beside every wall time of ours the CPU time of this process (`*_cpu_*`, `time.process_time`),
which a busy machine inflates far less (the targets are judged on the wall medians).

The same closed loop integrated by the linearly implicit W-method (`IMPLICIT`:
`numerics.closed_loop_integrator: implicit`, its step set by accuracy: the step rule of
`motionuq.nlp.steprule`, along the start for the value + gradient, along the deterministic
optimum in a solve), measured in the same run beside RK4: `implicit_gradient` (1 core) and
`implicit_gradient_2_cores`,
`implicit_solve` and `implicit_solve_2_cores`, its joint-angle and rate errors against
DOP853 on its solution and on the deterministic optimum (the RK4 loop's too), and
`implicit_effort_relative_to_rk4` (the two optima's effort). Targets (issue 20): value +
gradient <= 0.08 s and solve <= 10 s on 2 cores, the effort within 0.1 % of RK4's.

Targets (issue 12): closed-loop value + gradient <= 0.3 s, closed-loop solve <= 60 s
on 2 cores, inverse solve <= 5 s, the port >= 20x slower per gradient and per solve
(against our one-core figures). The closed-loop targets are judged on the two-core
figures (the machine has two), the one-core ones are recorded beside them. Both solves
give the same plan bit for bit (`closed_loop_solve_2_cores_same_plan`).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from benchmarks import common

NAME = "urdf"
ROOT = Path(__file__).resolve().parent.parent
BASE_PROBLEM = ROOT / "tests" / "data" / "urdf-problems" / "panda.yaml"
CLOSED_LOOP_STEP = 0.002  # [s] RK4: stable along the deterministic optimum (README)
CLOSED_LOOP = (
    "formulation=inverse",
    "controller.kind=pd",
    "controller.kp=[100,100,100,100,20,20,10]",
    "controller.kd=[20,20,20,20,4,4,2]",
    "numerics.closed_loop_integrator=explicit",  # RK4 (a URDF robot's default: implicit)
    "numerics.method=rk4",
    f"numerics.max_step={CLOSED_LOOP_STEP}",
)
IMPLICIT = (
    *CLOSED_LOOP[:-3],
    "numerics.closed_loop_integrator=implicit",
    "numerics.max_step=null",  # the step set by accuracy (motionuq.models.implicit)
)
INVERSE = ("formulation=inverse",)
TARGETS_S = {
    "closed_loop_gradient_2_cores": 0.3,
    "closed_loop_solve_2_cores": 60.0,
    "inverse_solve": 5.0,
    "implicit_gradient_2_cores": 0.08,
    "implicit_solve_2_cores": 10.0,
}
TARGET_SAME_EFFORT = 1e-3  # implicit vs RK4 closed-loop optimum: relative effort (issue 20)
TARGET_SPEEDUP = 20.0


def problem_text() -> str:
    """The benchmark's problem file: panda.yaml with the payload mass uniform on
    [0.5, 2.5] kg at order 4 (the rest as the file has it)."""
    text = BASE_PROBLEM.read_text()
    for old, new in (("order: 3", "order: 4"), ("high: 1.5", "high: 2.5")):
        if old not in text:
            raise RuntimeError(f"{BASE_PROBLEM} changed: no {old!r} to replace")
        text = text.replace(old, new)
    return text


def build(overrides: tuple[str, ...]):
    from motionuq.nlp import assemble
    from motionuq.spec.load import load_problem_text

    return assemble.build(load_problem_text(problem_text(), str(BASE_PROBLEM), overrides))


def _timed(fn) -> tuple[float, float, object]:
    """Wall and CPU seconds of fn() (CPU: this process, `time.process_time`) and its value."""
    wall, cpu = time.perf_counter(), time.process_time()
    value = fn()
    return time.perf_counter() - wall, time.process_time() - cpu, value


def _solve_record(name: str, outcomes: list, seconds: list[float], cpu: list[float]) -> dict:
    outcome = outcomes[-1]
    result = outcome.result
    record = common.timings(name, seconds)
    record.update(common.timings(f"{name}_cpu", cpu))
    record.update(
        {
            f"{name}_status": result.status,
            f"{name}_message": result.message,
            f"{name}_objective": result.evaluation.total if result.evaluation else None,
            f"{name}_max_violation": result.max_violation,
            f"{name}_iterations_final_run": result.iterations,
            f"{name}_iterations_all_runs": outcome.timing.get("iterations"),
            f"{name}_starts": [s.as_section() for s in outcome.starts],
            f"{name}_deterministic_phase_s": outcome.timing.get("deterministic_seconds"),
            f"{name}_uncertain_phase_s": outcome.timing.get("uncertain_seconds"),
            f"{name}_same_result_every_repeat": all(
                np.array_equal(o.result.control_points, result.control_points) for o in outcomes
            ),
        }
    )
    return record


def _uncertain_iterations(outcome) -> int:
    return int(sum(s.iterations for s in outcome.starts if s.phase == "uncertain"))


def _accuracy(built, control_points) -> dict:
    """The largest joint-angle and rate errors of our fixed-step closed loop on the plan,
    against the adaptive reference (unsaturated PD law, DOP853 rtol 1e-10)."""
    from motionuq.checks.replay import TrackingLaw
    from motionuq.models.reference import reference_closed_loop
    from motionuq.nlp import assemble

    formulation = assemble.formulation(built)
    systems = formulation.systems
    n = built.model.n_joints
    unbounded = np.full(n, np.inf)
    law = TrackingLaw(built.spline.spline(control_points), built.model.nominal(),
                      built.feedback.kp, built.feedback.kd, -unbounded, unbounded)  # fmt: skip
    reference = reference_closed_loop(systems, law, law.breakpoints, systems.x0, built.grid)
    reference = np.moveaxis(reference, 1, 0)  # (n_s, n_t, 2n)
    ours = formulation.outputs(control_points).states
    error = np.abs(ours - reference)
    return {
        "max_angle_error_rad": float(error[..., :n].max()),
        "max_rate_error_rad_s": float(error[..., n:].max()),
        "reference": reference,
    }


def run(quick: bool = False, out_dir: Path | None = None, repeats: int | None = None) -> dict:
    """Measure, write `out_dir/urdf.json`, return the record (module docstring). Full:
    value + gradient in 2 blocks of 5 on each core count, the closed-loop solves 2, the
    inverse solve 3, the port's propagation 2 and its gradient measured; quick: blocks of
    3, 1, 1, 1 and the port's gradient estimated from its propagation (quick: ~4 minutes)."""
    from benchmarks.urdf_port import finite_difference_gradient, port_problem
    from motionuq.nlp import assemble, steprule
    from motionuq.parallel import Runner
    from motionuq.planning.planner import plan
    from motionuq.planning.starts import initial_plan

    n_evaluations = 3 if quick else 5
    n_blocks = 2
    n_closed = repeats or (1 if quick else 2)
    n_inverse = repeats or (1 if quick else 3)
    record = common.machine()
    record["benchmark"] = NAME
    record["problem"] = (
        f"{BASE_PROBLEM.relative_to(ROOT)} with payload.mass U[0.5, 2.5] kg, order 4"
    )
    record["closed_loop_overrides"] = list(CLOSED_LOOP)
    record["inverse_overrides"] = list(INVERSE)
    closed, inverse = build(CLOSED_LOOP), build(INVERSE)
    implicit = build(IMPLICIT)
    record["implicit_overrides"] = list(IMPLICIT)

    # One uncertain value + gradient of the closed loop, on one core and on two: blocks
    # of n_evaluations, each after three warm-up evaluations, alternating block by block
    # (evaluation by evaluation, both ran ~1.5x slower than in a solve, which evaluates
    # one problem in a row). Every timing is recorded (`*_all_s`): on this VM some
    # evaluations take twice the others (memory faults), so the minimum is reported too.
    problem = assemble.planning_problem(closed)
    split = assemble.planning_problem(dataclasses.replace(closed, sample_workers=2))
    split.formulation.systems.start()
    start = initial_plan(closed)
    # The implicit loop's value + gradient with the step the step rule fixes along the
    # start (`motionuq.nlp.steprule`; a solve fixes it along its deterministic optimum).
    rule_wall, rule_cpu, stepped = _timed(lambda: steprule.with_step(implicit, start))
    record["implicit_step_rule_at_start_s"] = rule_wall
    record["implicit_step_rule_at_start_cpu_s"] = rule_cpu
    implicit_problem = assemble.planning_problem(stepped)
    implicit_split = assemble.planning_problem(dataclasses.replace(stepped, sample_workers=2))
    implicit_split.formulation.systems.start()
    formulation = problem.formulation
    common.log(f"{NAME}: closed-loop value + gradient, {n_blocks} blocks of {n_evaluations} "
               "each on 1 and 2 cores, RK4 and implicit")  # fmt: skip
    timed, timed_split, timed_implicit, timed_implicit_split = [], [], [], []
    for _ in range(n_blocks):
        for nlp, times in ((problem, timed), (split, timed_split),
                           (implicit_problem, timed_implicit),
                           (implicit_split, timed_implicit_split)):  # fmt: skip
            for _ in range(3):
                nlp.evaluate(start, True)
            times += [_timed(lambda nlp=nlp: nlp.evaluate(start, True))
                      for _ in range(n_evaluations)]  # fmt: skip
    split.formulation.systems.close()
    implicit_split.formulation.systems.close()
    record.update(common.timings("implicit_gradient", [t[0] for t in timed_implicit]))
    record.update(common.timings("implicit_gradient_cpu", [t[1] for t in timed_implicit]))
    record.update(common.timings("implicit_gradient_2_cores",
                                 [t[0] for t in timed_implicit_split]))  # fmt: skip
    implicit_integrator = implicit_problem.formulation.integrator
    record.update(
        {
            "implicit_method": implicit_integrator.method,
            "implicit_steps": implicit_integrator.n_steps,
            "implicit_stages": implicit_integrator.n_steps
            * implicit_integrator.tableau.n_stages,
            "implicit_largest_step_s": float(implicit_integrator.steps.max()),
            "load_after_gradients": list(os.getloadavg()),
        }
    )
    record.update(common.timings("closed_loop_gradient", [t[0] for t in timed]))
    record.update(common.timings("closed_loop_gradient_cpu", [t[1] for t in timed]))
    record.update(common.timings("closed_loop_gradient_2_cores", [t[0] for t in timed_split]))
    record["closed_loop_gradient_all_s"] = [t[0] for t in timed]
    record["closed_loop_gradient_2_cores_all_s"] = [t[0] for t in timed_split]
    integrator = formulation.integrator
    record.update(
        {
            "n_samples": formulation.n_samples,
            "n_variables": problem.n_x,
            "closed_loop_method": integrator.method,
            "closed_loop_steps": integrator.n_steps,
            "closed_loop_stages": integrator.n_steps * integrator.tableau.n_stages,
            "closed_loop_largest_step_s": float(integrator.steps.max()),
        }
    )

    # The solves, alternating so that a load change hits both alike.
    names = ("closed_loop_solve", "closed_loop_solve_2_cores", "inverse_solve",
             "implicit_solve", "implicit_solve_2_cores")  # fmt: skip
    outcomes: dict[str, list] = {name: [] for name in names}
    solve_seconds: dict[str, list[float]] = {name: [] for name in names}
    solve_cpu: dict[str, list[float]] = {name: [] for name in names}
    for k in range(max(n_closed, n_inverse)):
        for name, built, count, runner in (
            ("inverse_solve", inverse, n_inverse, None),
            ("closed_loop_solve", closed, n_closed, None),
            ("closed_loop_solve_2_cores", closed, n_closed, Runner(2)),
            ("implicit_solve", implicit, n_closed, None),
            ("implicit_solve_2_cores", implicit, n_closed, Runner(2)),
        ):
            if k >= count:
                continue
            common.log(f"{NAME}: {name} ({k + 1}/{count})")
            wall, cpu, outcome = _timed(lambda built=built, runner=runner: plan(built,
                                                                               runner=runner))
            outcomes[name].append(outcome)
            solve_seconds[name].append(wall)
            solve_cpu[name].append(cpu)
    for name in outcomes:
        record.update(_solve_record(name, outcomes[name], solve_seconds[name], solve_cpu[name]))
    solution = outcomes["closed_loop_solve"][-1]
    record["closed_loop_solve_2_cores_same_plan"] = bool(np.array_equal(
        outcomes["closed_loop_solve_2_cores"][-1].result.control_points,
        solution.result.control_points,
    ))  # fmt: skip
    record["implicit_solve_2_cores_same_plan"] = bool(np.array_equal(
        outcomes["implicit_solve_2_cores"][-1].result.control_points,
        outcomes["implicit_solve"][-1].result.control_points,
    ))  # fmt: skip
    ours_iterations = _uncertain_iterations(solution)
    record["closed_loop_uncertain_iterations"] = ours_iterations

    # Accuracy of the fixed-step closed loop on its solution.
    common.log(f"{NAME}: accuracy against the adaptive reference")
    accuracy = _accuracy(closed, solution.result.control_points)
    reference = accuracy.pop("reference")
    record.update({f"closed_loop_{k}": v for k, v in accuracy.items()})
    implicit_solution = outcomes["implicit_solve"][-1].result
    deterministic = solution.deterministic
    solve_step = outcomes["implicit_solve"][-1].implicit_step
    solved = dataclasses.replace(implicit, implicit_step=solve_step)
    solve_integrator = assemble.formulation(solved).integrator
    record.update({
        "implicit_solve_step_s": solve_step,
        "implicit_solve_steps": solve_integrator.n_steps,
        "implicit_solve_step_rule_s": outcomes["implicit_solve"][-1].timing.get(
            "step_rule_seconds"),
        "implicit_knot_rule_steps": assemble.formulation(implicit).integrator.n_steps,
    })  # fmt: skip
    for label, built in (("closed_loop", closed), ("implicit", solved)):
        for plan_name, plan_points in (
            ("on_implicit_solution", implicit_solution.control_points),
            ("on_deterministic_optimum",
             None if deterministic is None else deterministic.control_points),
        ):  # fmt: skip
            if plan_points is None:
                continue
            found = _accuracy(built, plan_points)
            found.pop("reference")
            record.update({f"{label}_{k}_{plan_name}": v for k, v in found.items()})
    rk4_effort = record["closed_loop_solve_objective"]
    implicit_effort = record["implicit_solve_objective"]
    record["implicit_effort_relative_to_rk4"] = (
        None if rk4_effort is None or implicit_effort is None
        else float(implicit_effort / rk4_effort - 1.0)
    )  # fmt: skip
    record["target_same_effort_relative"] = TARGET_SAME_EFFORT
    record["pass_implicit_same_effort"] = bool(
        record["implicit_effort_relative_to_rk4"] is not None
        and abs(record["implicit_effort_relative_to_rk4"]) <= TARGET_SAME_EFFORT
    )

    # The port, from the same start (value and gradient) and the same warm start (SLSQP).
    port = port_problem(assemble.planning_problem(closed))
    common.log(f"{NAME}: port propagation x{1 if quick else 2}")
    seconds, _ = common.repeat(lambda: port.formulation.outputs(start), 1 if quick else 2, warmup=0)
    record.update(common.timings("port_propagation", seconds))
    rtol, atol = port.formulation.rtol, port.formulation.atol
    record["port_integration"] = f"RK45 rtol={rtol:g} atol={atol:g}"
    rhs_calls = port.formulation.right_hand_sides
    record["port_right_hand_sides_per_propagation"] = rhs_calls / len(seconds)
    port_states = port.formulation.outputs(solution.result.control_points).states
    record["port_max_angle_error_rad"] = float(
        np.abs(port_states - reference)[..., : closed.model.n_joints].max()
    )
    n_x = problem.n_x
    propagation = record["port_propagation_median_s"]
    if quick:
        record["port_gradient_is_estimate"] = True
        record.update(common.timings("port_gradient", [(n_x + 1) * propagation]))
    else:
        common.log(f"{NAME}: port finite-difference gradient ({n_x + 1} propagations)")
        x_start = problem.formulation.decision_of(start)
        _, _, gradient_seconds = finite_difference_gradient(port, x_start)
        record["port_gradient_is_estimate"] = False
        record.update(common.timings("port_gradient", [gradient_seconds]))
    # An SLSQP iteration of the port: one finite-difference gradient and at least one
    # line-search point (its QP is the same as ours and negligible beside them).
    per_iteration = record["port_gradient_median_s"] + propagation
    record["port_seconds_per_iteration"] = per_iteration
    record["port_seconds_per_iteration_is_estimate"] = True
    record["speedup_gradient"] = record["port_gradient_median_s"] / record[
        "closed_loop_gradient_median_s"
    ]
    uncertain_phase = record["closed_loop_solve_uncertain_phase_s"]
    port_solve = ours_iterations * per_iteration
    record["port_solve_lower_bound_s"] = port_solve
    record["speedup_solve_lower_bound"] = port_solve / uncertain_phase if uncertain_phase else None

    for name, target in TARGETS_S.items():
        record[f"target_{name}_median_s"] = target
        record[f"pass_{name}"] = bool(record[f"{name}_median_s"] <= target)
    record["target_speedup"] = TARGET_SPEEDUP
    record["pass_speedup_gradient"] = bool(record["speedup_gradient"] >= TARGET_SPEEDUP)
    record["pass_speedup_solve"] = bool(
        record["speedup_solve_lower_bound"] is not None
        and record["speedup_solve_lower_bound"] >= TARGET_SPEEDUP
    )
    common.write(NAME, record, out_dir)
    return record


def rows(record: dict) -> list[tuple[str, str, str]]:
    out = [
        (
            "closed-loop value+gradient",
            common.cell(record, "closed_loop_gradient"),
            f"1 core: {record['n_samples']} robots, {record['n_variables']} directions, "
            f"{record['closed_loop_stages']} {record['closed_loop_method']} stages, CPU "
            f"{record['closed_loop_gradient_cpu_median_s'] * 1e3:.0f} ms",
        ),
        (
            "closed-loop value+gradient, 2 cores",
            common.cell(record, "closed_loop_gradient_2_cores"),
            "the robots' motion in two processes; "
            + common.verdict(record, "closed_loop_gradient_2_cores"),
        ),
    ]
    for name, label in (
        ("closed_loop_solve", "closed-loop solve"),
        ("closed_loop_solve_2_cores", "closed-loop solve, 2 cores"),
        ("inverse_solve", "inverse solve"),
    ):
        objective = record[f"{name}_objective"]
        shown = "-" if objective is None else f"{objective:.6g}"
        out.append(
            (
                label,
                common.cell(record, name),
                f"{record[f'{name}_status']}, effort {shown}, "
                f"{record[f'{name}_iterations_all_runs']} iterations, CPU "
                f"{record[f'{name}_cpu_median_s']:.1f} s; " + common.verdict(record, name),
            )
        )
    estimated = record["port_gradient_is_estimate"]
    estimate = " (estimated: propagation x (n_x + 1))" if estimated else ""
    passed = {k: "pass" if record[f"pass_speedup_{k}"] else "FAIL" for k in ("gradient", "solve")}
    out.append(
        (
            "port finite-difference gradient",
            common.cell(record, "port_gradient"),
            f"{record['speedup_gradient']:.0f}x ours{estimate}; target >= "
            f"{record['target_speedup']:g}x: {passed['gradient']}",
        )
    )
    solve = record["speedup_solve_lower_bound"]
    out.append(
        (
            "port solve (lower bound)",
            f"{record['port_solve_lower_bound_s']:.0f} s",
            f">= {solve:.0f}x ours (our iterations x port s/iteration"
            f"{', estimated' if record['port_seconds_per_iteration_is_estimate'] else ''}); "
            f"target >= {record['target_speedup']:g}x: {passed['solve']}",
        )
    )
    out.append(
        (
            "implicit closed loop: value+gradient",
            common.cell(record, "implicit_gradient"),
            f"1 core: {record['implicit_stages']} {record['implicit_method']} stages (RK4 "
            f"{record['closed_loop_stages']}), CPU "
            f"{record['implicit_gradient_cpu_median_s'] * 1e3:.0f} ms",
        )
    )
    out.append(
        (
            "implicit closed loop: value+gradient, 2 cores",
            common.cell(record, "implicit_gradient_2_cores"),
            common.verdict(record, "implicit_gradient_2_cores"),
        )
    )
    for name, label in (
        ("implicit_solve", "implicit closed-loop solve"),
        ("implicit_solve_2_cores", "implicit closed-loop solve, 2 cores"),
    ):
        objective = record[f"{name}_objective"]
        shown = "-" if objective is None else f"{objective:.6g}"
        out.append(
            (
                label,
                common.cell(record, name),
                f"{record[f'{name}_status']}, effort {shown}, "
                f"{record[f'{name}_iterations_all_runs']} iterations, CPU "
                f"{record[f'{name}_cpu_median_s']:.1f} s; " + common.verdict(record, name),
            )
        )
    out.append(
        (
            "implicit step rule",
            f"{record['implicit_solve_steps']} steps",
            f"the solve's (step {record['implicit_solve_step_s'] * 1e3:.2f} ms, chosen in "
            f"{record['implicit_solve_step_rule_s']:.2f} s; at the start: "
            f"{record['implicit_steps']}; the knot rule: {record['implicit_knot_rule_steps']})",
        )
    )
    relative = record["implicit_effort_relative_to_rk4"]
    out.append(
        (
            "implicit vs RK4 optimum",
            "-" if relative is None else f"{100 * relative:+.3f} %",
            "effort; target within 0.1 %: "
            + ("pass" if record["pass_implicit_same_effort"] else "FAIL"),
        )
    )
    for plan_name in ("on_implicit_solution", "on_deterministic_optimum"):
        key = f"implicit_max_angle_error_rad_{plan_name}"
        if key in record:
            out.append(
                (
                    f"implicit integration error {plan_name.replace('_', ' ')}",
                    f"{record[key]:.1e} rad",
                    f"rates {record[f'implicit_max_rate_error_rad_s_{plan_name}']:.1e} rad/s; "
                    f"RK4 {record[f'closed_loop_max_angle_error_rad_{plan_name}']:.1e} rad, "
                    f"{record[f'closed_loop_max_rate_error_rad_s_{plan_name}']:.1e} rad/s "
                    "(vs DOP853 rtol 1e-10)",
                )
            )
    out.append(
        (
            "closed-loop integration error",
            f"{record['closed_loop_max_angle_error_rad']:.1e} rad",
            "vs DOP853 rtol 1e-10 on the solution; the port "
            f"{record['port_max_angle_error_rad']:.1e} rad",
        )
    )
    return out
