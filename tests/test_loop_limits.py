"""Hard joint limits of the closed loop's tracked motion (issue 19, part 1).

The two-joint test robot (tests/data/urdf-problems/test-arm.yaml, limits [-3, 3] and
[-2.5, 2.5] rad, 2.0 and 2.5 rad/s) tracking a planned path by PD feedback over 0.8 s (the
rest-to-rest path then asks 2.34 rad/s of the shoulder: the rate rows bind), its payload
mass uncertain, U[0.3, 1.3] kg (the problem's 0.8 kg its mean, so the nominal arm of
either reading is the same), order 2, nine grid times (0.1 s apart); no joint damping and
no payload inertia, so that `robots_support.IndependentRobot` (Pinocchio alone) is the
same robot. The tracking deviation is uncertain, so the tracked motion's joint limits are
statistical rows: on certify's check grid (ten times finer than the task grid), held here
to the statistics of the collocation systems integrated by scipy's solve_ivp on that grid.
A sigma-mode solve keeps them, so systems in the tail of the distribution pass the rate
limit between grid times: certify finds them (a dense solve_ivp replay confirms it), the
plan is `not-certified` (exit 1), and the summary and `show` print the share.
"""

from __future__ import annotations

import re
import warnings

import h5py
import numpy as np
import pytest
from robots_support import IndependentRobot
from scipy.integrate import solve_ivp
from scipy.interpolate import BSpline
from tests_support import ROOT, rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.checks import certify as certify_module
from motionuq.checks.certify import FINE_FACTOR, RESOLUTION
from motionuq.checks.montecarlo import sample_parameters
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5, report
from motionuq.parallel import Runner
from motionuq.planning import planner
from motionuq.planning.record import REPLAY_TOLERANCE
from motionuq.planning.slsqp import SolveResult
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
KP, KD = (30.0, 30.0), (6.0, 6.0)
LOOP = (
    "task.duration=0.8", "task.time_points=9", "uncertainty.order=2", "formulation=inverse",
    f"controller={{kind: pd, kp: {list(KP)}, kd: {list(KD)}}}", "system.joint_damping=[0, 0]",
    "system.payload={mass: 0.8, com: [0, 0, 0.03]}",
    "uncertainty.parameters={payload.mass: {distribution: uniform, low: 0.3, high: 1.3}}",
)  # fmt: skip
REFERENCE_RTOL = 1e-11


@pytest.fixture(scope="module")
def problem():
    return load_problem(TEST_ARM, overrides=LOOP)


def _closed_loop(problem, control_points, mass, times, rtol=REFERENCE_RTOL, clip=None,
                 dense=False):  # fmt: skip
    """[q, qd] (n_times, 4) of the arm with payload `mass` tracking the plan's path by the
    PD law (feedforward: the nominal arm's RNEA of the path; torques clipped to clip =
    (low, high) when given), integrated by solve_ivp's DOP853 from the path's start; with
    dense, also the solution object."""
    spline = BSpline(problem_knots(problem), control_points, problem.controls.degree)
    rate, acceleration = spline.derivative(), spline.derivative(2)
    nominal, arm = IndependentRobot(problem), IndependentRobot(problem, payload_mass=mass)
    kp, kd = np.array(KP), np.array(KD)

    def rhs(t, x):
        q_ref, qd_ref = spline(t), rate(t)
        tau = nominal.torques(q_ref[None], qd_ref[None], acceleration(t)[None])[0]
        tau = tau + kp * (q_ref - x[:2]) + kd * (qd_ref - x[2:])
        if clip is not None:
            tau = np.clip(tau, *clip)
        return np.concatenate([x[2:], arm.acceleration(x[:2], x[2:], tau)])

    x0 = np.concatenate([spline(0.0), rate(0.0)])
    solution = solve_ivp(rhs, (0.0, times[-1]), x0, method="DOP853", t_eval=times,
                         rtol=rtol, atol=rtol * 1e-2, dense_output=dense)  # fmt: skip
    assert solution.success
    return (solution.y.T, solution) if dense else solution.y.T


