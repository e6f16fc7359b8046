"""`motionuq pareto sweep --method epsilon`: least effort under ||terminal std|| <= eps_k.

The NLP row eps - sqrt(terminal_variance) >= 0 against finite differences; the sweep on
the small paper problem (5 points): the interior points sit on their evenly spaced bounds
eps_k = s_min + lambda_k (s_max - s_min), effort rises as eps falls, one and two workers
give the same plans, a partial file is finished without touching its points; the file
(method, epsilon attrs, older files without them), the CLI (`--method bogus` is exit 2,
the figure with both methods, `show` printing eps).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from tests_support import PAPER, SMALL, small_paper_problem
from typer.testing import CliRunner

from motionuq import cli
from motionuq.commands.pareto import companion_path, sweep, sweep_figure, sweep_path
from motionuq.commands.workflows import pareto_figure
from motionuq.errors import EXIT_BAD_INPUT, EXIT_OK, SpecError
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5
from motionuq.planning.pareto import (
    PointTask,
    epsilon_bounds,
    point_problem,
    solve_point,
    sweep_weights,
    terminal_std_norm,
)
from motionuq.records import ParetoRecord

POINTS = 5
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# SLSQP ends on an active bound within its tolerance; measured |s_k - eps_k| <= 2.2e-10.
ON_BOUND = 1e-6

cli_runner = CliRunner()


def invoke(*args: object):
    return cli_runner.invoke(cli.app, [str(a) for a in args])


def _small_args(*args: object) -> list[object]:
    overrides: list[object] = []
    for override in SMALL:
        overrides += ["--set", override]
    return [*args, *overrides]


# --------------------------------------------------------------------------- the NLP row


def _row_problem(eps: float, deterministic: bool = False, margin: float = 0.0):
    built = build(point_problem(small_paper_problem()))
    return planning_problem(
        built, deterministic=deterministic, weights={"effort": 1.0}, margin=margin,
        max_terminal_std=eps,
    )


def test_terminal_std_row_gradient_matches_finite_differences():
    nlp = _row_problem(0.3)
    plan = np.random.default_rng(7).uniform(-3.0, 3.0, (8, 2))
    evaluation = nlp.evaluate(plan, with_gradient=True)
    variance = evaluation.terms["terminal_variance"]
    assert variance > 0.0
    assert evaluation.inequality[-1] == pytest.approx(0.3 - np.sqrt(variance), abs=1e-15)
    gradient = evaluation.inequality_jacobian[-1]
    h = 1e-6 * float(np.max(np.abs(plan)))
    fd = np.empty(plan.size)
    for d in range(plan.size):
        step = np.zeros(plan.size)
        step[d] = h
        up = nlp.evaluate(plan + step.reshape(plan.shape)).inequality[-1]
        down = nlp.evaluate(plan - step.reshape(plan.shape)).inequality[-1]
        fd[d] = (up - down) / (2.0 * h)
    # tests/test_gradients.py's measure: relative to the row's largest component, with
    # the rounding floor of a central difference.
    floor = 100.0 * np.finfo(float).eps * max(abs(evaluation.inequality[-1]), 1.0) / h
    assert np.max(np.abs(gradient - fd)) <= 1e-5 * np.max(np.abs(fd)) + floor
    assert np.max(np.abs(fd)) > 1e-3  # the row does depend on the plan


def test_terminal_std_row_is_one_extra_row_without_the_margin():
    plan = np.random.default_rng(8).uniform(-3.0, 3.0, (8, 2))
    plain = planning_problem(
        build(point_problem(small_paper_problem())), weights={"effort": 1.0}, margin=0.01
    ).evaluate(plan, with_gradient=True)
    bounded = _row_problem(0.3, margin=0.01).evaluate(plan, with_gradient=True)
    assert bounded.inequality.shape == (plain.inequality.size + 1,)
    np.testing.assert_array_equal(bounded.inequality[:-1], plain.inequality)
    np.testing.assert_array_equal(bounded.inequality_jacobian[:-1], plain.inequality_jacobian)
    std = np.sqrt(bounded.terms["terminal_variance"])
    assert bounded.inequality[-1] == pytest.approx(0.3 - std, abs=1e-15)  # no margin
    assert bounded.total == plain.total


def test_terminal_std_row_of_zero_variance_has_zero_gradient():
    nlp = _row_problem(0.25, deterministic=True)
    evaluation = nlp.evaluate(np.zeros((8, 2)), with_gradient=True)
    assert evaluation.terms["terminal_variance"] == 0.0
    assert evaluation.inequality[-1] == 0.25
    np.testing.assert_array_equal(evaluation.inequality_jacobian[-1], 0.0)


# --------------------------------------------------------------------------- the sweep


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The epsilon sweep of the small paper problem with one and with two workers."""
    problem = small_paper_problem()
    one = sweep(problem, tmp_path_factory.mktemp("eps1"), POINTS, workers=1, method="epsilon")
    two = sweep(problem, tmp_path_factory.mktemp("eps2"), POINTS, workers=2, method="epsilon")
    return one, two


