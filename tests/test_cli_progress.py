"""Progress bars of the long commands (`motionuq.progress`, wired in `motionuq.cli`).

The display is drawn on a forced-terminal rich Console writing into a StringIO (no colour,
so the text can be searched). Through the CLI, `progress.stderr_is_terminal` and
`progress.stderr_console` are patched to pretend stderr is a terminal: with `--quiet`, or
without the patch (typer's CliRunner gives no terminal), nothing at all is drawn and stdout
is the same.
"""

from __future__ import annotations

import io
import time
from pathlib import Path

import pytest
from rich.console import Console
from typer.testing import CliRunner

from motionuq import cli, progress
from motionuq.commands import workflows
from motionuq.output import report

ROOT = Path(__file__).resolve().parents[1]
UNCERTAIN = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
CLEAR_LINE = "\x1b[2K"

runner = CliRunner()


def invoke(*args: object):
    return runner.invoke(cli.app, [str(a) for a in args])


def terminal() -> tuple[Console, io.StringIO]:
    buffer = io.StringIO()
    return Console(file=buffer, force_terminal=True, width=150, color_system=None), buffer


@pytest.fixture
def drawn(monkeypatch):
    """What the CLI's progress display draws, with stderr taken for a terminal."""
    console, buffer = terminal()
    monkeypatch.setattr(progress, "stderr_is_terminal", lambda: True)
    monkeypatch.setattr(progress, "stderr_console", lambda: console)
    return buffer


@pytest.fixture
def drawn_no_tty(monkeypatch):
    """The same console, but stderr left as CliRunner gives it (no terminal)."""
    console, buffer = terminal()
    monkeypatch.setattr(progress, "stderr_console", lambda: console)
    return buffer


SOLVER_INFO = {
    "label": "deterministic:zero-torque",
    "iteration": 7,
    "objective": 1.23456789,
    "violation": 0.00125,
}


# ---------------------------------------------------------------------------- the display


def test_counter_draws_description_and_counts():
    console, buffer = terminal()
    with progress.Display(console) as display:
        update = display.counter("Monte Carlo samples")
        update(0, 10)
        update(3, 10)
    text = buffer.getvalue()
    assert "Monte Carlo samples" in text
    assert "3/10" in text
    assert "0:00:00" in text  # elapsed
    assert text.rstrip().endswith(CLEAR_LINE)  # stopped and its line cleared


def test_solver_draws_label_iteration_objective_violation():
    console, buffer = terminal()
    with progress.Display(console) as display:
        display.solver(SOLVER_INFO)
    text = buffer.getvalue()
    assert "deterministic:zero-torque iteration 7: objective 1.23457, violation 0.00125" in text
    assert "/" not in text.split("violation")[1]  # no count: open-ended
    assert text.rstrip().endswith(CLEAR_LINE)


def test_solver_line_is_rewritten_at_most_ten_times_a_second():
    console, buffer = terminal()
    with progress.Display(console) as display:
        display.solver(SOLVER_INFO)
        display.solver({**SOLVER_INFO, "iteration": 8})  # too soon: not shown
        time.sleep(1.5 * progress.SOLVER_INTERVAL)
        display.solver({**SOLVER_INFO, "iteration": 9})
    text = buffer.getvalue()
    assert "iteration 8" not in text
    assert "iteration 9" in text


def test_spinner_draws_its_description():
    console, buffer = terminal()
    with progress.Display(console) as display:
        display.spinner("certifying 50 random systems and the support grid")
    assert "certifying 50 random systems and the support grid" in buffer.getvalue()


def test_bars_stop_on_an_error_and_later_updates_are_ignored():
    console, buffer = terminal()
    display = progress.Display(console)
    update = display.counter("Pareto points")
    with pytest.raises(RuntimeError), display:
        update(1, 4)
        raise RuntimeError("boom")
    stopped = buffer.getvalue()
    assert "1/4" in stopped and stopped.rstrip().endswith(CLEAR_LINE)
    update(2, 4)
    display.solver(SOLVER_INFO)
    assert buffer.getvalue() == stopped


def test_quiet_or_no_terminal_draws_nothing(monkeypatch):
    console, buffer = terminal()
    monkeypatch.setattr(progress, "stderr_console", lambda: console)
    monkeypatch.setattr(progress, "stderr_is_terminal", lambda: True)
    with progress.for_command(quiet=True) as display:
        display.counter("Monte Carlo samples")(1, 2)
        display.solver(SOLVER_INFO)
        display.spinner("certifying")
    monkeypatch.setattr(progress, "stderr_is_terminal", lambda: False)
    with progress.for_command(quiet=False) as display:
        display.counter("Monte Carlo samples")(1, 2)
        display.solver(SOLVER_INFO)
    assert buffer.getvalue() == ""


def test_stderr_is_terminal_follows_sys_stderr(monkeypatch):
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert not progress.stderr_is_terminal()
    assert not progress.for_command(quiet=False).enabled


# ---------------------------------------------------------------------------- the commands


def simulate_args(out: Path) -> list[object]:
    return ["simulate", UNCERTAIN, "-o", out, "--no-figures", "--monte-carlo", 20]


