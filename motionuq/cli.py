"""The ``motionuq`` command line: parse arguments, call one library function, print.

Exceptions become exit codes at one boundary (``_exit_codes``): SpecError and other
motionuq errors -> their ``exit_code`` (2 for bad input), anything else -> 3, Ctrl-C -> 130.
"""

from __future__ import annotations

import contextlib
import json
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from motionuq import progress as progress_display
from motionuq.commands import batch, workflows
from motionuq.errors import EXIT_INTERNAL, EXIT_INTERRUPTED, MotionUQError, SpecError
from motionuq.output import hdf5, report
from motionuq.records import ParetoRecord
from motionuq.spec import Problem, dump_problem, load_problem, propagation_size
from motionuq.version import __version__

HELP = (
    "Motion planning of robot manipulators with uncertain parameters: planar arms and "
    "URDF robots (Pinocchio), torque or joint-path plans, open loop or PD-tracked "
    "(gPC + LSCM + SLSQP, certified on the true dynamics)."
)

app = typer.Typer(
    name="motionuq",
    help=HELP,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"motionuq {__version__}")
        raise typer.Exit(0)


@app.callback(help=HELP)
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", is_eager=True,
            callback=_print_version,
        ),
    ] = False,
) -> None:
    """The `motionuq` command (HELP)."""


def _fail(message: str, code: int) -> typer.Exit:
    typer.echo(message, err=True)
    return typer.Exit(code)


@contextlib.contextmanager
def _exit_codes() -> Iterator[None]:
    """Turn exceptions into a one-line message on stderr and an exit code (no traceback)."""
    try:
        yield
    except (typer.Exit, typer.Abort):
        raise
    except SpecError as error:
        for each in getattr(error, "errors", (error,)):
            typer.echo(str(each), err=True)
        raise typer.Exit(error.exit_code) from None
    except MotionUQError as error:
        raise _fail(str(error), error.exit_code) from None
    except KeyboardInterrupt:
        raise _fail("interrupted", EXIT_INTERRUPTED) from None
    except Exception as error:
        raise _fail(f"internal error: {type(error).__name__}: {error}", EXIT_INTERNAL) from None


def summary_line(problem: Problem) -> str:
    """One line: joints, uncertain parameters, basis size n_b and collocation points n_cp."""
    n_b, n_cp = propagation_size(problem)
    if problem.uncertainty is not None and problem.is_uncertain:
        uncertainty = problem.uncertainty
        names = ", ".join(f"{p.path} ({p.distribution})" for p in uncertainty.parameters)
        truncated = uncertainty.truncation.q_norm < 1.0 or (
            uncertainty.truncation.max_interaction is not None
        )
        size = f"n_b {'<=' if truncated else '='} {n_b}, n_cp {'<=' if truncated else '='} {n_cp}"
    else:
        names = "none"
        size = f"n_b = {n_b}, n_cp = {n_cp}"
    return f"# ok: n_joints = {problem.n_joints}; uncertain parameters: {names}; {size}"


def target_line(problem: Problem) -> str | None:
    """One line for a qf resolved from ``task.target``: the angles, the residuals and the
    seed of the inverse kinematics that found them; None without a target."""
    task = problem.task
    resolution = task.resolution
    if resolution is None:
        return None
    angles = ", ".join(f"{value:.6g}" for value in task.qf)
    if resolution.seed is None:
        found = "given as task.target.qf (checked against the target, not searched)"
    else:
        start = "q0" if resolution.seed == 0 else "a random start"
        found = f"from seed {resolution.seed} ({start}) of {resolution.seeds}"
    residual = f"{resolution.position_residual:.3g} m"
    if resolution.orientation_residual is not None:
        residual += f", {resolution.orientation_residual:.3g} rad"
    return f"# target: qf = [{angles}] rad, {found}; residual {residual}"