def problem_knots(problem) -> np.ndarray:
    """The clamped uniform knot vector of the path spline, built here."""
    p, n, duration = problem.controls.degree, problem.controls.control_points, problem.task.duration
    return np.concatenate([np.zeros(p), np.linspace(0.0, duration, n - p + 1),
                           np.full(p, duration)])  # fmt: skip


def _check_times(problem) -> np.ndarray:
    return np.linspace(0.0, problem.task.duration, FINE_FACTOR * (problem.task.time_points - 1) + 1)


def _limits(problem):
    robot = IndependentRobot(problem)
    return robot.lower, robot.upper, robot.velocity


def test_sigma_rows_are_the_tracked_statistics_on_the_check_grid(problem):
    """The tracked motion's joint rows (after the path's hull rows): row t of each block is
    the smallest over the ten check-grid times of (t_{t-1}, t_t] of mean - k std of the
    bound residual, the statistics fitted here (lstsq) to the collocation systems
    integrated by solve_ivp on the check grid. The tolerance is the rows' sensitivity to
    the states (|A#_0|_1 + k sqrt(n_b - 1) max_j |A#_j|_1, mean and std Lipschitz in the
    coefficients, a minimum moving no more than its operands) times the planner's own
    integration error against that reference (measured here, and within the replay
    tolerance) plus the reference's (3 |run - 10x tighter run|). Rows on the task grid
    alone would miss the rate's peak between grid times by far more."""
    built = build(problem)
    evaluation_problem = planning_problem(built)
    plan = initial_plan(built)
    evaluation = evaluation_problem.evaluate(plan)
    n_ctrl, n = built.spline.n_ctrl, 2
    n_hull = 2 * (n_ctrl - 2) * n + 2 * (n_ctrl - 3) * n
    rows = evaluation.inequality[evaluation.joint_rows][n_hull:]
    n_t = problem.task.time_points
    assert rows.shape == (4 * n * (n_t - 1),)  # 4 blocks x 2 joints x the task intervals
    times = _check_times(problem)
    masses = built.gpc.theta[:, 0]
    reference = np.array([_closed_loop(problem, plan, m, times) for m in masses])
    tighter = np.array([_closed_loop(problem, plan, m, times, REFERENCE_RTOL / 10)
                        for m in masses])  # fmt: skip
    reference_error = 3 * float(np.max(np.abs(reference - tighter)))
    planner_states = evaluation.outputs.limit_states
    assert planner_states.shape == reference.shape
    planner_error = float(np.max(np.abs(planner_states - reference)))
    assert planner_error <= REPLAY_TOLERANCE
    # The fit, by lstsq: weighted Gauss-Legendre collocation.
    gpc = built.gpc
    psi = gpc.basis.evaluate(gpc.nodes)
    weights = gpc.fit.weights if gpc.fit.weights is not None else np.ones(len(psi))
    root = np.sqrt(weights)[:, None]
    pseudo = np.linalg.pinv(root * psi) * root.T  # (n_b, n_cp): c = pseudo @ y
    k = problem.constraints.sigma_factor
    lower, upper, velocity = _limits(problem)

    q, qd = reference[:, 1:, :n], reference[:, 1:, n:]
    pooled, on_grid = [], []
    for block in (q - lower, upper - q, qd + velocity, velocity - qd):
        c = np.tensordot(pseudo, block, axes=(1, 0))  # (n_b, n_f - 1, n)
        statistic = c[0] - k * np.sqrt(np.sum(c[1:] ** 2, axis=0))
        statistic = statistic.reshape(n_t - 1, FINE_FACTOR, n)
        pooled.append(np.min(statistic, axis=1).reshape(-1))
        on_grid.append(statistic[:, -1].reshape(-1))  # at the task-grid time t_t
    expected, on_grid = np.concatenate(pooled), np.concatenate(on_grid)
    lipschitz = np.sum(np.abs(pseudo[0])) + k * np.sqrt(len(pseudo) - 1) * np.max(
        np.sum(np.abs(pseudo[1:]), axis=1))  # fmt: skip
    tolerance = lipschitz * (planner_error + reference_error) + rounding_tolerance(2.5, 100)
    np.testing.assert_allclose(rows, expected, rtol=0, atol=tolerance)
    # The same statistic at the task-grid times alone: higher where the rate peaks
    # between them (the default path's shoulder rate).
    assert np.max(on_grid - expected) > 100 * tolerance