def test_simulate_monte_carlo_bar_then_the_same_summary(drawn, tmp_path):
    shown = invoke(*simulate_args(tmp_path))
    assert shown.exit_code == 0, shown.output
    text = drawn.getvalue()
    assert "Monte Carlo samples" in text and "20/20" in text
    assert text.rstrip().endswith(CLEAR_LINE)
    assert shown.stderr == ""  # the bars went to the (patched) console only
    assert "gPC vs Monte Carlo" in shown.stdout

    drawn.seek(0)
    drawn.truncate()
    quiet = invoke(*simulate_args(tmp_path), "--quiet")
    assert quiet.exit_code == 0, quiet.output
    assert drawn.getvalue() == ""
    assert quiet.stdout == shown.stdout and quiet.stderr == ""


def test_simulate_without_a_terminal_draws_nothing(drawn_no_tty, tmp_path):
    result = invoke(*simulate_args(tmp_path))
    assert result.exit_code == 0, result.output
    assert drawn_no_tty.getvalue() == ""
    assert result.stderr == ""
    assert "gPC vs Monte Carlo" in result.stdout


def fake_solve(tmp_path: Path):
    """workflows.solve as the CLI sees it: solver callbacks, then a record (a simulated
    plan, so that no optimisation runs here)."""
    real_simulate = workflows.simulate

    def solve(problem_path, out_dir, overrides=(), figures=True, progress=None, problem=None,
              runner=None):
        for k in range(3):
            if progress is not None:
                progress({**SOLVER_INFO, "iteration": k + 1})
        return real_simulate(problem_path, tmp_path / "sim", figures=False)

    return solve


def test_solve_shows_the_solver_line_then_the_summary(drawn, monkeypatch, tmp_path):
    monkeypatch.setattr(workflows, "solve", fake_solve(tmp_path))
    result = invoke("solve", UNCERTAIN, "-o", tmp_path, "--no-figures")
    assert result.exit_code == 0, result.output
    text = drawn.getvalue()
    assert "deterministic:zero-torque iteration 1: objective 1.23457" in text
    assert text.rstrip().endswith(CLEAR_LINE)
    assert f"{UNCERTAIN}: simulated; wrote" in result.stdout

    drawn.seek(0)
    drawn.truncate()
    quiet = invoke("solve", UNCERTAIN, "-o", tmp_path, "--no-figures", "-q")
    assert quiet.exit_code == 0, quiet.output
    assert drawn.getvalue() == ""
    assert quiet.stdout == result.stdout


class FakeSummary(dict):
    """A certify summary as the CLI reads it (a dict, or `.as_section()` of a result)."""

    def as_section(self) -> dict:
        return dict(self)


def fake_certify_table(summary: dict) -> str:
    return f"certified {summary['systems']} systems"


def test_certify_shows_counts(drawn, monkeypatch, tmp_path):
    """workflows.certify_result reports the systems checked: a count bar."""

    def counting(result, samples, seed, workers, backend, scheduler, progress=None):
        for done in range(0, 61, 20):
            progress(done, 60)
        return FakeSummary(systems=60)

    monkeypatch.setattr(workflows, "certify_result", counting)
    monkeypatch.setattr(report, "certify_table", fake_certify_table)
    result = invoke("certify", tmp_path / "plan.h5", "--samples", 50)
    assert result.exit_code == 0, result.output
    text = drawn.getvalue()
    assert "certified systems" in text and "60/60" in text
    assert text.rstrip().endswith(CLEAR_LINE)
    assert result.stdout.endswith("certified 60 systems\n")

    drawn.seek(0)
    drawn.truncate()
    quiet = invoke("certify", tmp_path / "plan.h5", "--samples", 50, "--quiet")
    assert quiet.exit_code == 0 and drawn.getvalue() == ""
    assert quiet.stdout == result.stdout


def test_certify_counts_every_system_of_a_real_certification(tmp_path) -> None:
    """The library's own count: certify calls progress with the systems checked, in
    chunk order, ending at the total."""
    from tests_support import PAPER, SMALL

    from motionuq.checks.certify import certify
    from motionuq.nlp.assemble import build
    from motionuq.planning.starts import initial_plan
    from motionuq.spec import load_problem

    built = build(load_problem(PAPER, overrides=SMALL))
    calls: list[tuple[int, int]] = []
    result = certify(built, initial_plan(built), 300, progress=lambda d, t: calls.append((d, t)))
    assert calls[-1] == (result.systems, result.systems)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_an_error_stops_the_bar_before_the_message(drawn, monkeypatch, tmp_path):
    def failing(result, samples, seed, workers, backend, scheduler, progress=None):
        progress(1, 3)
        raise RuntimeError("boom")

    monkeypatch.setattr(workflows, "certify_result", failing)
    result = invoke("certify", tmp_path / "plan.h5")
    assert result.exit_code == 3
    assert "internal error: RuntimeError: boom" in result.stderr
    text = drawn.getvalue()
    assert "1/3" in text and text.rstrip().endswith(CLEAR_LINE)
