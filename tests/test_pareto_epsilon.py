"""`motionuq pareto sweep --method epsilon`: least effort under ||terminal std|| <= eps_k.

The NLP row eps - sqrt(terminal_variance) >= 0 against finite differences; the sweep on
the small paper problem (5 points): the interior points sit on their evenly spaced bounds
eps_k = s_min + lambda_k (s_max - s_min), effort rises as eps falls, one and two workers
give the same plans, a partial file is finished without touching its points; the file
(method, epsilon attrs, older files without them), the CLI (`--method bogus` is exit 2,
the figure with both methods, `show` printing eps).

The std norms s_k and the bounds eps_k are computed here, not read from the record nor
built by the code's formula: each point's plan is integrated on the true dynamics
(`tests/arm_reference.py`: the closed-form two-link arm, scipy's solve_ivp) at the gPC's
collocation payloads, the terminal tip is fitted by a least-squares Legendre expansion
written here (the surrogate the NLP row constrains), and eps_k follows docs/method.md's
definition from the two anchors' s.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from arm_reference import Arm, clamped_spline, open_loop_states
from tests_support import PAPER, SMALL, rounding_tolerance, small_paper_problem
from typer.testing import CliRunner

from motionuq import cli
from motionuq.commands.pareto import companion_path, sweep, sweep_path
from motionuq.commands.workflows import pareto_figure
from motionuq.errors import EXIT_BAD_INPUT, EXIT_OK, SpecError
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5
from motionuq.planning.pareto import PointTask, point_problem, solve_point
from motionuq.planning.slsqp import FEASIBILITY_TOLERANCE
from motionuq.records import ParetoRecord

POINTS = 5
# lambda_k = 1 - k / (K - 1) at K = 5: dyadic, exact in floating point.
LAMBDAS = [1.0, 0.75, 0.5, 0.25, 0.0]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# A converged point keeps every row within the product's feasibility tolerance (status
# `converged` = SLSQP success and max violation <= FEASIBILITY_TOLERANCE, 1e-6 m,
# motionuq/planning/slsqp.py): s_k <= eps_k + FEASIBILITY_TOLERANCE on the surrogate. The
# other side, s_k >= eps_k - FEASIBILITY_TOLERANCE, is the claim that the bound is active
# (the least effort sits on it), held to the same resolution as a requirement: SLSQP's
# stopping rule (|f - f0| < ftol or |step| < ftol, violation < ftol) bounds no slack.
ON_BOUND = FEASIBILITY_TOLERANCE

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
    # eps - sqrt(variance): a square root and a difference of operands of size <= 1 m.
    row_tol = rounding_tolerance(max(0.3, np.sqrt(variance)), 8)
    assert evaluation.inequality[-1] == pytest.approx(0.3 - np.sqrt(variance), abs=row_tol)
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
    # identity: the same rows of the same plan by the same code path, one row appended.
    np.testing.assert_array_equal(bounded.inequality[:-1], plain.inequality)  # identity, above
    np.testing.assert_array_equal(bounded.inequality_jacobian[:-1], plain.inequality_jacobian)
    std = np.sqrt(bounded.terms["terminal_variance"])
    row_tol = rounding_tolerance(max(0.3, std), 8)  # as above
    assert bounded.inequality[-1] == pytest.approx(0.3 - std, abs=row_tol)  # no margin
    assert bounded.total == plain.total  # identity: the same objective terms


def test_terminal_std_row_of_zero_variance_has_zero_gradient():
    nlp = _row_problem(0.25, deterministic=True)
    evaluation = nlp.evaluate(np.zeros((8, 2)), with_gradient=True)
    assert evaluation.terms["terminal_variance"] == 0.0
    assert evaluation.inequality[-1] == 0.25
    # exact: a deterministic problem's variance is the literal 0, its gradient zeros.
    np.testing.assert_array_equal(evaluation.inequality_jacobian[-1], 0.0)  # exact, above


# --------------------------------------------------------------------------- the sweep


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The epsilon sweep of the small paper problem with one and with two workers."""
    problem = small_paper_problem()
    one = sweep(problem, tmp_path_factory.mktemp("eps1"), POINTS, workers=1, method="epsilon")
    two = sweep(problem, tmp_path_factory.mktemp("eps2"), POINTS, workers=2, method="epsilon")
    return one, two