@app.command()
def validate(
    file: Annotated[Path, typer.Argument(help="Problem file (YAML).", show_default=False)],
    override: Annotated[
        list[str] | None,
        typer.Option(
            "--set",
            "-s",
            help="Override a value before validation, KEY.PATH=VALUE (YAML), e.g. "
            "uncertainty.order=3; repeatable.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Check a problem file; print the resolved problem (defaults filled in) or every error."""
    with _exit_codes():
        problem = load_problem(file, overrides=override or ())
        typer.echo(dump_problem(problem), nl=False)
        line = target_line(problem)
        if line is not None:
            typer.echo(line)
        typer.echo(summary_line(problem))


# ---------------------------------------------------------------------------- output


def _echo_json(value: object) -> None:
    typer.echo(json.dumps(report.to_jsonable(value), indent=2))


OutDir = Annotated[Path, typer.Option("--out", "-o", help="Output folder.")]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="No progress display.")]
AsJson = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
Overrides = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        "-s",
        help="Override KEY.PATH=VALUE in every problem; repeatable.",
        show_default=False,
    ),
]
Workers = Annotated[
    int,
    typer.Option(
        "--workers", "-w", min=1,
        help="Parallel workers (batches, sweeps, certification, Monte Carlo; one expensive "
        "solve also splits its collocation systems over them). Same numbers for any N.",
    ),
]
Backend = Annotated[
    str, typer.Option("--backend", help="Parallel backend: loky, threading, dask, serial.")
]
Scheduler = Annotated[
    str | None, typer.Option("--scheduler", help="dask scheduler address (backend dask).")
]
NoFigures = Annotated[bool, typer.Option("--no-figures", help="Do not draw figures.")]


# ---------------------------------------------------------------------------- commands


@app.command()
def simulate(
    file: Annotated[Path, typer.Argument(help="Problem file (YAML).", show_default=False)],
    plan: Annotated[
        Path | None,
        typer.Option(
            "--plan",
            help="Plan to propagate: an HDF5 file with /solution/control_points and "
            "/solution/knots (a result file, or any tool's), control points as .npy/.csv, "
            "or a `motionuq export` (.csv, .json, .npz) of a plan of this problem.",
        ),
    ] = None,
    monte_carlo: Annotated[
        int, typer.Option("--monte-carlo", min=0, help="Also sample the true model N times.")
    ] = 0,
    out: OutDir = Path("results"),
    override: Overrides = None,
    workers: Workers = 1,
    backend: Backend = "loky",
    scheduler: Scheduler = None,
    no_figures: NoFigures = False,
    quiet: Quiet = False,
    as_json: AsJson = False,
) -> None:
    """Propagate one plan through the uncertain dynamics (gPC), optionally against MC."""
    with _exit_codes():
        with progress_display.for_command(quiet) as progress:
            output = workflows.simulate(
                file,
                out,
                plan,
                monte_carlo,
                tuple(override or ()),
                figures=not no_figures,
                progress=progress.counter("Monte Carlo samples"),
                workers=workers,
                backend=backend,
                scheduler=scheduler,
            )
        record = output.record
        if as_json:
            _echo_json(report.plan_summary_dict(record, str(output.result_path)))
        else:
            typer.echo(f"{record.message}; wrote {output.result_path}")
            typer.echo(report.tip_table(record))
            for warning in report.loo_warnings(record):
                typer.echo(f"warning: {warning}")
            if "monte_carlo" in record.sections:
                typer.echo("\ngPC vs Monte Carlo (true dynamics):")
                typer.echo(report.monte_carlo_table(record.sections["monte_carlo"]))