@pytest.fixture(scope="module")
def solved(problem, tmp_path_factory):
    """`motionuq solve` of the closed loop in sigma mode (certified on 12 random systems
    and the 4 of the support grid instead of the default 2,000 and 400: a small test),
    its exit code and output, and the result file."""
    out = tmp_path_factory.mktemp("loop")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(planner, "CERTIFY_SAMPLES", 12)
        patch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 4)
        args = ["solve", str(TEST_ARM), "--no-figures", "--out", str(out)]
        for override in LOOP:
            args += ["--set", override]
        result = CliRunner().invoke(cli.app, args)
    return result, out / "test-arm.h5"


def test_a_sigma_loop_past_a_rate_limit_is_not_certified(problem, solved):
    """The sigma-mode plan keeps mean - std of the tracked rates inside the limit on the
    check grid, so the heavier payloads' shoulder passes 2 rad/s: certify (stored in the
    file's /certify group) finds systems beyond a hard limit, the status is
    `not-certified`, exit 1. Every system certify checked is replayed here by solve_ivp
    (the drives saturating at the torque limits, as certify's replay): the count beyond a
    limit on the check grid is certify's, the worst excess certify's within the two
    integrations' errors; densely (20,001 instants) the worst system passes the limit by
    at least as much, and it keeps the limit at every task-grid time: it crosses between
    them, where only certify's check grid (and the rows on it) look."""
    result, path = solved
    assert result.exit_code == 1, result.output
    record = hdf5.read_plan(path)
    assert record.status == "not-certified"
    assert "leave a joint position or velocity limit" in record.message
    section = record.sections["certify"]
    systems = int(section["systems"])
    assert systems == 12 + 4
    beyond = round(float(section["share_joint_limit_exceeding"]) * systems)
    assert 0 < beyond < systems
    # The systems certify drew, replayed independently.
    built = build(problem)
    rng = np.random.default_rng(built.seed)
    masses = np.concatenate([sample_parameters(built, 12, rng)[:, 0], np.linspace(0.3, 1.3, 4)])
    times = _check_times(problem)
    clip = tuple(np.array(bound) for bound in zip(*problem.controls.torque_limits, strict=True))
    lower, upper, velocity = _limits(problem)

    def excess(states):
        q, qd = states[..., :2], states[..., 2:]
        return np.max(np.maximum(np.maximum(lower - q, q - upper), np.abs(qd) - velocity),
                      axis=(-2, -1))  # fmt: skip

    plan = record.control_points
    replayed = np.array([excess(_closed_loop(problem, plan, m, times, clip=clip)) for m in masses])
    integration = 1e-7  # [rad/s] both adaptive runs at rtol 1e-10 (certify) / 1e-11 on ~2 rad/s
    # A system within integration error of the limit could count either way: there is none.
    assert np.min(np.abs(replayed - RESOLUTION)) > integration
    assert int(np.sum(replayed > RESOLUTION)) == beyond
    worst = float(section["joint_limit_violation"])
    assert worst == pytest.approx(float(np.max(replayed)), abs=integration)
    heaviest = masses[int(np.argmax(replayed))]
    states, solution = _closed_loop(problem, plan, heaviest, times, clip=clip, dense=True)
    instants = np.linspace(0.0, problem.task.duration, 20_001)
    dense = excess(solution.sol(instants).T)
    assert dense >= worst - integration
    # It crosses the limit between grid times only: within it at every task-grid time.
    assert excess(states[::FINE_FACTOR]) < 0.0 < worst


