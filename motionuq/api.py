"""The Python API: `import motionuq as mq`, then load, solve, certify, simulate, sweep.

    mq.load_problem(path, overrides=())            file -> Problem (SpecError: file, line, key)
    mq.solve(problem_or_path, *, workers=1)        -> Result (status is data, never raised)
    mq.certify(result, samples=None, seed=None)    -> Certification (stored in the result)
    mq.simulate(problem, plan=None, monte_carlo=0) -> Result (status "simulated")
    mq.load_result(path)                           -> Result of a result file
    mq.pareto_sweep(problem_or_path, out_dir)      -> ParetoSweep (resumable, like the CLI)

The same code the `motionuq` command runs (`motionuq.commands.workflows`,
`motionuq.commands.pareto`): the CLI adds only arguments, files, figures, printing and
exit codes. The library raises the exception tree of `motionuq.errors` (SpecError for bad
input, ResultFileError for an unreadable result file, ...) and never exits. A Result
keeps the record a result file holds (`Result.record`, `motionuq.records.PlanRecord`);
its attributes are typed views of it.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from motionuq import progress as progress_display
from motionuq.checks.certify import CertifyResult
from motionuq.checks.montecarlo import MonteCarloComparison
from motionuq.commands import workflows
from motionuq.errors import ResultFileError, SpecError
from motionuq.nlp.assemble import build
from motionuq.output import hdf5
from motionuq.planning.starts import initial_plan
from motionuq.records import ParetoRecord, PlanRecord
from motionuq.spec import Problem
from motionuq.spec import load_problem as _load_problem

PathLike = str | os.PathLike[str]
Certification = CertifyResult
"""The result of `certify`: the share of true-dynamics systems breaking a constraint,
the worst violation, its interval (`motionuq.checks.certify.CertifyResult`)."""

__all__ = [
    "Certification",
    "Constraints",
    "MonteCarlo",
    "ObjectiveTerms",
    "ParetoSweep",
    "Plan",
    "Problem",
    "Result",
    "Statistics",
    "Timing",
    "certify",
    "load_problem",
    "load_result",
    "pareto_sweep",
    "simulate",
    "solve",
]


# ---------------------------------------------------------------------------- records


@dataclass(frozen=True)
class ObjectiveTerms:
    """The objective's terms at the plan (NaN: a term the record does not hold): effort
    sum over the grid of sum_i tau_i^2 [N^2 m^2] (eq. 5), terminal_variance [m^2] (eq. 20),
    terminal_mean_error [m^2], power [W^2 s], and total, their weighted sum."""

    total: float
    effort: float = float("nan")
    terminal_variance: float = float("nan")
    terminal_mean_error: float = float("nan")
    power: float = float("nan")

    @classmethod
    def of(cls, objective: Mapping[str, float]) -> ObjectiveTerms:
        names = [f.name for f in dataclasses.fields(cls)]
        return cls(**{n: float(objective.get(n, float("nan"))) for n in names})


def _known(cls: type, values: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of `values` that are fields of the dataclass `cls` (a newer file's
    other entries left out; `Result.record` holds them all)."""
    names = {f.name for f in dataclasses.fields(cls)}
    return {k: v for k, v in values.items() if k in names}


@dataclass(frozen=True)
class Constraints:
    """The constraint summary of a plan (the result file's /constraints), NaN or None
    where the record does not hold it. Violations are > 0 where broken, <= 0 kept:

    max_violation: largest over every constraint of the NLP [m, rad, rad/s or N m];
    geometric_violation [m], torque_violation [N m], joint_violation [rad or rad/s]: the
    largest of each kind (-inf: none constrained); terminal_residual: the largest
    terminal equality residual [rad, rad/s]; min_obstacle_statistic, min_wall_statistic
    [m]: the smallest constraint statistic (mean - k std, or the worst case) over the
    constrained grid times (inf: none); mode and sigma_factor: `constraints.mode` and k;
    max_terminal_std, terminal_std_slack [m]: an epsilon sweep point's bound and its slack;
    margin [m], torque_margin [N m], joint_margin [rad, rad/s]: certify-and-tighten's."""

    max_violation: float = float("nan")
    geometric_violation: float = float("nan")
    torque_violation: float = float("nan")
    joint_violation: float = float("nan")
    terminal_residual: float = float("nan")
    min_obstacle_statistic: float = float("nan")
    min_wall_statistic: float = float("nan")
    mode: str | None = None
    sigma_factor: float = float("nan")
    max_terminal_std: float | None = None
    terminal_std_slack: float | None = None
    margin: float | None = None
    torque_margin: float | None = None
    joint_margin: float | None = None

    @classmethod
    def of(cls, values: Mapping[str, Any]) -> Constraints:
        return cls(**_known(cls, values))


