"""The paper's three designs through `planner.plan(build(problem))`, and honest failures.

Section 6 of the paper reports three qualitative findings, which are what is checked
here (the absolute numbers depend on the obstacle, spline and grid the paper leaves
unstated; configs/paper/ fixes them):
1. the deterministic effort optimum drives the arm as close to the obstacle as possible
   (the obstacle constraint is active);
2. the uncertain effort optimum (payload U[0.5, 1.5], mean - std >= 0 constraints) costs
   more effort and keeps the arm's distribution off the obstacle;
3. the terminal-variance design has a smaller terminal tip-error std and a larger effort
   than the uncertain effort design.
A failed optimisation is a value: iteration limits and simulation errors give a status
and a message, and `motionuq solve` exits 1 and still writes the result file.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from motionuq import cli
from motionuq.errors import EXIT_NOT_CONVERGED, SimulationError
from motionuq.nlp.assemble import build, planning_problem, torque_bounds
from motionuq.nlp.forward import ForwardFormulation
from motionuq.output import hdf5
from motionuq.planning.planner import plan
from motionuq.planning.record import plan_record
from motionuq.planning.slsqp import run_slsqp
from motionuq.planning.starts import initial_plan
from motionuq.spec import Problem, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper"

FEASIBLE = 1e-6  # [m, rad]: the solver's feasibility tolerance
ACTIVE = 1e-5  # [m]: an obstacle distance this small is "touching"

runner = CliRunner()


def _solved(name: str):
    built = build(load_problem(PAPER / f"{name}.yaml"))
    outcome = plan(built)
    result = outcome.result
    record = plan_record(built, result.control_points, result.status, result.message)
    return outcome, record


@pytest.fixture(scope="module")
def deterministic():
    return _solved("deterministic")


@pytest.fixture(scope="module")
def uncertain_effort():
    return _solved("uncertain-effort")


@pytest.fixture(scope="module")
def terminal_variance():
    return _solved("terminal-variance")


def _assert_converged_and_feasible(outcome, record) -> None:
    result = outcome.result
    assert result.status == "converged", result.message
    assert result.evaluation is not None
    assert np.min(result.evaluation.inequality) >= -FEASIBLE
    assert np.max(np.abs(result.evaluation.equality)) <= FEASIBLE
    assert record.constraints["max_violation"] <= FEASIBLE
    assert record.constraints["torque_violation"] <= 1e-9  # control points are bounded
    assert np.isfinite(record.objective["effort"])


# ---------------------------------------------------------------------------- findings


def test_deterministic_design_converges_and_touches_the_obstacle(deterministic):
    outcome, record = deterministic
    _assert_converged_and_feasible(outcome, record)
    assert record.attrs["deterministic"] and record.attrs["n_b"] == 1
    # exact: n_b = 1, so the std is the square root of a sum over no coefficients, which
    # mean_std sets to 0.0 (below its floor) with no arithmetic.
    np.testing.assert_array_equal(record.tip_std, 0.0)  # exact, above
    # Active: the smallest constraint value (the obstacle's rows) sits at zero ...
    inequality = outcome.result.evaluation.inequality
    assert abs(float(np.min(inequality))) <= FEASIBLE
    # ... and the smallest link-obstacle distance over the grid is below 10 um.
    distance = record.obstacle_mean[1:]  # (n_t - 1, n_links, n_obstacles); t = 0 is fixed
    assert float(np.min(distance)) < ACTIVE
    assert float(np.min(distance)) >= -FEASIBLE
    # The terminal pose is met exactly (deterministic: the mean is the value).
    np.testing.assert_allclose(record.q_mean[-1], [-np.pi / 6, -np.pi / 6], atol=FEASIBLE)


def test_uncertain_effort_design_costs_more_and_keeps_off_the_obstacle(
    deterministic, uncertain_effort
):
    outcome, record = uncertain_effort
    _assert_converged_and_feasible(outcome, record)
    assert outcome.deterministic is not None  # warm start, paper Table 6.2
    assert outcome.deterministic.status == "converged"
    assert record.objective["effort"] > deterministic[1].objective["effort"]
    # mean - std of the distance is active, so the mean distance itself stays positive.
    assert abs(record.constraints["min_obstacle_statistic"]) <= FEASIBLE
    assert float(np.min(record.obstacle_mean[1:])) > 1e-3
    assert float(np.max(record.tip_std)) > 0.01  # a real spread, not a degenerate gPC


def test_terminal_variance_design_trades_effort_for_terminal_spread(
    uncertain_effort, terminal_variance
):
    outcome, record = terminal_variance
    _assert_converged_and_feasible(outcome, record)
    effort_record = uncertain_effort[1]
    spread = float(np.linalg.norm(record.terminal_error_std))
    effort_spread = float(np.linalg.norm(effort_record.terminal_error_std))
    assert spread < effort_spread, (spread, effort_spread)
    assert record.objective["effort"] > effort_record.objective["effort"]
    # The objective is that spread: sigma_x^2 + sigma_y^2 (SPEC, eq. 20).
    np.testing.assert_allclose(record.objective["terminal_variance"], spread**2, rtol=1e-9)
    # Not fully controllable (paper): the variance does not reach zero.
    assert spread > 0.01


# ---------------------------------------------------------------------------- failures


def _with_max_iterations(problem: Problem, n: int) -> Problem:
    solver = dataclasses.replace(problem.solver, max_iterations=n)
    return dataclasses.replace(problem, solver=solver)


def test_iteration_limit_is_reported_not_hidden():
    problem = _with_max_iterations(load_problem(PAPER / "deterministic.yaml"), 2)
    outcome = plan(build(problem))
    assert outcome.result.status in ("not-converged", "infeasible")
    assert "Iteration limit" in outcome.result.message
    # Every start tried (the rescue included) is reported with its own status.
    assert len(outcome.starts) >= 2
    assert all(s.status != "converged" for s in outcome.starts)
    assert all(s.iterations <= 2 for s in outcome.starts)


def test_cli_solve_at_iteration_limit_exits_1_and_writes_the_file(tmp_path):
    path = PAPER / "deterministic.yaml"
    result = runner.invoke(
        cli.app,
        ["solve", str(path), "-o", str(tmp_path), "--no-figures", "-q",
         "--set", "solver.max_iterations=2"],
    )  # fmt: skip
    assert result.exit_code == EXIT_NOT_CONVERGED, result.output
    written = tmp_path / "paper-deterministic.h5"
    assert written.is_file()
    record = hdf5.read_plan(written)
    assert record.status in ("not-converged", "infeasible")
    assert record.status in result.stdout
    assert "Iteration limit" in record.message
    assert record.control_points.shape == (12, 2)


class _FailingPropagation:
    """A ForwardFormulation.outputs replacement raising SimulationError for every propagation of
    more than `min_samples` samples, after `calls_before` successful ones (`install`)."""

    def __init__(self, min_samples: int = 0, calls_before: int = 0) -> None:
        self.original = ForwardFormulation.outputs
        self.min_samples = min_samples
        self.calls_before = calls_before
        self.calls = 0

    def install(self, monkeypatch: pytest.MonkeyPatch) -> _FailingPropagation:
        def outputs(propagator, control_points, with_directions=False):
            if propagator.n_samples > self.min_samples:
                self.calls += 1
                if self.calls > self.calls_before:
                    raise SimulationError("injected divergence", sample=3, time=0.75)
            return self.original(propagator, control_points, with_directions)

        monkeypatch.setattr(ForwardFormulation, "outputs", outputs)
        return self


def test_simulation_error_at_the_start_gives_failed_status(monkeypatch):
    _FailingPropagation().install(monkeypatch)
    outcome = plan(build(load_problem(PAPER / "deterministic.yaml")))
    result = outcome.result
    assert result.status == "failed"
    assert "injected divergence" in result.message and "t = 0.75 s" in result.message
    assert result.evaluation is None
    assert all(s.status == "failed" for s in outcome.starts)


def test_simulation_error_during_the_iterations_gives_failed_status(monkeypatch):
    """One SLSQP run (`solve.solve`) whose dynamics fail for good after the start and a
    few iterates succeeded: a failed result naming the error, not an exception (however
    the solver copes with the failing trial points on the way)."""
    built = build(load_problem(PAPER / "deterministic.yaml"))
    problem = planning_problem(built, deterministic=True)
    failing = _FailingPropagation(calls_before=3).install(monkeypatch)
    low, high = torque_bounds(built.problem)
    result = run_slsqp(problem, initial_plan(built), low, high, max_iterations=50)
    assert failing.calls > 4  # it did fail inside the iterations
    assert result.status == "failed"
    assert "injected divergence; sample 3; t = 0.75 s" in result.message
    assert result.evaluation is None
    assert result.control_points.shape == (12, 2)
    assert np.all(np.isfinite(result.control_points))


def test_simulation_error_in_the_uncertain_phase_gives_failed_status(monkeypatch):
    """The deterministic warm start succeeds (one sample); every propagation of the 18
    collocation samples fails."""
    _FailingPropagation(min_samples=1).install(monkeypatch)
    outcome = plan(build(load_problem(PAPER / "uncertain-effort.yaml")))
    assert outcome.deterministic is not None and outcome.deterministic.status == "converged"
    assert outcome.result.status == "failed"
    assert "injected divergence" in outcome.result.message
    phases = {s.phase for s in outcome.starts if s.status == "failed"}
    assert phases == {"uncertain"}


def test_cli_solve_with_failing_dynamics_exits_1_and_writes_failed_file(tmp_path, monkeypatch):
    _FailingPropagation(min_samples=1).install(monkeypatch)
    path = PAPER / "uncertain-effort.yaml"
    result = runner.invoke(cli.app, ["solve", str(path), "-o", str(tmp_path), "--no-figures"])
    assert result.exit_code == EXIT_NOT_CONVERGED, result.output
    written = tmp_path / "paper-uncertain-effort.h5"
    assert written.is_file(), f"no result file; output: {result.output!r}"
    record = hdf5.read_plan(written)
    assert record.status == "failed"
    assert "injected divergence" in record.message


def test_a_clipped_default_guess_is_tried_after_zero_torque():
    """The paper problem's rest-to-rest inverse dynamics exceeds +-10 N m, so its clipped
    guess is the inverse dynamics of no path: zero torque goes first. The three-link
    example's guess is within its limits and stays first."""
    from motionuq.planning.starts import inverse_dynamics_fit, start_candidates

    paper = build(load_problem(PAPER / "deterministic.yaml"))
    assert np.max(np.abs(inverse_dynamics_fit(paper))) > 10.0  # limits +-10 N m
    first_two = [label for label, _ in start_candidates(paper)[:2]]
    assert first_two == ["zero-torque", "inverse-dynamics"]
    three = build(load_problem(ROOT / "configs" / "examples" / "three-link.yaml"))
    low, high = torque_bounds(three.problem)
    fit = inverse_dynamics_fit(three)
    assert np.all((low <= fit) & (fit <= high))
    assert start_candidates(three)[0][0] == "inverse-dynamics"