def test_the_summary_and_show_print_the_share(solved):
    """The share beyond a hard limit, in the solve's summary and in `motionuq show`: the
    count of the file's /certify group, of its systems."""
    result, path = solved
    with h5py.File(path) as f:
        group = f["certify"].attrs
        systems = int(group["systems"])
        beyond = round(float(group["share_joint_limit_exceeding"]) * systems)
    line = re.compile(rf"beyond a hard limit \(certify\)\s+{beyond} of {systems} systems")
    assert line.search(result.output), result.output
    shown = CliRunner().invoke(cli.app, ["show", str(path)])
    assert shown.exit_code == 0, shown.output
    assert line.search(shown.output), shown.output
    assert "share beyond a hard (joint) limit" in shown.output


def test_the_hard_limit_check_stops_at_the_first_chunk_beyond_a_limit(problem, solved):
    """certify(..., stop_at_hard_limit=True), the planner's hard-limit check, on chunks of 4
    systems: it stops after the first chunk holding a system beyond a joint limit, and its
    count is that chunk's and its predecessors' (each system's excess computed here chunk by
    chunk from the same draw); a full certify is not stopped; the planner's message names
    the systems checked."""
    built = build(problem)
    plan = hdf5.read_plan(solved[1]).control_points
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    theta = sample_parameters(built, 12, np.random.default_rng(built.seed))
    excess = np.concatenate([certify_module._check_chunk(certify_module.CertifyChunk(
        built, plan, theta[k : k + 4], fine))[3] for k in range(0, 12, 4)])  # fmt: skip
    first = int(np.flatnonzero(excess > RESOLUTION)[0]) // 4  # the first chunk beyond
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(certify_module, "CHUNK", 4)
        patch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 4)
        full = certify_module.certify(built, plan, 12, seed=built.seed)
        stopped = certify_module.certify(built, plan, 12, seed=built.seed,
                                         stop_at_hard_limit=True)  # fmt: skip
    assert not full.stopped_early and full.systems == 16
    assert stopped.stopped_early and stopped.systems == 4 * (first + 1) < 16
    assert stopped.random_systems == stopped.systems and stopped.support_grid_systems == 0
    counted = round(stopped.share_joint_limit_exceeding * stopped.systems)
    expected = int(np.sum(excess[: stopped.systems] > RESOLUTION))
    assert counted == expected > 0  # exact: integer counts of the same systems
    largest = float(np.max(excess[: stopped.systems]))
    assert stopped.joint_limit_violation == largest  # identity: the same systems, alone each
    converged = SolveResult(plan, "converged", "converged", None)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(certify_module, "CHUNK", 4)
        patch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 4)
        patch.setattr(planner, "CERTIFY_SAMPLES", 12)
        result, check = planner.hard_limit_check(built, converged, None, None)
    assert result.status == "not-certified" and check.stopped_early
    assert f"of the first {check.systems} systems checked" in result.message
    assert report.hard_limit_text(check.as_section()).startswith(
        f"{counted} of the first {check.systems} systems checked")
    # On two workers the same stop, the same systems, and joblib's note about the chunks
    # it cancelled is not shown (any warning fails here).
    with pytest.MonkeyPatch.context() as patch, warnings.catch_warnings(), Runner(2) as runner:
        warnings.simplefilter("error")
        patch.setattr(certify_module, "CHUNK", 4)
        patch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 4)
        parallel = certify_module.certify(built, plan, 12, seed=built.seed, runner=runner,
                                          stop_at_hard_limit=True)  # fmt: skip
    assert parallel.stopped_early and parallel.systems == stopped.systems
    assert parallel.joint_limit_violation == largest  # identity: the same systems, alone each