@dataclass(frozen=True)
class Timing:
    """The solve's wall times [s] and counters (the result file's /timing; NaN or None
    where not held, e.g. a simulation): wall_seconds in all, deterministic_seconds and
    uncertain_seconds of the two stages; SLSQP iterations, function and gradient
    evaluations and propagations summed over every start, starts_tried, and
    iterations_final of the start that was kept."""

    wall_seconds: float = float("nan")
    deterministic_seconds: float = float("nan")
    uncertain_seconds: float = float("nan")
    iterations: int | None = None
    function_evaluations: int | None = None
    gradient_evaluations: int | None = None
    propagations: int | None = None
    starts_tried: int | None = None
    iterations_final: int | None = None

    @classmethod
    def of(cls, values: Mapping[str, Any]) -> Timing:
        return cls(**_known(cls, values))


MonteCarlo = MonteCarloComparison
"""`Result.monte_carlo`: the gPC tip statistics against a Monte Carlo of the true
dynamics (`motionuq.checks.montecarlo.MonteCarloComparison`: n_samples, seed,
tip_mean_max_error, tip_std_max_error [m], their standard errors, ...)."""


@dataclass(frozen=True)
class Plan:
    """The plan: a clamped B-spline of degree `degree` on `knots` (n_ctrl + degree + 1,)
    [s] with control points (n_ctrl, n_joints); `kind` says what it is a spline of:
    `torque` [N m] (the forward formulation) or `joint-path` [rad] (inverse, closed loop)."""

    control_points: NDArray
    knots: NDArray
    degree: int
    kind: str


@dataclass(frozen=True)
class Statistics:
    """Mean and std over the uncertain inputs (zero std for a deterministic problem) on
    the grid `time` (n_t,) [s]: joint angles q (n_t, n) [rad] and rates qd [rad/s], the
    tip (n_t, n_dim) [m], the terminal tip error e = tip_ref - tip(t_f) (n_dim,) [m], the
    nominal arm's torque (n_t, n) [N m] (torque_mean and torque_std when torques differ
    between samples, else None), and the signed distances to the wall (n_t, n_wall) and
    the obstacles (n_t, n_bodies, n_obs) [m]."""

    time: NDArray
    q_mean: NDArray
    q_std: NDArray
    qd_mean: NDArray
    qd_std: NDArray
    tip_mean: NDArray
    tip_std: NDArray
    terminal_error_mean: NDArray
    terminal_error_std: NDArray
    torque: NDArray
    torque_mean: NDArray | None
    torque_std: NDArray | None
    wall_mean: NDArray
    wall_std: NDArray
    obstacle_mean: NDArray
    obstacle_std: NDArray


