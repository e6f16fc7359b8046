"""The inverse formulation (`formulation: inverse`): a planned joint path, uncertain torques.

End conditions exact by construction; with only the payload mass uncertain the torques
are affine in it, so an order-1 gPC is exact (held to Gauss quadrature of the true inverse
dynamics); exact gradients of the effort and the torque-limit rows; a solve of the paper
problem; bad input. The references are independent of the code under test
(`tests/arm_reference.py`): scipy's BSpline on a knot vector written from its definition,
the textbook two-link inverse dynamics in closed form.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from arm_reference import Arm, clamped_spline
from scipy.interpolate import BSpline
from tests_support import rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.commands import workflows
from motionuq.nlp.assemble import build, planning_problem
from motionuq.nlp.inverse import InverseFormulation, end_control_points
from motionuq.nlp.splines import ClampedSpline
from motionuq.output import hdf5
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem
from motionuq.uq.quadrature import tensor_gauss

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
INVERSE = ("formulation=inverse",)


def _built(*overrides: str):
    return build(load_problem(PAPER, (*INVERSE, *overrides)))


@pytest.mark.parametrize("degree", [2, 3, 4])
def test_end_control_points_hold_the_end_conditions_exactly(degree: int) -> None:
    spline = ClampedSpline(1.5, degree, 9)
    rng = np.random.default_rng(degree)
    q0, qd0, qf, qdf = rng.standard_normal((4, 2))
    p0, p1, pm, pn = end_control_points(spline, q0, qd0, qf, qdf)
    points = rng.standard_normal((9, 2))
    points[0], points[1], points[-2], points[-1] = p0, p1, pm, pn
    curve = BSpline(spline.knots, points, degree)
    rate = curve.derivative()
    # Rounding: de Boor's recursion (degree levels of one multiply-add) on control points
    # of size `size`; a rate divides differences of them by the knot spacing h (and
    # multiplies by the degree): size * degree / h.
    size = float(np.max(np.abs(points)))
    spacing = 1.5 / (9 - degree)
    tol_q = rounding_tolerance(size, 4 * degree)
    tol_qd = rounding_tolerance(size * degree / spacing, 8 * degree)
    np.testing.assert_allclose(curve(0.0), q0, rtol=0, atol=tol_q)
    np.testing.assert_allclose(rate(0.0), qd0, rtol=0, atol=tol_qd)
    np.testing.assert_allclose(curve(1.5), qf, rtol=0, atol=tol_q)
    np.testing.assert_allclose(rate(1.5), qdf, rtol=0, atol=tol_qd)


def test_plan_of_fixes_the_ends_and_frees_the_interior() -> None:
    built = _built()
    problem = planning_problem(built)
    formulation = problem.formulation
    assert isinstance(formulation, InverseFormulation)
    assert problem.n_x == (built.spline.n_ctrl - 4) * 2
    x = np.arange(problem.n_x, dtype=float)
    plan = formulation.plan_of(x)
    assert plan.shape == (built.spline.n_ctrl, 2)
    # identity: plan_of places x's entries in the interior rows, decision_of reads them
    # back (copies, no arithmetic).
    np.testing.assert_array_equal(formulation.decision_of(plan), x)  # identity, above
    q, qd, _ = formulation.path(plan)
    task = built.problem.task
    # The path from the design matrices (rounding as in the test above: control points of
    # size max |plan|, rates through the knot spacing 1.5 / 9 s and the degree 3).
    size = float(np.max(np.abs(plan)))
    np.testing.assert_allclose(q[0], task.q0, rtol=0, atol=rounding_tolerance(size, 12))
    np.testing.assert_allclose(qd[0], task.qd0, rtol=0, atol=rounding_tolerance(size * 18, 24))
    np.testing.assert_allclose(q[-1], task.qf, rtol=0, atol=rounding_tolerance(size, 12))
    np.testing.assert_allclose(qd[-1], task.qdf, rtol=0, atol=rounding_tolerance(size * 18, 24))
    evaluation = problem.evaluate(plan)
    assert evaluation.equality.size == 0  # no terminal equalities left


def test_order_one_gpc_of_the_torques_is_exact() -> None:
    """Payload only: tau is affine in the mass, so order 1 gives the exact mean and std."""
    built = _built("uncertainty.order=1")
    problem = planning_problem(built)
    formulation = problem.formulation
    plan = formulation.with_ends(initial_plan(built) + 0.03)
    outputs = problem.formulation.outputs(plan)
    mean, std = problem.mean_std(problem.coefficients(outputs.torque))
    # Exact expectation: Gauss-Legendre (5 points on U[0.5, 1.5] kg) of the closed-form
    # inverse dynamics along the path (scipy's BSpline of the plan).
    x, w = np.polynomial.legendre.leggauss(5)
    masses, weights = 1.0 + 0.5 * x, w / 2
    curve = clamped_spline(built.duration, 3, plan)
    grid = built.grid[:, None]  # (n_t, 1) against the systems (n_s,)
    q, qd, qdd = (curve.derivative(k)(grid) if k else curve(grid) for k in range(3))
    tau = Arm(payload=masses).inverse_dynamics(q, qd, qdd)  # (n_t, n_s, n)
    exact_mean = np.einsum("s,tsi->ti", weights, tau)
    exact_std = np.sqrt(np.einsum("s,tsi->ti", weights, (tau - exact_mean[:, None]) ** 2))
    np.testing.assert_allclose(mean, exact_mean, rtol=0, atol=1e-10)
    np.testing.assert_allclose(std, exact_std, rtol=0, atol=1e-10)
    assert np.max(exact_std) > 0.1  # the payload matters
    # The effort is E[sum tau^2] = sum (mean^2 + variance).
    effort = problem.evaluate(plan).terms["effort"]
    np.testing.assert_allclose(effort, np.sum(exact_mean**2 + exact_std**2), rtol=1e-12)


@pytest.mark.parametrize("mode", ["sigma", "worst-case"])
def test_gradients_of_effort_and_torque_rows_match_central_differences(mode: str) -> None:
    built = _built(f"constraints.mode={mode}", "uncertainty.order=3")
    problem = planning_problem(built)
    formulation = problem.formulation
    plan = formulation.with_ends(initial_plan(built))
    x = formulation.decision_of(plan) + 0.02 * np.random.default_rng(1).standard_normal(
        problem.n_x
    )
    evaluation = problem.evaluate(formulation.plan_of(x), with_gradient=True)
    rows = evaluation.torque_rows
    assert rows is not None and rows.stop - rows.start == 4 * len(built.grid)
    step = 1e-6
    for k in range(problem.n_x):
        e = np.zeros(problem.n_x)
        e[k] = step
        plus = problem.evaluate(formulation.plan_of(x + e))
        minus = problem.evaluate(formulation.plan_of(x - e))
        d_effort = (plus.terms["effort"] - minus.terms["effort"]) / (2 * step)
        np.testing.assert_allclose(
            evaluation.total_gradient[k], d_effort, rtol=1e-6, atol=1e-6 * abs(d_effort) + 1e-6
        )
        d_rows = (plus.inequality - minus.inequality) / (2 * step)
        # Worst-case rows are mins over a point set: kinks where the minimiser switches.
        tolerance = 1e-5 if mode == "sigma" else 1e-4
        np.testing.assert_allclose(
            evaluation.inequality_jacobian[:, k], d_rows, rtol=0,
            atol=tolerance * (1.0 + np.max(np.abs(d_rows))),
        )


def test_forward_outputs_carry_the_deterministic_torque() -> None:
    built = build(load_problem(PAPER))
    problem = planning_problem(built)
    plan = initial_plan(built)
    evaluation = problem.evaluate(plan, with_gradient=True)
    torque = evaluation.outputs.torque_dual
    assert torque.value.shape == (1, len(built.grid), 2)  # the same for every sample
    # The torque spline: scipy's BSpline (de Boor) against the code's design matrix, sums
    # of degree + 1 = 4 products of control points of size max |plan| (rounding).
    reference = clamped_spline(built.duration, 3, plan)(built.grid)
    tol = rounding_tolerance(float(np.max(np.abs(plan))), 16)
    np.testing.assert_allclose(torque.value[0], reference, rtol=0, atol=tol)
    assert evaluation.torque_rows is None


def test_solve_of_the_paper_problem_converges_inside_the_limits(tmp_path: Path) -> None:
    """12 control points leave the torque statistics just outside +-10 N m (the best point
    SLSQP finds breaks them by about 0.8 N m); 16 give a converged design."""
    overrides = (*INVERSE, "controls.control_points=16")
    output = workflows.solve(PAPER, tmp_path, overrides, figures=False)
    record = output.record
    assert record.status == "converged", record.message
    constraints = record.constraints
    assert constraints["geometric_violation"] <= 1e-6
    assert constraints["min_obstacle_statistic"] >= -1e-6
    assert constraints["min_wall_statistic"] >= -1e-6
    assert record.torque_mean is not None
    low, high = record.torque_mean - record.torque_std, record.torque_mean + record.torque_std
    assert np.min(low) >= -10 - 1e-6 and np.max(high) <= 10 + 1e-6
    assert np.max(record.torque_std) > 0.1
    # The end conditions hold exactly, for every payload: no terminal error at all.
    np.testing.assert_allclose(record.terminal_error_mean, 0.0, atol=1e-12)
    # q(t_f) = P_(n-1) = q_f: the spline at its end (rounding on angles of size ~1 rad,
    # the plan's interior points up to a few rad).
    size = float(np.max(np.abs(record.control_points)))
    np.testing.assert_allclose(record.q_mean[-1], [-np.pi / 6, -np.pi / 6], rtol=0,
                               atol=rounding_tolerance(size, 16))  # fmt: skip
    assert 7000 < record.objective["effort"] < 10000
    # The file round-trips the torque statistics; show prints them.
    read = hdf5.read_plan(output.result_path)
    # identity: an HDF5 round trip of the same arrays.
    np.testing.assert_array_equal(read.torque_mean, record.torque_mean)  # identity, above
    np.testing.assert_array_equal(read.torque_std, record.torque_std)  # identity, above
    assert read.control_points.shape == (16, 2)
    shown = CliRunner().invoke(cli.app, ["show", str(output.result_path)])
    assert shown.exit_code == 0, shown.output
    assert "torque 1 mean -+ std range" in shown.output
    assert "inverse" in shown.output


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        (["formulation=bogus"], "formulation"),
        (["formulation=inverse", "controls.control_points=4"], "controls.control_points"),
    ],
)
def test_bad_input_exits_2_with_the_key_path(
    overrides: list[str], key: str, tmp_path: Path
) -> None:
    args = ["solve", str(PAPER), "--no-figures", "--out", str(tmp_path)]
    for override in overrides:
        args += ["--set", override]
    result = CliRunner().invoke(cli.app, args)
    assert result.exit_code == 2, result.output
    assert f"{key}:" in result.stderr


def test_certify_reports_the_torque_each_system_needs() -> None:
    """Position control: every system follows the path, and needs its own inverse
    dynamics. Held to the closed-form inverse dynamics of every system certify checks
    (its 200 random payloads, seed 3, and its support grid: the systems are inputs) along
    scipy's BSpline of the path on the 10x finer grid: certify's largest torque excess is
    the largest of theirs, and the number of systems exceeding a limit is the number
    whose own torque does. The default path needs 20 N m (0.5 kg) to 37.5 N m (1.5 kg):
    at +-30 N m the heavier part of the payloads exceeds."""
    from motionuq.checks.certify import FINE_FACTOR, certify, support_grid
    from motionuq.checks.montecarlo import sample_parameters

    built = _built("controls.control_points=16", "controls.torque_limits=[-30, 30]")
    plan = planning_problem(built).formulation.with_ends(initial_plan(built))
    result = certify(built, plan, n_samples=200, seed=3)
    payloads = np.concatenate([
        sample_parameters(built, 200, np.random.default_rng(3)), support_grid(built)
    ])[:, 0]  # fmt: skip
    assert result.systems == len(payloads)
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    curve = clamped_spline(built.duration, 3, plan)
    times = fine[:, None]  # (n_f, 1) against the systems (n_s,)
    q, qd, qdd = curve(times), curve.derivative(1)(times), curve.derivative(2)(times)
    tau = Arm(payload=payloads).inverse_dynamics(q, qd, qdd)  # (n_f, n_s, 2)
    excess = np.max(np.maximum(tau - 30.0, -30.0 - tau), axis=(0, 2))  # per system
    # Torques of size <= 40 N m from ~60 operations (sin, cos, products, sums) in two
    # different formulas (the code's recursion, the closed form here): rounding.
    tol = rounding_tolerance(40.0, 60)
    assert np.max(excess) > 0  # the path asks too much of the heavy payloads
    np.testing.assert_allclose(result.torque_violation, np.max(excess), rtol=0, atol=tol)
    # The count of systems exceeding, exact but for a system within rounding of a limit.
    count = round(result.share_torque_exceeding * result.systems)
    surely, maybe = int(np.sum(excess > tol)), int(np.sum(excess > -tol))
    assert surely <= count <= maybe, (surely, count, maybe)
    assert 0 < surely and maybe < len(payloads)  # some systems exceed, not all
    assert result.share_violating >= result.share_torque_exceeding


def test_monte_carlo_of_the_inverse_torques_matches_the_gpc() -> None:
    """The torque statistics of an inverse plan against 1,000 true systems (4 SE)."""
    from motionuq.checks.montecarlo import compare, monte_carlo
    from motionuq.planning.record import plan_record

    built = _built()
    plan = planning_problem(built).formulation.with_ends(initial_plan(built))
    record = plan_record(built, plan, "simulated", "test")
    comparison = compare(record, monte_carlo(built, plan, 1000, seed=2))
    assert comparison.torque_mean_max_error_in_se < 4
    assert comparison.torque_std_max_error_in_se < 4


def test_a_worst_case_inverse_plan_is_certified_on_the_true_dynamics(tmp_path: Path) -> None:
    """Worst-case plans are certified (and tightened) on the true dynamics: +-15 N m
    leaves room for every payload; the torque limits between grid times need a margin."""
    overrides = (*INVERSE, "controls.control_points=16", "constraints.mode=worst-case",
                 "controls.torque_limits=[-15, 15]")  # fmt: skip
    output = workflows.solve(PAPER, tmp_path, overrides, figures=False)
    record = output.record
    assert record.status == "converged", record.message
    check = record.sections["certify"]
    assert check["share_violating_beyond_tolerance"] == 0.0
    assert check["torque_violation"] <= 15 * 1e-5


def test_simulate_propagates_an_inverse_plan(tmp_path: Path) -> None:
    args = ["simulate", str(PAPER), "--no-figures", "--out", str(tmp_path), "--quiet"]
    for override in INVERSE:
        args += ["--set", override]
    result = CliRunner().invoke(cli.app, args)
    assert result.exit_code == 0, result.output
    read = hdf5.read_plan(tmp_path / "paper-uncertain-effort-simulation.h5")
    assert read.torque_std is not None and np.max(read.torque_std) > 0.1


def test_with_a_link_length_uncertain_the_error_falls_with_order() -> None:
    """links.0.length ~ U[0.8, 1.2] m: the planar inverse dynamics are polynomials of degree
    2 in a length (com l/2, inertia m l^2/12), so from order 2 the torque statistics are
    exact (1e-10 against 20-point Gauss quadrature); the obstacle distances are not
    polynomial (a projection onto a moving segment, a square root), and their std error
    falls with the order like the forward engine's: measured 2.0e-3, 5.1e-5, 6.7e-6 at
    orders 1, 3, 5 (a kink where the closest point leaves the segment's end slows it)."""
    from motionuq.nlp.inverse import InverseFormulation

    uncertain = (
        "uncertainty.parameters={links.0.length: {distribution: uniform, low: 0.8, high: 1.2}}"
    )
    errors = []
    for order in (1, 2, 3, 5):
        built = _built(uncertain, f"uncertainty.order={order}")
        problem = planning_problem(built)
        formulation = problem.formulation
        plan = formulation.with_ends(initial_plan(built))
        outputs = formulation.outputs(plan)
        nodes, weights = tensor_gauss(built.joint, 20)
        exact = InverseFormulation(
            built.model, built.spline, built.grid, built.joint.to_physical(nodes),
            built.environment, built.model.q0, built.model.qd0, built.q_target, built.qd_target,
        ).outputs(plan)  # fmt: skip

        def moments(values: np.ndarray, w: np.ndarray = weights) -> tuple[np.ndarray, ...]:
            mean = np.einsum("s,s...->...", w, values)
            return mean, np.sqrt(np.einsum("s,s...->...", w, (values - mean) ** 2))

        torque_mean, torque_std = problem.mean_std(problem.coefficients(outputs.torque))
        exact_mean, exact_std = moments(exact.torque)
        if order >= 2:
            np.testing.assert_allclose(torque_mean, exact_mean, rtol=0, atol=1e-10)
            np.testing.assert_allclose(torque_std, exact_std, rtol=0, atol=1e-10)
        _, obstacle_std = problem.mean_std(problem.coefficients(outputs.obstacles))
        errors.append(float(np.max(np.abs(obstacle_std - moments(exact.obstacles)[1]))))
    first, _, third, fifth = errors
    assert first > 1e-4  # the geometry varies: not a trivial comparison
    assert first > 10 * third > 10 * fifth