def test_the_pooled_rows_gradient_is_the_minimisers(problem):
    """The check-grid rows' Jacobian (each row the gradient at its pool's minimiser)
    against central differences along every decision direction, held to Richardson's
    estimate of their truncation from steps h and 2h (safety 2) plus the rows' rounding
    over the step (u x ~1e4 operations x the rows' size / h): a minimiser switching
    inside a step shows as an O(1) mismatch. The fixed-step propagation is an analytic
    function of the path, so the differences converge."""
    built = build(problem)
    rows_problem = planning_problem(built)
    formulation = rows_problem.formulation
    x = formulation.decision_of(initial_plan(built))
    evaluation = rows_problem.evaluate(formulation.plan_of(x), with_gradient=True)
    rows = evaluation.joint_rows
    jacobian = evaluation.inequality_jacobian[rows]

    def at(step):
        return rows_problem.evaluate(formulation.plan_of(x + step)).inequality[rows]

    h = 1e-4  # [rad] on path control points of ~1 rad
    near, far = np.empty_like(jacobian), np.empty_like(jacobian)
    for d in range(rows_problem.n_x):
        step = np.zeros(rows_problem.n_x)
        step[d] = h
        near[:, d] = (at(step) - at(-step)) / (2 * h)
        far[:, d] = (at(2 * step) - at(-2 * step)) / (4 * h)
    size = float(np.max(np.abs(evaluation.inequality[rows])))
    tolerance = 2 * np.abs(near - far) / 3 + rounding_tolerance(size, 10_000) / h
    assert np.max(np.abs(jacobian)) > 1.0
    assert np.all(np.abs(jacobian - near) <= tolerance)


OPEN_LOOP = (
    "task.duration=0.8", "task.time_points=9", "formulation=forward", "uncertainty=null",
    "system.joint_damping=[0, 0]", "system.payload={mass: 0.8, com: [0, 0, 0.03]}",
)  # fmt: skip


def test_an_open_loop_plan_past_a_rate_limit_between_grid_times_is_not_certified():
    """A torque plan (formulation forward) of the test arm: the elbow held against gravity
    at its start angle, the shoulder (about z, 2 rad/s limit) driven up then back, so that
    its rate peaks between the task-grid times 0.3 and 0.4 s. Replayed here on the test's
    own Pinocchio model by solve_ivp, the arm keeps the limit at every task-grid time and
    passes it between them; `planner.hard_limit_check` of the plan, called converged,
    certifies the nominal arm (nothing is uncertain) on certify's check grid, finds the
    excess the replay finds there and makes the plan `not-certified`. The elbow held alone
    (no shoulder drive) stays converged."""
    problem = load_problem(TEST_ARM, overrides=OPEN_LOOP)
    built = build(problem)
    robot = IndependentRobot(problem)
    hold = robot.torques(np.array([problem.task.q0]), np.zeros((1, 2)), np.zeros((1, 2)))[0]
    lower, upper, velocity = _limits(problem)

    def replayed(control_points, times):
        torque = built.spline.spline(control_points)
        solution = solve_ivp(
            lambda t, x: np.concatenate([x[2:], robot.acceleration(x[:2], x[2:], torque(t))]),
            (0.0, problem.task.duration), np.array([*problem.task.q0, 0.0, 0.0]),
            method="DOP853", rtol=REFERENCE_RTOL, atol=1e-12, t_eval=times)
        q, qd = solution.y[:2].T, solution.y[2:].T
        return np.max(np.maximum(np.maximum(lower - q, q - upper), np.abs(qd) - velocity))

    shoulder = np.array([1.0, 1.0, 1.0, 0.5, -1.0, -1.0, -1.0, -1.0]) * 0.98  # [N m]
    held = np.tile(hold, (built.spline.n_ctrl, 1))
    driven = held.copy()
    driven[:, 0] += shoulder
    grid = np.linspace(0.0, problem.task.duration, problem.task.time_points)
    fine = _check_times(problem)
    integration = 1e-7  # [rad/s] both adaptive runs (rtol 1e-10 / 1e-11) on ~2 rad/s
    assert replayed(driven, grid) < -integration < integration < replayed(driven, fine)
    for plan, beyond in ((driven, True), (held, False)):
        converged = SolveResult(plan, "converged", "converged", None)
        result, certification = planner.hard_limit_check(built, converged, None, None)
        assert certification is not None and certification.random_systems == 1
        assert certification.joint_limit_violation == pytest.approx(replayed(plan, fine),
                                                                    abs=integration)
        assert (result.status == "not-certified") is beyond, result.message