def _norms(record: ParetoRecord) -> np.ndarray:
    return np.array([terminal_std_norm(record.points[k]) for k in range(POINTS)])


def test_interior_points_sit_on_their_evenly_spaced_bounds(swept):
    (path, record), _ = swept
    assert path.name == "paper-uncertain-effort-pareto-epsilon.h5"
    assert record.method == "epsilon"
    np.testing.assert_array_equal(record.weights, sweep_weights(POINTS))
    assert sorted(record.points) == list(range(POINTS))
    assert all(p.plan.status == "converged" for p in record.points.values())
    norms = _norms(record)
    s_max, s_min = norms[0], norms[-1]
    assert s_max > s_min
    eps = s_min + (1.0 - np.arange(POINTS) / (POINTS - 1)) * (s_max - s_min)
    np.testing.assert_allclose(eps, epsilon_bounds(record.weights, s_max, s_min), rtol=1e-15)
    assert np.isnan(record.points[0].epsilon) and np.isnan(record.points[POINTS - 1].epsilon)
    for k in range(1, POINTS - 1):
        point = record.points[k]
        assert point.weight == record.weights[k]
        assert point.epsilon == pytest.approx(eps[k], rel=1e-14)
        assert abs(norms[k] - point.epsilon) <= ON_BOUND, (k, norms[k], point.epsilon)
        constraints = point.plan.constraints
        assert constraints["max_terminal_std"] == point.epsilon
        assert abs(constraints["terminal_std_slack"]) <= ON_BOUND  # active
        assert point.plan.objective["epsilon"] == point.epsilon
    # Evenly spaced along the std, anchors included.
    np.testing.assert_allclose(np.diff(norms), -(s_max - s_min) / (POINTS - 1), atol=ON_BOUND)


def test_effort_rises_as_the_bound_falls(swept):
    (_, record), _ = swept
    efforts = np.array([record.points[k].effort for k in range(POINTS)])
    assert np.all(np.diff(efforts) > 0.0), efforts


def test_one_and_two_workers_give_the_same_plans(swept):
    (_, one), (_, two) = swept
    assert sorted(one.points) == sorted(two.points) == list(range(POINTS))
    for k in range(POINTS):
        np.testing.assert_array_equal(
            one.points[k].plan.control_points, two.points[k].plan.control_points
        )
        assert one.points[k].epsilon == two.points[k].epsilon or k in (0, POINTS - 1)


def test_an_epsilon_point_solved_alone_is_the_sweep_point(swept):
    (_, record), _ = swept
    problem = point_problem(small_paper_problem())
    effort0, variance0 = record.points[0].effort, record.points[POINTS - 1].terminal_variance
    task = PointTask(
        problem, record.weights[1], effort0, variance0, record.points[0].plan.control_points,
        record.points[1].epsilon,
    )
    np.testing.assert_array_equal(
        solve_point(task).control_points, record.points[1].plan.control_points
    )


def test_a_partial_file_is_finished_and_its_points_kept(swept, tmp_path):
    (_, full), _ = swept
    # Marked, so that a rerun that solved them again would show (copies: the fixture's
    # record is shared).
    kept = {
        k: dataclasses.replace(
            full.points[k], plan=dataclasses.replace(full.points[k].plan, message=f"kept {k}")
        )
        for k in (0, 1, POINTS - 1)
    }
    partial = ParetoRecord(full.problem_yaml, full.weights, points=kept, method="epsilon")
    path = sweep_path(tmp_path, "paper-uncertain-effort", "epsilon")
    hdf5.write_pareto(path, partial)
    _, finished = sweep(small_paper_problem(), tmp_path, POINTS, method="epsilon")
    assert sorted(finished.points) == list(range(POINTS))
    for k in range(POINTS):
        plan = finished.points[k].plan
        np.testing.assert_array_equal(plan.control_points, full.points[k].plan.control_points)
        assert (plan.message == f"kept {k}") == (k in kept)
        if k in (2, 3):  # solved by the rerun, from the kept neighbours: the same bound
            assert finished.points[k].epsilon == full.points[k].epsilon