class Result:
    """One plan and what is known of it: the content of a result file.

    status: one of `motionuq.records.STATUSES` (`converged` only when SLSQP converged and
    nothing known breaks a constraint on the true dynamics); message: why; objective,
    plan, statistics: typed views of `record`; certification: the last `certify` of it
    (None before); constraints: the constraint summary (`Constraints`: `max_violation`
    <= 0 feasible); timing: wall times [s] and counters (`Timing`); monte_carlo: the
    comparison of `simulate(..., monte_carlo=N)` (`MonteCarlo`); path: the file it was read from or
    saved to (None for a result in memory only).
    """

    def __init__(self, record: PlanRecord, path: Path | None = None) -> None:
        self.record = record
        self.path = path

    def __repr__(self) -> str:
        where = f", path={str(self.path)!r}" if self.path else ""
        name = "?"
        try:
            name = self.name
        except ResultFileError:  # a stored problem that no longer loads: still printable
            pass
        return (f"Result(name={name!r}, status={self.status!r}, "
                f"total={self.objective.total:.6g}{where})")

    @property
    def name(self) -> str:
        """The problem's name (the result file's stem)."""
        return self.problem.name

    @property
    def status(self) -> str:
        return self.record.status

    @property
    def message(self) -> str:
        return self.record.message

    @property
    def converged(self) -> bool:
        return self.record.status == "converged"

    @property
    def problem(self) -> Problem:
        """The resolved problem the record holds (ResultFileError if it is not valid)."""
        return workflows.stored_problem(self.record, str(self.path or "<result>"))

    @property
    def objective(self) -> ObjectiveTerms:
        return ObjectiveTerms.of(self.record.objective)

    @property
    def plan(self) -> Plan:
        record = self.record
        kind = "joint-path" if record.attrs.get("formulation") == "inverse" else "torque"
        return Plan(np.array(record.control_points), np.array(record.knots), int(record.degree),
                    kind)

    @property
    def statistics(self) -> Statistics:
        names = [f.name for f in dataclasses.fields(Statistics)]
        return Statistics(**{n: getattr(self.record, n) for n in names})

    @property
    def constraints(self) -> Constraints:
        return Constraints.of(self.record.constraints)

    @property
    def max_violation(self) -> float:
        """The largest constraint violation of the NLP [m, rad, rad/s or N m] (<= 0: none)."""
        return float(self.record.constraints.get("max_violation", float("nan")))

    @property
    def timing(self) -> Timing:
        return Timing.of(self.record.timing)

    @property
    def certification(self) -> Certification | None:
        section = self.record.sections.get("certify")
        if not section:
            return None
        try:
            return CertifyResult(**_known(CertifyResult, section))
        except TypeError as error:  # a file of an older layout: some field missing
            raise ResultFileError(
                f"{self.path or '<result>'}: its certify section is incomplete: {error}"
            ) from None

    @property
    def monte_carlo(self) -> MonteCarlo | None:
        """The gPC-vs-Monte Carlo comparison of `simulate(..., monte_carlo=N)`, else None."""
        section = self.record.sections.get("monte_carlo")
        if not section:
            return None
        try:
            return MonteCarloComparison(**_known(MonteCarloComparison, section))
        except TypeError as error:  # a file of an older layout: some field missing
            raise ResultFileError(
                f"{self.path or '<result>'}: its monte_carlo section is incomplete: {error}"
            ) from None

    def save(self, path: PathLike) -> Path:
        """Write the result file (HDF5, atomically) at `path`; returns the path, which
        becomes `self.path` (its folder is created if missing). `motionuq show`,
        `certify` and `simulate --plan` read it."""
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.path = hdf5.write_plan(path, self.record)
        return self.path

    def plot(self, out_dir: PathLike, stem: str | None = None) -> list[Path]:
        """The figures `motionuq solve` draws (joints, tip, workspace; paper Figs. 2-4) as
        STEM-*.png in `out_dir` (stem: the problem's name); returns their paths."""
        from motionuq.output.figures import plot_plan

        return plot_plan(self.record, out_dir, stem or self.name)


@dataclass(frozen=True)
class ParetoSweep:
    """A Pareto sweep (`pareto_sweep`): its file, method and the points solved so far.

    weights (n,): each point's weight w on effort (an epsilon sweep's lambda_k); effort
    [N^2 m^2] and terminal_variance [m^2] (n,); results: each point's plan, in index
    order."""

    path: Path
    record: ParetoRecord

    @property
    def method(self) -> str:
        return self.record.method

    @property
    def weights(self) -> NDArray:
        return workflows.pareto_arrays(self.record)["weight"]

    @property
    def effort(self) -> NDArray:
        return workflows.pareto_arrays(self.record)["effort"]

    @property
    def terminal_variance(self) -> NDArray:
        return workflows.pareto_arrays(self.record)["terminal_variance"]

    @property
    def results(self) -> list[Result]:
        return [Result(self.record.points[i].plan) for i in sorted(self.record.points)]

    def plot(self, path: PathLike | None = None) -> Path:
        """The Pareto-front figure `motionuq pareto sweep` draws (default: beside the file)."""
        from motionuq.commands import pareto

        if path is None:
            return pareto.sweep_figure(self.path, self.record)
        return workflows.pareto_figure(self.record, Path(path))


