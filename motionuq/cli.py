"""The ``motionuq`` command line: parse arguments, call one library function, print.

Exceptions become exit codes at one boundary (``_exit_codes``): SpecError and other
motionuq errors -> their ``exit_code`` (2 for bad input), anything else -> 3, Ctrl-C -> 130.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from motionuq.errors import EXIT_INTERNAL, EXIT_INTERRUPTED, MotionUQError, SpecError
from motionuq.spec import dump_problem, load_problem
from motionuq.spec.model import Problem, propagation_size

app = typer.Typer(
    name="motionuq",
    help="Motion planning of planar arms with uncertain parameters (gPC + LSCM + SLSQP).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _main() -> None:
    """Motion planning of planar arms with uncertain parameters (gPC + LSCM + SLSQP)."""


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
        typer.echo(summary_line(problem))


def main() -> None:
    """Entry point of the ``motionuq`` script."""
    app()