def _true_std_norm(plan) -> tuple[float, float]:
    """||sigma_e(t_f)|| [m] of a point as the NLP row sees it, computed here, and a bound on
    how far the planner's own number may be from it.

    The surrogate: the plan's torque spline drives the true arm (closed form, solve_ivp)
    from q0 at every collocation payload m_k = 1 + 0.5 xi_k (U[0.5, 1.5] kg on the gPC's
    nodes xi_k, inputs); the tips at t_f are fitted by weighted least squares on the
    orthonormal Legendre basis sqrt(2j + 1) P_j(xi), j <= 2 (order 2); the std of each
    coordinate is the root sum of squares of its non-constant coefficients.

    The bound: the planner's fixed-step states differ from the true ones by its record's
    replay_state_error (the reference: DOP853 at rtol 1e-10), whose own error is estimated
    by two runs here (rtol 1e-10, 1e-12); the tip moves by at most (l1 + l2) + l2 = 3 m per
    rad; a fit moves by at most its pseudo-inverse's norm times the data's 2-norm."""
    built = build(point_problem(small_paper_problem()))
    fit = built.gpc.fit
    xi = fit.nodes[:, 0]
    weights = np.full(len(xi), 1.0 / len(xi)) if fit.weights is None else fit.weights
    arm = Arm(payload=1.0 + 0.5 * xi)
    torque = clamped_spline(built.duration, 3, plan.control_points)
    q0, end = np.full(2, np.pi / 6), np.array([built.duration])
    tight, loose = (open_loop_states(arm, torque, q0, np.zeros(2), end, len(xi), rtol)[:, -1]
                    for rtol in (1e-12, 1e-10))  # fmt: skip
    tip = arm.joints(tight[:, :2])[:, -1]  # (n_cp, 2)
    design = np.polynomial.legendre.legvander(xi, 2) * np.sqrt(2 * np.arange(3) + 1)
    root = np.sqrt(weights)[:, None]
    pseudo_inverse = np.linalg.pinv(root * design) * root.T  # (n_b, n_cp)
    coefficients = pseudo_inverse @ tip  # (n_b, 2)
    norm = float(np.linalg.norm(np.sqrt(np.sum(coefficients[1:] ** 2, axis=0))))
    state_error = plan.attrs["replay_state_error"] + np.max(np.abs(tight - loose))
    tip_error = 3.0 * state_error * np.sqrt(len(xi))  # 2-norm over the nodes
    bound = np.sqrt(2) * np.linalg.norm(pseudo_inverse[1:], 2) * tip_error
    return norm, float(bound + rounding_tolerance(norm, 100))


def test_interior_points_sit_on_their_evenly_spaced_bounds(swept):
    """s_k computed here (`_true_std_norm`), eps_k = s_min + lambda_k (s_max - s_min) from
    the anchors' s (docs/method.md): each interior point ends on its bound, its stored
    bound is that eps_k, and the points are evenly spaced along the std."""
    (path, record), _ = swept
    assert path.name == "paper-uncertain-effort-pareto-epsilon.h5"
    assert record.method == "epsilon"
    # exact: the weights are the dyadic lambda_k.
    np.testing.assert_array_equal(record.weights, LAMBDAS)  # exact, above
    assert sorted(record.points) == list(range(POINTS))
    assert all(p.plan.status == "converged" for p in record.points.values())
    found = [_true_std_norm(record.points[k].plan) for k in range(POINTS)]
    norms, bounds = np.array([f[0] for f in found]), np.array([f[1] for f in found])
    s_max, s_min = norms[0], norms[-1]
    assert s_max - s_min > 100 * ON_BOUND  # a front, not a point
    eps = s_min + np.array(LAMBDAS) * (s_max - s_min)
    eps_bound = bounds[0] + bounds[-1]  # how far the planner's eps_k may be from these
    assert np.isnan(record.points[0].epsilon) and np.isnan(record.points[POINTS - 1].epsilon)
    for k in range(1, POINTS - 1):
        point = record.points[k]
        assert point.weight == LAMBDAS[k]  # exact: a dyadic literal
        assert abs(point.epsilon - eps[k]) <= eps_bound, (k, point.epsilon, eps[k])
        # On its bound: the std computed here is the bound computed here.
        assert abs(norms[k] - eps[k]) <= ON_BOUND + bounds[k] + eps_bound, (k, norms[k], eps[k])
        constraints = point.plan.constraints
        assert constraints["max_terminal_std"] == point.epsilon  # identity: stored as given
        assert abs(constraints["terminal_std_slack"]) <= ON_BOUND  # active
        assert point.plan.objective["epsilon"] == point.epsilon  # identity: stored as given
    # Evenly spaced along the std, anchors included.
    spacing_bound = ON_BOUND + 2 * np.max(bounds) + eps_bound
    np.testing.assert_allclose(np.diff(norms), -(s_max - s_min) / (POINTS - 1), rtol=0,
                               atol=spacing_bound)  # fmt: skip


def test_effort_rises_as_the_bound_falls(swept):
    (_, record), _ = swept
    efforts = np.array([record.points[k].effort for k in range(POINTS)])
    assert np.all(np.diff(efforts) > 0.0), efforts


def test_one_and_two_workers_give_the_same_plans(swept):
    (_, one), (_, two) = swept
    assert sorted(one.points) == sorted(two.points) == list(range(POINTS))
    for k in range(POINTS):
        # identity: the same solves split over two processes vs one.
        np.testing.assert_array_equal(  # identity, above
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
    # identity: a rerun of the same point's solve from the same inputs.
    np.testing.assert_array_equal(  # identity, above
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
        # identity: kept points read back from the file, the others a rerun of the same
        # solves from the same neighbours.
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
    assert alone.read_bytes() == lone  # identity: the same figure code on the same record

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
    # What each sweep's figure draws of the other (its companion's points, by data and by
    # pixels) is checked in tests/test_pareto_figure.py, through the same sweep_figure.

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