# ---------------------------------------------------------------------------- calls


def load_problem(
    path: PathLike, overrides: Sequence[str] | Mapping[str, Any] = ()
) -> Problem:
    """The resolved problem of a YAML file, with overrides applied first: `--set` texts
    (`["uncertainty.order=3"]`, values in YAML) or a mapping key path -> value
    (`{"uncertainty.order": 3, "task.q0": [0, "pi/2"]}`). SpecError naming the file, the
    line and the key path (and the override that set it) when anything is wrong."""
    return _load_problem(Path(path), _override_texts(overrides))


def _override_texts(overrides: Sequence[str] | Mapping[str, Any]) -> tuple[str, ...]:
    if isinstance(overrides, str):
        raise SpecError("overrides: a list of KEY.PATH=VALUE texts or a mapping, not one text",
                        key_path="overrides")
    if not isinstance(overrides, Mapping):
        return tuple(overrides)
    texts = []
    for key, value in overrides.items():
        try:
            texts.append(f"{key}={json.dumps(value, default=_plain)}")  # JSON is YAML
        except TypeError as error:
            raise SpecError(f"override {key!r}: {error}", key_path=str(key)) from None
    return tuple(texts)


def _plain(value: object) -> object:
    """numpy scalars and arrays as Python numbers and lists (for the override texts)."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise TypeError(f"cannot write a {type(value).__name__} as a YAML value")


def _count(value: object, name: str, minimum: int = 1) -> int:
    """`value` as a whole number >= minimum (what the CLI's option takes), else SpecError
    with key path `name`. None passes through for the caller's default."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise SpecError(f"expected a whole number >= {minimum}, got {value!r}", key_path=name)
    return int(value)


def _problem(problem_or_path: Problem | PathLike) -> Problem:
    if isinstance(problem_or_path, Problem):
        return problem_or_path
    return load_problem(problem_or_path)


@contextmanager
def _display(progress: bool) -> Iterator[progress_display.Display]:
    """The CLI's progress bars on stderr (progress=True), else a silent display."""
    console = progress_display.stderr_console() if progress else None
    with progress_display.Display(console) as display:
        yield display


def solve(
    problem_or_path: Problem | PathLike,
    *,
    workers: int = 1,
    backend: str = "loky",
    progress: bool = False,
) -> Result:
    """One optimisation of the problem, as `motionuq solve` runs it; nothing is written
    (`Result.save`). workers: cores a worst-case or chance design's certification and an
    expensive batch's motion may use (the same numbers for any number). A plan that does
    not converge is a Result with that status, not an exception."""
    workers = _count(workers, "workers")
    problem = _problem(problem_or_path)
    with _display(progress) as display, workflows.command_runner(
        None, workers, backend
    ) as runner:
        record = workflows.solve_problem(problem, display.solver, runner)
    return Result(record)


def certify(
    result: Result | PathLike,
    samples: int | None = None,
    seed: int | None = None,
    *,
    workers: int = 1,
    backend: str = "loky",
    progress: bool = False,
) -> Certification:
    """Replay the plan through the true dynamics over the whole input support, as
    `motionuq certify` does (samples None: 2,000 random systems, a chance design's
    100 / (1 - p); seed None: the problem's). A Result gets the certification in memory
    (`result.certification`; `result.save` writes it); a path is certified in the file,
    as the CLI does. SpecError for samples < 1 or workers < 1 (key paths `samples`,
    `workers`)."""
    samples = None if samples is None else _count(samples, "samples")
    seed = None if seed is None else _count(seed, "seed", 0)
    workers = _count(workers, "workers")
    with _display(progress) as display:
        counter = display.counter("certified systems")
        if not isinstance(result, Result):
            return workflows.certify_result(Path(result), samples, seed, workers, backend,
                                            progress=counter)
        with workflows.command_runner(None, workers, backend) as runner:
            outcome = workflows.certify_record(
                result.record, samples, seed, runner, counter, str(result.path or "<result>")
            )
    result.record.sections["certify"] = outcome.as_section()
    return outcome


def simulate(
    problem: Problem | PathLike,
    plan: Result | ArrayLike | PathLike | None = None,
    *,
    monte_carlo: int = 0,
    workers: int = 1,
    backend: str = "loky",
    progress: bool = False,
) -> Result:
    """Propagate one plan through the uncertain dynamics (gPC), as `motionuq simulate`
    does: plan None (the file's `controls.initial`, else the default guess), a Result (of a
    problem with the same formulation, duration and spline), control points
    (n_ctrl, n_joints) on the problem's spline (any array-like: an array, nested lists), or
    a plan file (`simulate --plan`). SpecError (key path `plan`) for a plan that is not
    one of this problem (`motionuq.commands.workflows.checked_plan`). monte_carlo: also
    sample the true dynamics that many times (`Result.monte_carlo` then holds the
    comparison). Status `simulated`."""
    monte_carlo = _count(monte_carlo, "monte_carlo", 0)
    workers = _count(workers, "workers")
    problem = _problem(problem)
    built = build(problem)
    if plan is None:
        control_points, source = initial_plan(built), workflows.plan_source(problem)
    elif isinstance(plan, Result):
        control_points = workflows.checked_plan(
            workflows.GivenPlan.of_record(plan.record), built, None, "plan"
        )
        source = str(plan.path) if plan.path else f"a Result of {plan.name}"
    elif isinstance(plan, str | os.PathLike):
        control_points = workflows.plan_from_file(Path(plan), built, "plan")
        source = workflows.plan_source(problem, Path(plan))
    else:
        control_points, source = _points(plan, built), "control points given"
    with _display(progress) as display, workflows.command_runner(
        None, workers, backend
    ) as runner:
        record = workflows.simulate_record(
            built, control_points, source, monte_carlo, display.counter("Monte Carlo samples"),
            runner,
        )
    return Result(record)


def _points(plan: ArrayLike, built: Any) -> NDArray:
    """Control points given as an array-like (n_ctrl, n_joints) on the problem's spline
    (`workflows.checked_plan`); SpecError (key path `plan`) for anything else."""
    try:
        points = np.asarray(plan, dtype=float)
    except (TypeError, ValueError) as error:
        raise SpecError(f"expected control points (an array of numbers), got "
                        f"{type(plan).__name__}: {error}", key_path="plan") from None  # fmt: skip
    return workflows.checked_plan(workflows.GivenPlan(points), built, None, "plan")


def load_result(path: PathLike) -> Result:
    """The Result of a result file (`motionuq solve`'s NAME.h5, `simulate`'s, or a saved
    one); ResultFileError if it is missing, not a result or of another format version."""
    path = Path(path)
    return Result(hdf5.read_plan(path), path)


def pareto_sweep(
    problem_or_path: Problem | PathLike,
    out_dir: PathLike,
    *,
    points: int = 11,
    method: str = "weighted",
    workers: int = 1,
    backend: str = "loky",
    progress: bool = False,
) -> ParetoSweep:
    """The Pareto sweep between effort and terminal variance, as `motionuq pareto sweep`
    runs it: `points` weighted sums (method `weighted`) or epsilon bounds on the terminal
    std (`epsilon`), written point by point into `out_dir`/NAME-pareto.h5 and resumed from
    it when called again. SpecError for a deterministic problem or an unknown method."""
    from motionuq.commands import pareto

    workers = _count(workers, "workers")
    problem = _problem(problem_or_path)
    if isinstance(points, bool) or not isinstance(points, int | np.integer) or points < 2:
        raise SpecError(f"a sweep needs at least 2 points, got {points}", key_path="points")
    with _display(progress) as display:
        path, record = pareto.sweep(
            problem, Path(out_dir), points, workers, backend,
            progress=display.counter("Pareto points"), method=method,
        )
    return ParetoSweep(path, record)

