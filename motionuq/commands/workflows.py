"""What each command does, as library functions returning records (the CLI only wires).

problem file -> spec -> built objects -> propagation / optimisation -> records -> storage,
plots, report. Nothing here prints; progress goes through an optional callback. Each
command is what it computes (`solve_problem`, `simulate_record`, `certify_record`: records,
nothing written) and what it writes (`solve`, `simulate`, `certify_result`: files and
figures); the CLI calls the second, `motionuq.api` the first, so both run the same code.

A command that runs work in parallel takes `runner`, a `motionuq.parallel.Runner` its
caller owns (and closes); without one it builds `Runner(workers, backend, scheduler)` for
the call and closes it after. The numbers do not depend on the runner.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from motionuq.checks.certify import CertifyResult, certify
from motionuq.checks.montecarlo import compare, monte_carlo
from motionuq.errors import ResultFileError, SpecError
from motionuq.nlp.assemble import Built, build
from motionuq.output import hdf5, trajectory
from motionuq.parallel import Runner
from motionuq.planning.order import solve_record
from motionuq.planning.planner import CERTIFY_SAMPLES, chance_samples
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.records import ParetoRecord, PlanRecord
from motionuq.spec import Problem, load_problem, load_problem_text

Progress = Callable[[dict], None]


@dataclass
class CommandOutput:
    """A command's record, the files it wrote and whether it succeeded (exit 0)."""

    record: PlanRecord
    result_path: Path | None
    figures: list[Path] = field(default_factory=list)
    ok: bool = True


def command_runner(
    runner: Runner | None, workers: int = 1, backend: str = "loky", scheduler: str | None = None
) -> AbstractContextManager[Runner]:
    """`with command_runner(...) as active:` the caller's runner (left open), else a new
    `Runner(workers, backend, scheduler)` that the block closes: how every command gets
    its runner (simulate, certify_result, batch.solve_batch, pareto.sweep)."""
    return nullcontext(runner) if runner is not None else Runner(workers, backend, scheduler)


def _write_figures(record: PlanRecord, out_dir: Path, stem: str) -> list[Path]:
    from motionuq.output.figures import plot_plan

    return plot_plan(record, out_dir, stem)


PLAN_SUFFIXES = (".h5", ".hdf5", ".npy", ".csv", ".json", ".npz")
"""What `simulate --plan` reads: HDF5 with /solution (any tool's), control points alone
(.npy, .csv), or a `motionuq export` (.csv, .json, .npz)."""

EXPORT_FIT_TOLERANCE = 1e-9
"""Largest residual of an export's samples off the problem's spline, relative to their
size: the samples of a plan of this problem lie on its spline to rounding (~1e-15); a
larger residual means the export is of another problem (other knots, another duration)."""

KNOT_TOLERANCE = 1e-12
"""[s] Largest difference of a plan's knots (and duration) from the problem's: both are
the same arithmetic on the task's duration, equal to rounding (~1e-16 s x t_f)."""

PLAN_KINDS = {"forward": "torque", "inverse": "joint-path"}
"""What a formulation's spline is of: torques [N m] (forward) or a joint path [rad]."""


@dataclass(frozen=True)
class GivenPlan:
    """A plan handed to `simulate`, with what it says of itself (None: not known, not
    checked): control points (n_ctrl, n_joints) (None for an export's samples, fitted
    after the check), the knots (n_ctrl + degree + 1,) [s] and degree of its spline (None:
    bare control points, taken on the problem's knots), its kind (`PLAN_KINDS`: a torque
    spline or a joint path), its duration [s] and its number of joints."""

    control_points: np.ndarray | None
    knots: np.ndarray | None = None
    degree: int | None = None
    kind: str | None = None
    duration: float | None = None
    n_joints: int | None = None

    @classmethod
    def of_record(cls, record: PlanRecord) -> GivenPlan:
        """The plan of a result record (a solve's, a simulation's, a sweep point's)."""
        knots = np.asarray(record.knots, dtype=float)
        return cls(np.asarray(record.control_points, dtype=float), knots, int(record.degree),
                   PLAN_KINDS.get(record_formulation(record)), float(knots[-1] - knots[0]))


def record_formulation(record: PlanRecord) -> str:
    """The formulation of the problem a record holds (`attrs`, else its resolved YAML;
    the YAML leaves the default, forward, out)."""
    if record.attrs.get("formulation"):
        return str(record.attrs["formulation"])
    return yaml_formulation(record.problem_yaml)


def yaml_formulation(problem_yaml: str) -> str:
    """The `formulation` of a resolved problem's YAML text (forward when absent)."""
    try:
        data = yaml.safe_load(problem_yaml)
    except yaml.YAMLError:
        data = None
    value = data.get("formulation") if isinstance(data, dict) else None
    return str(value) if value else "forward"