def test_a_sweep_file_of_the_other_method_is_refused(swept, tmp_path):
    (path, record), _ = swept
    weighted = ParetoRecord(record.problem_yaml, record.weights, dict(record.points))
    hdf5.write_pareto(tmp_path / path.name, weighted)  # a weighted sweep under the name
    with pytest.raises(SpecError, match="another method") as error:
        sweep(small_paper_problem(), tmp_path, POINTS, method="epsilon")
    assert error.value.key_path == "--out"


def test_an_unknown_method_is_a_spec_error_on_method(tmp_path):
    with pytest.raises(SpecError) as error:
        sweep(small_paper_problem(), tmp_path, POINTS, method="bogus")
    assert error.value.key_path == "--method"
    assert not any(tmp_path.iterdir())


# --------------------------------------------------------------------------- the file


def test_method_and_epsilon_round_trip_and_default_in_older_files(swept, tmp_path):
    (path, record), _ = swept
    with h5py.File(path, "r") as h5:
        assert h5.attrs["method"] == "epsilon"
        assert h5["points/002"].attrs["epsilon"] == record.points[2].epsilon
        assert np.isnan(h5["points/000"].attrs["epsilon"])
    old = Path(shutil.copy(path, tmp_path / "old-pareto.h5"))
    with h5py.File(old, "r+") as h5:  # a file from before the method and epsilon attrs
        del h5.attrs["method"]
        for node in h5["points"].values():
            del node.attrs["epsilon"]
    back = hdf5.read_pareto(old)
    assert back.method == "weighted"
    assert all(np.isnan(p.epsilon) for p in back.points.values())
    assert "epsilon" not in back.points[2].plan.attrs


# --------------------------------------------------------------------------- CLI, figure


def test_cli_unknown_method_is_exit_2_naming_method(tmp_path):
    result = invoke("pareto", "sweep", PAPER, "--method", "bogus", "-o", tmp_path)
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert "--method" in result.stderr and "bogus" in result.stderr


def test_cli_epsilon_sweep_beside_the_weighted_one(tmp_path):
    args = ("pareto", "sweep", PAPER, "--points", POINTS, "-o", tmp_path, "-q")
    weighted = invoke(*_small_args(*args))
    assert weighted.exit_code == EXIT_OK, weighted.output
    weighted_path = tmp_path / "paper-uncertain-effort-pareto.h5"
    weighted_png = weighted_path.with_suffix(".png")
    lone = weighted_png.read_bytes()  # drawn when no epsilon file existed
    weighted_record = hdf5.read_pareto(weighted_path)
    assert weighted_record.method == "weighted"
    # Without an epsilon file the weighted figure is the record's figure alone.
    alone = pareto_figure(weighted_record, tmp_path / "alone.png")
    assert alone.read_bytes() == lone

    result = invoke(*_small_args(*args, "--method", "epsilon"))
    assert result.exit_code == EXIT_OK, result.output
    path = tmp_path / "paper-uncertain-effort-pareto-epsilon.h5"
    png = path.with_suffix(".png")
    assert f"wrote {path} and {png}" in result.stdout
    assert png.read_bytes().startswith(PNG_SIGNATURE)
    assert "eps [m]" in result.stdout and "std norm [m]" in result.stdout
    record = hdf5.read_pareto(path)
    assert companion_path(path, "epsilon") == weighted_path
    assert companion_path(weighted_path, "weighted") == path
    # The epsilon figure carries the weighted points: not the figure of its record alone.
    assert png.read_bytes() != pareto_figure(record, tmp_path / "e-alone.png").read_bytes()
    # And the weighted figure, redrawn now, carries the epsilon points.
    assert sweep_figure(weighted_path, weighted_record).read_bytes() != lone

    shown = invoke("show", path)
    assert shown.exit_code == EXIT_OK, shown.output
    lines = shown.stdout.splitlines()
    assert lines[0] == f"{path}: Pareto sweep (epsilon), {POINTS} of {POINTS} points solved"
    assert lines[1].split() == [
        "index", "lambda", "eps", "[m]", "effort", "terminal", "variance", "terminal",
        "error", "std", "[m]", "std", "norm", "[m]", "status",
    ]
    rows = [line.split() for line in lines[3:]]
    assert [r[0] for r in rows] == [str(k) for k in range(POINTS)]
    assert rows[0][2] == "-" and rows[-1][2] == "-"  # the anchors have no bound
    for k in range(1, POINTS - 1):
        assert float(rows[k][2]) == pytest.approx(record.points[k].epsilon, rel=1e-5)
    weighted_shown = invoke("show", weighted_path)
    assert weighted_shown.stdout.splitlines()[1].split()[:2] == ["index", "weight"]
    assert "eps [m]" not in weighted_shown.stdout