@app.command()
def solve(
    files: Annotated[list[Path], typer.Argument(help="Problem files (YAML).", show_default=False)],
    out: OutDir = Path("results"),
    override: Overrides = None,
    workers: Workers = 1,
    backend: Backend = "loky",
    scheduler: Scheduler = None,
    no_figures: NoFigures = False,
    quiet: Quiet = False,
    as_json: AsJson = False,
) -> None:
    """Solve one or more problems; write NAME.h5, figures and print a summary each."""
    with _exit_codes():
        overrides = tuple(override or ())
        if not quiet and not as_json:
            for file in files:
                typer.echo(f"{file}: {summary_line(load_problem(file, overrides))[2:]}", err=True)
        if len(files) == 1:
            # One file: --workers splits an expensive batch's motion and a worst-case or
            # chance design's certification (the same numbers on any number of workers).
            with progress_display.for_command(quiet) as progress, workflows.command_runner(
                None, workers, backend, scheduler
            ) as runner:
                output = workflows.solve(
                    files[0], out, overrides, figures=not no_figures, progress=progress.solver,
                    runner=runner,
                )
            record = output.record
            if as_json:
                _echo_json(report.plan_summary_dict(record, str(output.result_path)))
            else:
                typer.echo(f"{files[0]}: {record.status}; wrote {output.result_path}")
                typer.echo(report.plan_summary(record))
            raise typer.Exit(0 if output.ok else 1)
        summary = batch.solve_batch(
            files, out, overrides, workers, backend, scheduler, figures=not no_figures
        )
        if as_json:
            _echo_json(summary)
        else:
            typer.echo(report.batch_table(summary))
        raise typer.Exit(
            0 if all(item["status"] == "converged" for item in summary["problems"]) else 1
        )