def checked_plan(
    plan: GivenPlan, built: Built, file: str | None = None, key_path: str = "plan"
) -> np.ndarray | None:
    """The plan's control points once it is known to be a plan of this problem: its kind
    against the problem's formulation (a torque plan is no joint path), its joints, its
    duration [s], then its spline (degree, knots within KNOT_TOLERANCE) and the control
    points' shape (n_ctrl, n_joints), finite. SpecError naming `file` and `key_path`
    otherwise. The one check of every plan `simulate` takes (a Result, a plan file, an
    export, an array)."""

    def fail(message: str) -> SpecError:
        return SpecError(message, file=file, key_path=key_path)

    formulation = built.problem.formulation
    wanted = PLAN_KINDS[formulation]
    n_joints = built.model.n_joints
    if plan.kind is not None and plan.kind != wanted:
        given = {v: k for k, v in PLAN_KINDS.items()}[plan.kind]
        article = "an" if given[0] in "aeiou" else "a"
        raise fail(f"the plan is a {plan.kind} spline ({article} {given} plan); the problem "
                   f"(formulation {formulation}) plans a {wanted} spline")  # fmt: skip
    if plan.n_joints is not None and plan.n_joints != n_joints:
        raise fail(f"the plan is of {plan.n_joints} joints; the problem plans {n_joints}")
    if plan.duration is not None and (
        abs(plan.duration - built.duration) > KNOT_TOLERANCE * max(1.0, built.duration)
    ):
        raise fail(f"the plan lasts {plan.duration:.12g} s, the problem's task "
                   f"{built.duration:.12g} s (a spline not on the same knots)")  # fmt: skip
    points = plan.control_points
    if points is None:
        return None
    expected = (built.spline.n_ctrl, n_joints)
    knots = built.spline.knots if plan.knots is None else np.asarray(plan.knots, dtype=float)
    degree = built.spline.degree if plan.degree is None else int(plan.degree)
    if (
        points.shape != expected
        or degree != built.spline.degree
        or knots.shape != built.spline.knots.shape
        or not np.allclose(knots, built.spline.knots, rtol=0, atol=KNOT_TOLERANCE)
    ):
        raise fail(
            f"the plan has {points.shape[0] if points.ndim else '?'} control points of "
            f"degree {degree} for {points.shape[1] if points.ndim == 2 else '?'} joints; "
            f"the problem needs {expected[0]} of degree {built.spline.degree} for "
            f"{expected[1]} joints (shape {expected}) on the same knots"
        )
    if not np.all(np.isfinite(points)):
        raise fail("the plan's control points are not all finite")
    return points


def plan_from_export(path: Path, built: Built, key_path: str = "--plan") -> np.ndarray:
    """Control points (n_ctrl, n) of a `motionuq export` of a plan of this problem: the
    least-squares fit on the problem's spline of the samples the plan's spline gave (the
    effort of an open-loop torque plan, the positions of a joint path), so exact to the
    fit's rounding (cond(B) u |samples|: the export's text holds every float exactly).
    SpecError when the export is not of this problem's kind of plan, joints and duration
    (`checked_plan`) or does not lie on its spline."""
    plan = trajectory.read_export(path)
    header = plan.header
    checked_plan(
        GivenPlan(None, kind=PLAN_KINDS.get(header.formulation), duration=header.duration_s,
                  n_joints=len(plan.joint_names)),
        built, str(path), key_path,
    )  # fmt: skip
    samples = plan.positions if built.is_inverse else plan.effort
    points = built.spline.fit(plan.time, samples)
    residual = float(np.max(np.abs(built.spline.design_matrix(plan.time) @ points - samples)))
    if residual > EXPORT_FIT_TOLERANCE * max(1.0, float(np.max(np.abs(samples)))):
        raise SpecError(
            f"the export's samples are {residual:.3g} off the problem's spline: not a plan "
            "of this problem (other knots or degree?)",
            file=str(path),
            key_path=key_path,
        )
    return points


def plan_from_file(path: Path, built: Built, key_path: str = "--plan") -> np.ndarray:
    """Control points (n_ctrl, n_joints) of a plan file, checked against the problem
    (`checked_plan`): an HDF5 file with /solution/control_points and /solution/knots (a
    motionuq result file, whose formulation is checked too, or a minimal one another tool
    wrote: same knots and degree required), or the control points alone as .npy or .csv
    (one row per control point, one column per joint; comma-separated, `#` comments),
    taken on the problem's knots, or a `motionuq export` of a plan of this problem (.csv
    starting `# motionuq export`, .json, .npz: `plan_from_export`)."""
    suffix = path.suffix.lower()
    if trajectory.is_export(path):
        return plan_from_export(path, built, key_path)
    if suffix in (".npy", ".csv"):
        given = GivenPlan(_read_array(path, suffix))
    elif suffix in (".h5", ".hdf5") or path.is_file():
        solution = hdf5.read_solution(path)
        formulation = solution.formulation or (
            None if solution.problem_yaml is None else yaml_formulation(solution.problem_yaml)
        )
        kind = None if formulation is None else PLAN_KINDS.get(formulation)
        knots = solution.knots
        duration = float(knots[-1] - knots[0]) if knots.size else None
        given = GivenPlan(solution.control_points, knots, solution.degree, kind, duration)
    else:
        raise SpecError(f"no such plan file (expected one of {', '.join(PLAN_SUFFIXES)})",
                        file=str(path), key_path=key_path)  # fmt: skip
    points = checked_plan(given, built, str(path), key_path)
    assert points is not None  # the given plan has control points
    return points


def _read_array(path: Path, suffix: str) -> np.ndarray:
    """Control points of a .npy or .csv file as a 2-D float array (SpecError if unreadable)."""
    if not path.is_file():
        raise SpecError("no such plan file", file=str(path))
    try:
        if suffix == ".npy":
            points = np.load(path, allow_pickle=False)
        else:
            points = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
        points = np.asarray(points, dtype=float)
    except (OSError, ValueError) as error:
        raise SpecError(f"cannot read the control points: {error}", file=str(path)) from None
    return points[:, None] if points.ndim == 1 else points


def plan_source(problem: Problem, plan_path: Path | None = None) -> str:
    """Where a propagated plan came from, in words (the simulation record's message)."""
    if plan_path:
        return str(plan_path)
    return "controls.initial" if problem.controls.initial is not None else "default initial guess"


def simulate_record(
    built: Built,
    control_points: np.ndarray,
    source: str,
    monte_carlo_samples: int = 0,
    progress: Callable[[int, int], None] | None = None,
    runner: Runner | None = None,
) -> PlanRecord:
    """The record of one propagated plan (control points (n_ctrl, n)), status `simulated`;
    with `monte_carlo_samples`, also sample the true dynamics (chunks on `runner`, default
    this process) and store the comparison in the `monte_carlo` section. What `simulate`
    and `motionuq.api.simulate` both run."""
    record = plan_record(built, control_points, "simulated", f"propagated plan: {source}")
    if monte_carlo_samples:
        with command_runner(runner) as active:
            mc = monte_carlo(
                built,
                control_points,
                monte_carlo_samples,
                seed=built.problem.numerics.seed,
                progress=progress,
                runner=active,
            )
        record.sections["monte_carlo"] = compare(record, mc).as_section()
    return record