@app.command()
def certify(
    result: Annotated[Path, typer.Argument(help="Result file (HDF5).", show_default=False)],
    samples: Annotated[
        int | None,
        typer.Option(
            "--samples", "-n", min=1,
            help="Random systems (default: 2000; a chance design: 100 / (1 - p)).",
            show_default=False,
        ),
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed (default: the problem's).")
    ] = None,
    workers: Workers = 1,
    backend: Backend = "loky",
    scheduler: Scheduler = None,
    quiet: Quiet = False,
    as_json: AsJson = False,
) -> None:
    """Replay a solved plan through the true dynamics over the whole input support."""
    with _exit_codes():
        with progress_display.for_command(quiet) as progress:
            summary = workflows.certify_result(
                result, samples, seed, workers, backend, scheduler,
                progress=progress.counter("certified systems"),
            )
        if as_json:
            _echo_json(summary.as_section())
        else:
            typer.echo(f"{result}: certification on the true dynamics (written into the file)")
            typer.echo(report.certify_table(summary.as_section()))


@app.command()
def show(
    result: Annotated[Path, typer.Argument(help="Result or sweep file.", show_default=False)],
    as_json: AsJson = False,
) -> None:
    """Print the summary of a result or sweep file."""
    with _exit_codes():
        record = hdf5.read_any(result)
        if isinstance(record, ParetoRecord):
            rows = report.pareto_summary_rows(record)
            if as_json:
                points = [list(r) for r in rows]
                _echo_json({"file": str(result), "method": record.method, "points": points})
            else:
                method = "" if record.method == "weighted" else f" ({record.method})"
                typer.echo(
                    f"{result}: Pareto sweep{method}, {len(record.points)} of "
                    f"{len(record.weights)} points solved"
                )
                typer.echo(report.table(rows, report.pareto_summary_columns(record)))
        elif as_json:
            _echo_json(report.plan_summary_dict(record, str(result)))
        else:
            typer.echo(f"{result}:")
            typer.echo(report.plan_summary(record))


@app.command("export")
def export_command(
    result: Annotated[Path, typer.Argument(help="Result file (HDF5).", show_default=False)],
    rate: Annotated[
        float, typer.Option("--rate", help="Samples per second [Hz]; its period must divide "
                            "the duration.")
    ] = 1000.0,
    fmt: Annotated[
        str | None,
        typer.Option("--format", "-f", help="csv, json (ROS JointTrajectory) or npz "
                     "(default: -o's suffix, else csv).", show_default=False),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output file, its suffix the format (default: "
                     "RESULT with the format's suffix; a folder: FOLDER/RESULT.FMT).",
                     show_default=False),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Export a plan that is not converged (the header "
                           "says so).")
    ] = False,
) -> None:
    """Sample a result's plan at a controller's rate (CSV, ROS JSON or NPZ)."""
    with _exit_codes():
        from motionuq.commands import export

        output = export.export(result, rate, fmt, out, force)
        header = output.plan.header
        forced = f" (forced: status {header.status})" if header.forced else ""
        typer.echo(
            f"wrote {output.path}: {header.samples} samples at {header.rate_hz:g} Hz of "
            f"{len(output.plan.joint_names)} joints{forced}"
        )


@app.command("table")
def table_command(
    sources: Annotated[
        list[Path],
        typer.Argument(help="Result files or folders (searched for *.h5).", show_default=False),
    ],
    fmt: Annotated[
        str | None,
        typer.Option("--format", "-f", help="csv or json (default: -o's suffix, else csv).",
                     show_default=False),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", "-o", help="Output file, its suffix the format (default: "
                     "print; a folder: FOLDER/table.FMT).", show_default=False),
    ] = None,
) -> None:
    """One row per result file or sweep point: a study as a table (CSV or JSON)."""
    with _exit_codes():
        from motionuq.commands import table

        output = table.table(sources, fmt, out)
        for _path, reason in output.skipped:
            typer.echo(f"warning: skipped: {reason}", err=True)
        if output.path is not None:
            typer.echo(f"wrote {output.path}: {len(output.rows)} rows")
        else:
            typer.echo(output.text, nl=False)


pareto_app = typer.Typer(
    help="Pareto studies between effort and terminal variance.", no_args_is_help=True
)
app.add_typer(pareto_app, name="pareto")


@pareto_app.command("sweep")
def pareto_sweep(
    file: Annotated[Path, typer.Argument(help="Problem file (YAML).", show_default=False)],
    points: Annotated[int, typer.Option("--points", "-k", min=2, help="Number of points.")] = 11,
    method: Annotated[
        str,
        typer.Option(
            "--method",
            help="weighted: sum of effort and terminal variance, evenly spaced weights "
            "(NAME-pareto.h5); epsilon: least effort under terminal std <= eps, evenly "
            "spaced eps between the anchors (NAME-pareto-epsilon.h5).",
        ),
    ] = "weighted",
    workers: Workers = 1,
    backend: Backend = "loky",
    scheduler: Scheduler = None,
    out: OutDir = Path("results"),
    override: Overrides = None,
    no_figures: NoFigures = False,
    quiet: Quiet = False,
    as_json: AsJson = False,
) -> None:
    """Sweep between effort and terminal variance (weighted sums, or an epsilon
    constraint on the terminal std); resumable (rerun to finish)."""
    with _exit_codes():
        from motionuq.commands import pareto

        problem = load_problem(file, overrides=override or ())
        with progress_display.for_command(quiet) as progress:
            path, record = pareto.sweep(
                problem,
                out,
                points,
                workers,
                backend,
                scheduler,
                progress=progress.counter("Pareto points"),
                method=method,
            )
        figure = None
        if not no_figures:
            figure = pareto.sweep_figure(path, record)
        rows = report.pareto_summary_rows(record)
        if as_json:
            _echo_json(
                {
                    "file": str(path),
                    "figure": str(figure) if figure else None,
                    "points": [list(r) for r in rows],
                }
            )
        else:
            typer.echo(f"wrote {path}" + (f" and {figure}" if figure else ""))
            typer.echo(report.table(rows, report.pareto_summary_columns(record)))
        converged = all(p.plan.status == "converged" for p in record.points.values())
        raise typer.Exit(0 if converged else 1)


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def main() -> None:
    """Entry point of the ``motionuq`` script (SIGTERM is handled like Ctrl-C: exit 130)."""
    signal.signal(signal.SIGTERM, _terminate)
    app()


if __name__ == "__main__":  # python -m motionuq.cli, as python -m motionuq
    main()