def simulate(
    problem_path: Path,
    out_dir: Path,
    plan_path: Path | None = None,
    monte_carlo_samples: int = 0,
    overrides: tuple[str, ...] = (),
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
    workers: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    runner: Runner | None = None,
) -> CommandOutput:
    """Propagate one plan (`plan_path`, else `controls.initial`, else the default guess);
    with `monte_carlo_samples`, also sample the true dynamics (chunks on `runner`, see the
    module docstring) and store the comparison in the `monte_carlo` section."""
    problem = load_problem(problem_path, overrides)
    built = build(problem)
    control_points = (
        plan_from_file(plan_path, built, "--plan") if plan_path is not None
        else initial_plan(built)
    )
    with command_runner(runner, workers, backend, scheduler) as active:
        record = simulate_record(
            built, control_points, plan_source(problem, plan_path), monte_carlo_samples,
            progress, active,
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    path = hdf5.write_plan(out_dir / f"{problem.name}-simulation.h5", record)
    written = _write_figures(record, out_dir, f"{problem.name}-simulation") if figures else []
    return CommandOutput(record, path, written, ok=True)


def solve_problem(
    problem: Problem, progress: Progress | None = None, runner: Runner | None = None
) -> PlanRecord:
    """The record of one optimisation, nothing written: what `solve` and
    `motionuq.api.solve` both run (`motionuq.planning.order.solve_record`), with the
    problem's `--set` overrides in its attrs, as a batch records them (`motionuq table`
    reads them)."""
    record = solve_record(problem, progress, runner)
    if problem.overrides:
        record.attrs["overrides"] = list(problem.overrides)
    return record


def solve(
    problem_path: Path | None,
    out_dir: Path,
    overrides: tuple[str, ...] = (),
    figures: bool = True,
    progress: Progress | None = None,
    problem: Problem | None = None,
    runner: Runner | None = None,
) -> CommandOutput:
    """One optimisation; writes DIR/NAME.h5 (whatever the status) and figures. `runner`:
    where a worst-case or chance design's certification runs (default: this process)."""
    problem = problem or load_problem(problem_path, overrides)
    record = solve_problem(problem, progress, runner)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = hdf5.write_plan(out_dir / f"{problem.name}.h5", record)
    written = _write_figures(record, out_dir, problem.name) if figures else []
    return CommandOutput(record, path, written, ok=record.status == "converged")


def stored_problem(record: PlanRecord, source: str) -> Problem:
    """The problem a result record holds (its resolved YAML); ResultFileError naming
    `source` (the file) when it is no valid problem."""
    try:
        return load_problem_text(record.problem_yaml, source=f"{source}:problem_yaml")
    except SpecError as error:
        raise ResultFileError(f"{source}: its stored problem is not valid: {error}") from None


def certify_record(
    record: PlanRecord,
    samples: int | None = None,
    seed: int | None = None,
    runner: Runner | None = None,
    progress: Callable[[int, int], None] | None = None,
    source: str = "<result>",
) -> CertifyResult:
    """Certify a plan record on the true dynamics (chunks of systems on `runner`, default
    this process: the same numbers for any choice). samples None: 2,000 random systems, or
    for a chance design the 100 / (1 - p) its probability needs
    (`planning.planner.chance_samples`); seed None: the problem's; progress(done, total):
    systems checked so far. What `certify_result` and `motionuq.api.certify` both run."""
    problem = stored_problem(record, source)
    built = build(problem)
    if samples is None:
        chance = built.is_uncertain and built.constraints.mode == "chance"
        samples = chance_samples(built.constraints.probability) if chance else CERTIFY_SAMPLES
    with command_runner(runner) as active:
        return certify(
            built,
            record.control_points,
            samples,
            seed=problem.numerics.seed if seed is None else seed,
            runner=active,
            progress=progress,
        )


def certify_result(
    result_path: Path,
    samples: int | None = None,
    seed: int | None = None,
    workers: int = 1,
    backend: str = "loky",
    scheduler: str | None = None,
    runner: Runner | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> CertifyResult:
    """Certify a solved plan on the true dynamics (`certify_record`) and store the result
    in the file's `certify` section."""
    record = hdf5.read_plan(result_path)
    with command_runner(runner, workers, backend, scheduler) as active:
        result = certify_record(record, samples, seed, active, progress, str(result_path))
    hdf5.update_sections(result_path, {"certify": result.as_section()})
    return result


def pareto_arrays(record: ParetoRecord) -> dict[str, np.ndarray]:
    """Per solved point, in index order: index, weight, effort, terminal variance,
    terminal error std (n, 2) and status."""
    indices = sorted(record.points)
    points = [record.points[i] for i in indices]
    return {
        "index": np.array(indices),
        "weight": np.array([p.weight for p in points]),
        "effort": np.array([p.effort for p in points]),
        "terminal_variance": np.array([p.terminal_variance for p in points]),
        "terminal_error_std": np.array([p.plan.terminal_error_std for p in points]),
        "status": [p.plan.status for p in points],
    }


SWEEP_METHOD_NAMES = {"weighted": "weighted sum", "epsilon": "ε-constraint"}


def _std_norms(record: ParetoRecord) -> np.ndarray:
    """||terminal tip-error std|| [m] of every solved point, in index order."""
    return np.array(
        [np.linalg.norm(record.points[i].plan.terminal_error_std) for i in sorted(record.points)],
        dtype=float,
    )


def pareto_figure(
    record: ParetoRecord,
    path: Path,
    reference_points: list[tuple[str, float, float]] | None = None,
    title: str = "Effort vs terminal tip-error std",
    companion: ParetoRecord | None = None,
) -> Path:
    """The Pareto-front figure of a sweep record (effort vs terminal tip-error std).

    Weighted points are labelled with their weight w, epsilon points with their bound ε
    [m] (the anchors with their own std norm, the ε of lambda = 1 and 0). companion: the
    other method's sweep of the same problem, drawn beside it with its own markers."""
    from motionuq.output.figures import plot_pareto
    from motionuq.planning.pareto import nondominated

    a = pareto_arrays(record)
    extra: dict = {}
    labels = a["weight"]
    if record.method == "epsilon":
        epsilon = np.array([record.points[i].epsilon for i in a["index"]], dtype=float)
        labels = np.where(np.isnan(epsilon), _std_norms(record), epsilon)
        extra["label_name"] = "ε"
    if companion is not None:
        other = pareto_arrays(companion)
        extra["series_name"] = SWEEP_METHOD_NAMES.get(record.method, record.method)
        name = SWEEP_METHOD_NAMES.get(companion.method, companion.method)
        extra["companions"] = [(f"{name} sweep", other["effort"], _std_norms(companion))]
    plot_pareto(
        a["effort"],
        a["terminal_error_std"],
        labels,
        nondominated(a["effort"], a["terminal_variance"]),
        path,
        reference_points=reference_points,
        title=title,
        **extra,
    )
    return path
