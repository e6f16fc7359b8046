"""Closed-loop plans (`formulation: inverse` with `controller: {kind: pd}`).

1. The model's joint feedback (`Systems.motion(..., feedback)`): the compiled kernel and
   the numpy right-hand sides agree to rounding, and both agree with an independent
   scipy DOP853 integration of the relative-angle dynamics under tau = drive - kp q -
   kd qd (`PlanarArm.state_derivative`).
2. The nominal arm tracks its planned path (the feedforward is its own inverse dynamics).
3. Exact gradients of every objective term and constraint row, against central
   differences.
4. gPC statistics of the closed loop against a Monte Carlo of the true closed loop
   (adaptive DOP853), within 4 standard errors, and the torque statistics too.
5. Saturation: the replay of a plan whose PD law hits the torque limits (its states and
   the torque the law asks for) against an independent saturated closed loop (the
   two-link arm's closed form, the law written out from the path's B-spline, solve_ivp);
   certify reports the share of systems that saturate.
6. The paper problem: the closed-loop design's terminal tip-error std is >= 10x smaller
   than the open-loop design's.
7. Bad input, exit 2 with the key path.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from tests_support import rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.checks.certify import certify
from motionuq.checks.montecarlo import compare, monte_carlo
from motionuq.checks.replay import true_trajectories
from motionuq.commands import workflows
from motionuq.models.base import JointFeedback
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.model import PlanarSystems
from motionuq.models.reference import REFERENCE_ATOL, REFERENCE_RTOL
from motionuq.nlp.assemble import build, planning_problem
from motionuq.nlp.closedloop import ClosedLoopFormulation
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
CLOSED = ("formulation=inverse", "controller.kind=pd", "controls.control_points=16")


def _built(*overrides: str):
    return build(load_problem(PAPER, (*CLOSED, *overrides)))


def _arms(n_samples: int, seed: int) -> PlanarArm:
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.5, 1.2, (n_samples, 3))
    params = ArmParameters.broadcast(
        n_samples, lengths, rng.uniform(0.5, 1.5, (n_samples, 3)),
        payload=rng.uniform(0.2, 1.5, n_samples), gravity=9.81,
        damping=rng.uniform(0.0, 0.3, (n_samples, 3)),
    )  # fmt: skip
    return PlanarArm(params)


# ---------------------------------------------------------------------------- feedback


@pytest.mark.parametrize("numba", [True, False])
def test_feedback_integration_matches_an_independent_closed_loop(numba: bool, monkeypatch):
    """tau = drive(t) - kp q - kd qd with a smooth drive: the fixed-step propagation (the
    compiled kernel, or the numpy right-hand sides) against solve_ivp (rtol 1e-12) of the
    relative-angle dynamics, within the error bound of both: the fixed-step run's error
    estimated by halving its step (DOP853, order 8: the half-step run is 256x closer, so
    |x_h - x_h/2| is the error of x_h to 1/255; doubled), the reference's by its step
    count times its local tolerance, plus rounding over the steps."""
    from motionuq.models.planar import model as planar_model

    if not numba:
        monkeypatch.setattr(planar_model, "KERNELS", None)
    arm = _arms(3, seed=4)
    kp, kd = np.array([60.0, 40.0, 20.0]), np.array([12.0, 8.0, 3.0])
    x0 = np.random.default_rng(5).uniform(-0.5, 0.5, (3, 6))
    grid = np.linspace(0.0, 1.0, 21)
    integrator = FixedStepIntegrator(grid, None, "dop853", 1.0 / 400)

    def drive(t):
        t = np.asarray(t)[..., None]
        return np.array([30.0, 12.0, 4.0]) * np.sin(3.0 * t + np.array([0.0, 1.0, 2.0]))

    def propagate(integrator):
        torque = drive(integrator.stage_times)[..., None]  # (n_steps, n_stages, n, 1)
        motion = PlanarSystems(arm, x0).motion(integrator, torque, JointFeedback(kp, kd))
        return motion.states.value, torque  # (n_s, n_t, 6)

    states, torque = propagate(integrator)
    halved = FixedStepIntegrator(grid, None, "dop853", 1.0 / 800)
    assert halved.n_steps == 2 * integrator.n_steps
    fixed_step_error = 2.0 * float(np.max(np.abs(states - propagate(halved)[0])))

    def rhs(t, y):
        x = y.reshape(3, 6)
        tau = drive(t) - kp * x[:, :3] - kd * x[:, 3:]
        return arm.state_derivative(x, tau).ravel()

    solution = solve_ivp(rhs, (0, 1), x0.ravel(), method="DOP853", rtol=1e-12, atol=1e-12,
                         t_eval=grid)  # fmt: skip
    reference = solution.y.T.reshape(len(grid), 3, 6)
    scale = float(np.max(np.abs(reference)))
    # The reference: each step's local error within atol + rtol |x| in the RMS norm of its
    # 18 states (sqrt(18) on one component), summed over its steps (the loop is damped);
    # rounding: u per operation, about 100 operations a step, over the fixed steps.
    reference_error = (len(solution.t) - 1) * np.sqrt(18) * (1e-12 * scale + 1e-12)
    rounding = rounding_tolerance(scale, 100 * halved.n_steps)
    tolerance = fixed_step_error + reference_error + rounding
    assert tolerance < 1e-9  # the bound is tight enough to mean something
    np.testing.assert_allclose(states, np.moveaxis(reference, 1, 0), rtol=0, atol=tolerance)
    # The feedback matters: without it the same drive gives another motion.
    free = PlanarSystems(arm, x0).motion(integrator, torque).states.value
    assert np.max(np.abs(free - states)) > 0.1


def test_feedback_tangents_are_derivatives_of_the_values():
    """Forward sensitivities with feedback against central differences of the values
    along the drive's directions (the feedback's own tangent is -kp dq - kd dqd)."""
    arm = _arms(2, seed=8)
    kp, kd = np.array([50.0, 30.0, 10.0]), np.array([10.0, 6.0, 2.0])
    x0 = np.zeros((2, 6))
    grid = np.linspace(0.0, 0.8, 9)
    integrator = FixedStepIntegrator(grid, None, "rk45", 0.8 / 200)
    rng = np.random.default_rng(9)
    base = rng.uniform(-5, 5, 3) + 0 * integrator.stage_times[..., None]
    directions = rng.standard_normal((3, 2))  # two drive directions, constant in time
    torque = np.concatenate(
        [base[..., None], np.broadcast_to(directions, (*base.shape, 2))], axis=-1
    )
    systems = PlanarSystems(arm, x0)
    feedback = JointFeedback(kp, kd)
    tangents = systems.motion(integrator, torque, feedback).states.tangent
    h = 1e-6
    for d in range(2):
        shift = directions[:, d]
        plus = systems.motion(integrator, (base + h * shift)[..., None], feedback).states.value
        minus = systems.motion(integrator, (base - h * shift)[..., None], feedback).states.value
        fd = (plus - minus) / (2 * h)
        # Central differences at h = 1e-6 of states of size ~1 (fixed steps: a smooth map of
        # the drive): rounding u |x| / h = 2.2e-10, truncation h^2 |x'''| / 6 = 1.7e-13
        # |x'''|; 1e-7 (1 + |fd|) covers both for |x'''| up to 1e5.
        np.testing.assert_allclose(tangents[..., d], fd, rtol=0, atol=1e-7 * (1 + np.abs(fd).max()))


# ---------------------------------------------------------------------------- formulation


def test_the_nominal_arm_tracks_its_planned_path():
    """The feedforward is the nominal arm's own inverse dynamics, so the exact closed loop
    of the nominal arm is the path: what is left is the fixed-step integration error,
    estimated by halving the step (DOP853, order 8: |x_h - x_h/2| is x_h's error to 1/255;
    doubled), plus rounding over the steps."""
    built = _built()
    plan = initial_plan(built)

    def formulation(steps: int) -> ClosedLoopFormulation:
        return ClosedLoopFormulation(
            built.model, built.spline, built.grid, np.empty((1, 0)), built.environment,
            built.model.q0, built.model.qd0, built.q_target, built.qd_target, built.feedback,
            method="dop853", max_step=built.duration / steps,
        )  # fmt: skip

    coarse, fine = formulation(200), formulation(400)
    # The longest step about halved (the integrator also stops at the grid and the knots).
    longest = [float(np.max(f.integrator.steps)) for f in (coarse, fine)]
    # Steps of at most 0.55 h: the finer run's order-8 error is <= 0.55^8 < 1 % of x_h's.
    assert longest[1] <= 0.55 * longest[0]
    outputs, halved = coarse.outputs(plan), fine.outputs(plan)
    q_ref, qd_ref, _ = coarse.path(plan)
    scale = max(1.0, float(np.max(np.abs(outputs.states))))
    rounding = rounding_tolerance(scale, 100 * fine.integrator.n_steps)
    q_tolerance = 2.0 * float(np.max(np.abs(outputs.q - halved.q))) + rounding
    qd_tolerance = 2.0 * float(np.max(np.abs(outputs.qd - halved.qd))) + rounding
    assert max(q_tolerance, qd_tolerance) < 1e-6  # a bound that means something
    np.testing.assert_allclose(outputs.q[0], q_ref, rtol=0, atol=q_tolerance)
    np.testing.assert_allclose(outputs.qd[0], qd_ref, rtol=0, atol=qd_tolerance)
    # The realised torque is tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd): the state errors
    # through the gains, plus rounding on the torques.
    feedforward = coarse.torque_on_grid(plan)
    kp, kd = built.feedback.kp, built.feedback.kd
    torque_tolerance = (np.max(kp) * q_tolerance + np.max(kd) * qd_tolerance
                        + rounding_tolerance(float(np.max(np.abs(feedforward))), 100))  # fmt: skip
    np.testing.assert_allclose(outputs.torque[0], feedforward, rtol=0, atol=torque_tolerance)


@pytest.mark.parametrize("mode", ["sigma", "worst-case"])
def test_gradients_match_central_differences(mode: str):
    built = _built(f"constraints.mode={mode}", "uncertainty.order=3",
                   "objective.terminal_variance=10")  # fmt: skip
    problem = planning_problem(built)
    formulation = problem.formulation
    assert isinstance(formulation, ClosedLoopFormulation)
    plan = formulation.with_ends(initial_plan(built))
    x = formulation.decision_of(plan) + 0.02 * np.random.default_rng(3).standard_normal(problem.n_x)
    evaluation = problem.evaluate(formulation.plan_of(x), with_gradient=True)
    assert evaluation.equality.size == 0  # the path's ends hold: no terminal equalities
    assert evaluation.torque_rows is not None
    step = 1e-6
    rng = np.random.default_rng(4)
    for _ in range(4):
        d = rng.standard_normal(problem.n_x)
        plus = problem.evaluate(formulation.plan_of(x + step * d))
        minus = problem.evaluate(formulation.plan_of(x - step * d))
        fd_total = (plus.total - minus.total) / (2 * step)
        # Central differences at h = 1e-6 of an objective of ~6e4 (terminal variance weighted
        # 10): rounding u |J| / h = 1.3e-5, truncation h^2 |J'''| / 6 = 1.7e-13 |J'''|;
        # 1e-6 of the directional derivatives (~1e5) is 0.1, far above both.
        np.testing.assert_allclose(evaluation.total_gradient @ d, fd_total, rtol=1e-6)
        fd_rows = (plus.inequality - minus.inequality) / (2 * step)
        # The rows (up to ~50): rounding u |g| / h = 1.1e-8, truncation as above, against
        # 1e-6 (1 + |dg|) with |dg| ~ 2e3; worst-case rows are minima over a point set, with
        # kinks where the minimiser switches, hence 1e-4 there.
        tolerance = 1e-6 if mode == "sigma" else 1e-4
        np.testing.assert_allclose(evaluation.inequality_jacobian @ d, fd_rows, rtol=0,
                                   atol=tolerance * (1 + np.max(np.abs(fd_rows))))


def test_gpc_statistics_agree_with_monte_carlo_of_the_true_closed_loop():
    """A fixed path (the default guess, limits widened so nothing saturates): the gPC tip
    and torque statistics against 2,000 true closed-loop systems (DOP853, rtol 1e-10),
    within 4 standard errors at every grid time. False alarms: P(|Z| > 4) = 6.3e-5 per
    (time, coordinate), at most 1.3e-2 per statistic over the 202 of them (union bound);
    the seed is fixed and numpy's Generator draws the same systems on every machine, so
    a draw that passes here passes everywhere (only the last bits of the integration move)."""
    built = _built("controls.torque_limits=[-1000, 1000]")
    plan = initial_plan(built)
    record = plan_record(built, plan, "simulated", "test")
    mc = monte_carlo(built, plan, 2000, seed=11)
    comparison = compare(record, mc)
    assert comparison.tip_mean_max_error_in_se < 4
    assert comparison.tip_std_max_error_in_se < 4
    assert comparison.torque_mean_max_error_in_se < 4
    assert comparison.torque_std_max_error_in_se < 4
    assert np.max(mc.tip_std) > 1e-3  # the payload moves the closed loop (not trivial)


# ---------------------------------------------------------------------------- saturation
#
# An independent closed loop: the paper arm (two uniform 1 m / 1 kg rods, a point payload
# m_p at the tip, gravity 1 m/s^2 along -y, no damping; relative angles) in the textbook
# closed form of the two-link arm,
#     M11 = I1 + m1 c1^2 + I2 + m2 (l1^2 + c2^2 + 2 l1 c2 cos q2)
#           + m_p (l1^2 + l2^2 + 2 l1 l2 cos q2)
#     M12 = I2 + m2 (c2^2 + l1 c2 cos q2) + m_p (l2^2 + l1 l2 cos q2)
#     M22 = I2 + m2 c2^2 + m_p l2^2,      h = (m2 c2 + m_p l2) l1 sin q2
#     bias1 = -h (2 qd1 qd2 + qd2^2) + g (m1 c1 + (m2 + m_p) l1) cos q1
#             + g (m2 c2 + m_p l2) cos(q1 + q2)
#     bias2 = h qd1^2 + g (m2 c2 + m_p l2) cos(q1 + q2)
# (c = l/2, I = m l^2 / 12), and the PD law written out from the path's B-spline (scipy's
# BSpline of the stored knots and control points): tau = clip(tau_ff + Kp (q_ref - q) +
# Kd (qd_ref - qd), limits), tau_ff the nominal (m_p = 1 kg) inverse dynamics of the path.

L, M, G = 1.0, 1.0, 1.0  # both links [m, kg]; gravity [m/s^2]
C, I_ROD = L / 2, M * L**2 / 12


def _two_link(q, qd, payload):
    """M11, M12, M22 and the bias torques (..., 2) [N m] of the closed form above."""
    q1, q2 = q[..., 0], q[..., 1]
    cos2 = np.cos(q2)
    m11 = (I_ROD + M * C**2 + I_ROD + M * (L**2 + C**2 + 2 * L * C * cos2)
           + payload * (2 * L**2 + 2 * L**2 * cos2))  # fmt: skip
    m12 = I_ROD + M * (C**2 + L * C * cos2) + payload * (L**2 + L**2 * cos2)
    m22 = I_ROD + M * C**2 + payload * L**2
    h = (M * C + payload * L) * L * np.sin(q2)
    outer = G * (M * C + payload * L) * np.cos(q1 + q2)
    bias1 = (-h * (2 * qd[..., 0] * qd[..., 1] + qd[..., 1] ** 2)
             + G * (M * C + (M + payload) * L) * np.cos(q1) + outer)  # fmt: skip
    bias2 = h * qd[..., 0] ** 2 + outer
    return m11, m12, m22, np.stack([bias1, bias2], axis=-1)


def _inverse(q, qd, qdd, payload):
    m11, m12, m22, bias = _two_link(q, qd, payload)
    inertial = np.stack([m11 * qdd[..., 0] + m12 * qdd[..., 1],
                         m12 * qdd[..., 0] + m22 * qdd[..., 1]], axis=-1)  # fmt: skip
    return inertial + bias


def _forward(q, qd, tau, payload):
    """qdd (..., 2): M^-1 (tau - bias) by Cramer's rule."""
    m11, m12, m22, bias = _two_link(q, qd, payload)
    r = tau - bias
    det = m11 * m22 - m12**2
    return np.stack([(m22 * r[..., 0] - m12 * r[..., 1]) / det,
                     (m11 * r[..., 1] - m12 * r[..., 0]) / det], axis=-1)  # fmt: skip


SATURATION_LIMIT = 17.0  # [N m]: the default path's feedforward peaks at 28.7 N m (joint 1)
SATURATION_PAYLOADS = np.array([0.5, 1.5])  # [kg], the ends of the payload's support


def test_the_saturated_closed_loop_matches_an_independent_integration():
    """motionuq's replay of a closed-loop plan (its states on the grid, and the torque the
    PD law asks for) against the closed form above integrated by solve_ivp (DOP853, rtol
    1e-12, restarted at the knots), for the lightest and the heaviest payload, with limits
    of +-17 N m that the law hits for a good part of the motion."""
    from scipy.interpolate import BSpline

    built = _built(f"controls.torque_limits=[{-SATURATION_LIMIT}, {SATURATION_LIMIT}]")
    plan = initial_plan(built)
    path = BSpline(built.spline.knots, plan, built.spline.degree)
    rate, acceleration = path.derivative(1), path.derivative(2)
    kp, kd = built.feedback.kp, built.feedback.kd
    low, high = built.torque_limits
    # exact: the limits are the file's literals, no arithmetic.
    np.testing.assert_array_equal(low, -SATURATION_LIMIT)  # exact, above
    np.testing.assert_array_equal(high, SATURATION_LIMIT)  # exact, above

    def commanded(t, x):
        q_ref, qd_ref = path(t), rate(t)
        tau_ff = _inverse(q_ref, qd_ref, acceleration(t), 1.0)
        return tau_ff + kp * (q_ref - x[..., :2]) + kd * (qd_ref - x[..., 2:])

    # Three systems in one integration: the two payloads saturated, and the heavy one
    # unsaturated (to show that the saturation changes the motion).
    payloads = np.array([*SATURATION_PAYLOADS, SATURATION_PAYLOADS[1]])
    clipped = np.array([True, True, False])[:, None]

    def rhs(t, y):
        x = y.reshape(3, 4)
        tau = commanded(t, x)
        tau = np.where(clipped, np.clip(tau, low, high), tau)
        return np.concatenate([x[:, 2:], _forward(x[:, :2], x[:, 2:], tau, payloads)], 1).ravel()

    grid = built.grid
    breaks = np.unique(np.concatenate([built.spline.knots, [0.0, built.duration]]))
    y = np.tile(np.concatenate([built.model.q0, built.model.qd0]), 3)
    reference = np.empty((len(grid), 12))
    steps = 0
    for left, right in itertools.pairwise(breaks):
        solution = solve_ivp(rhs, (left, right), y, method="DOP853", rtol=1e-12, atol=1e-13,
                             dense_output=True)  # fmt: skip
        assert solution.status == 0
        inside = (grid >= left) & (grid <= right)
        reference[inside] = solution.sol(grid[inside]).T
        y = solution.y[:, -1]
        steps += len(solution.t) - 1
    reference = np.moveaxis(reference.reshape(len(grid), 3, 4), 1, 0)  # (3, n_t, 4)

    motion = true_trajectories(built, plan, SATURATION_PAYLOADS[:, None], grid)
    # Error bound of motionuq's replay (DOP853, rtol 1e-10, atol 1e-12): at most `steps`
    # steps (the rtol-1e-12 reference takes more than a looser run), each with a local
    # error within atol + rtol |x| in the RMS norm of the batch's 8 states (so sqrt(8) on
    # one component), grown at most e^(T / 1 s) over T = 1.5 s (where the drives saturate
    # the loop is open: gravity's rate sqrt(g / l) = 1 /s). The reference's own error is
    # 100x smaller (rtol 1e-12).
    scale = float(np.max(np.abs(reference)))
    states_tolerance = (np.exp(built.duration) * steps * np.sqrt(8)
                        * (REFERENCE_RTOL * scale + REFERENCE_ATOL))  # fmt: skip
    assert states_tolerance < 1e-5  # a tolerance far below the saturation's effect (below)
    np.testing.assert_allclose(motion.states, reference[:2], rtol=0, atol=states_tolerance)
    # The torque the law asks for, from the reference states: the state errors through the
    # gains, plus the feedforward table's error (1e-13 relative, `CHEBYSHEV_DEGREE`) and
    # rounding, on torques up to 80 N m.
    asked = commanded(grid, reference[:2])
    torque_scale = float(np.max(np.abs(asked)))
    torque_tolerance = (np.max(kp + kd) * states_tolerance
                        + rounding_tolerance(torque_scale, 100) + 1e-13 * torque_scale)  # fmt: skip
    np.testing.assert_allclose(motion.torque, asked, rtol=0, atol=torque_tolerance)
    # Not vacuous: the law asks beyond the limits (joint 1) for 20-80 % of the grid times
    # of each system, so the drives give exactly the limit there.
    beyond = np.abs(asked[..., 0]) > SATURATION_LIMIT + torque_tolerance
    share = np.mean(beyond, axis=1)
    assert np.all((share > 0.2) & (share < 0.8)), share
    applied = np.clip(asked, low, high)
    assert np.all(np.abs(applied[..., 0][beyond]) == SATURATION_LIMIT)  # exact: clip's bound
    # And the saturation matters: unclipped, the heavy arm moves 0.1 rad or more apart.
    assert np.max(np.abs(reference[2] - reference[1])) > 0.1


def test_certify_saturates_and_counts_the_systems_that_do():
    """The true closed loop clips the PD torque at the limits. With limits of +-3 N m the
    default path cannot be tracked: every system saturates, and certify says so."""
    built = _built("controls.torque_limits=[-3, 3]")
    plan = initial_plan(built)
    result = certify(built, plan, n_samples=20, seed=1)
    assert result.share_torque_exceeding == 1.0
    assert result.torque_violation > 0
    assert result.share_violating == 1.0


def test_closed_loop_shrinks_the_terminal_std_tenfold(tmp_path: Path):
    """The paper problem, stated default gains (kp 100, kd 20 per joint): the closed-loop
    design's terminal tip-error std against the open-loop design's ([0.505, 0.211] m)."""
    open_loop = workflows.solve(PAPER, tmp_path / "open", figures=False).record
    closed = workflows.solve(PAPER, tmp_path / "closed", CLOSED, figures=False).record
    assert open_loop.status == "converged" and closed.status == "converged", closed.message
    ratio = np.linalg.norm(open_loop.terminal_error_std) / np.linalg.norm(
        closed.terminal_error_std
    )
    assert ratio >= 10, ratio
    assert closed.attrs["controller"] == "pd"
    assert closed.torque_std is not None and np.max(closed.torque_std) > 0.1


# ---------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("overrides", "key", "words"),
    [
        (["controller.kind=pd"], "controller", "formulation: inverse"),
        ([*CLOSED, "controller.kp=[1, 2, 3]"], "controller.kp", "expected 2 values"),
        ([*CLOSED, "controller.kd=[1, -2]"], "controller.kd.1", ">= 0"),
        ([*CLOSED, "controller.kp=-1"], "controller.kp", ">= 0"),
        ([*CLOSED, "controller.kind=lqr"], "controller.kind", "pd"),
        ([*CLOSED, "controls.control_points=4"], "controls.control_points", "four"),
    ],
)
def test_bad_controllers_exit_2_with_the_key_path(overrides, key, words, tmp_path: Path):
    args = ["solve", str(PAPER), "--no-figures", "--out", str(tmp_path)]
    for override in overrides:
        args += ["--set", override]
    result = CliRunner().invoke(cli.app, args)
    assert result.exit_code == 2, result.output
    assert f"{key}:" in result.stderr
    assert words in result.stderr


# ---------------------------------------------------------------------------- stiff gains


def test_stable_step_matches_the_known_stability_limits():
    """On the negative real axis the explicit methods are stable up to h |lambda| = 2.785
    (classical RK4) and 6.39 (DOP853, scipy's tableau); on the imaginary axis RK4 up to
    2.828 (2 sqrt 2): stable_step (safety 1) finds them to 1e-3."""
    from motionuq.models.integrate import TABLEAUS, stable_step

    assert stable_step(TABLEAUS["rk4"], [-1.0], safety=1.0) == pytest.approx(2.785, abs=1e-3)
    assert stable_step(TABLEAUS["rk4"], [1j], safety=1.0) == pytest.approx(2 * 2**0.5, abs=1e-3)
    assert stable_step(TABLEAUS["dop853"], [-10.0], safety=1.0) == pytest.approx(0.639, abs=1e-3)
    # The most restrictive rate wins; a zero rate restricts nothing.
    assert stable_step(TABLEAUS["rk4"], [0.0, -1.0, -100.0]) == pytest.approx(
        0.8 * 2.785 / 100, rel=1e-3
    )


def test_stiff_gains_shorten_the_step_and_the_loop_stays_true(tmp_path: Path, monkeypatch):
    """kp 2e4, kd 1e3 on the paper arm: closed-loop modes near 3e3 /s, beyond what the
    default step (duration / 200) keeps stable. The formulation shortens its step to the
    closed loop's stability limit, and its sampled motions agree with the true closed
    loop (adaptive DOP853, rtol 1e-10) within both errors' bounds: the fixed-step run's
    estimated by halving its step (order 8; doubled), the reference's by its step count
    (counted) times its local tolerance, plus rounding."""
    built = _built(
        "controller.kp=20000", "controller.kd=1000", "controls.torque_limits=[-1e4, 1e4]"
    )
    problem = planning_problem(built)
    formulation = problem.formulation
    default_step = built.duration / 200
    assert formulation.stable_step < default_step / 4
    assert formulation.integrator.n_steps > 800
    plan = initial_plan(built)
    theta = np.array([[0.5], [1.5]])

    def sampled_motion(max_step: float):
        return ClosedLoopFormulation(
            built.model, built.spline, built.grid, theta, built.environment, built.model.q0,
            built.model.qd0, built.q_target, built.qd_target, built.feedback, method="dop853",
            max_step=max_step,
        )  # fmt: skip

    sampled = sampled_motion(default_step)
    assert sampled.integrator.n_steps == formulation.integrator.n_steps
    halved = sampled_motion(sampled.stable_step / 2)
    longest = [float(np.max(f.integrator.steps)) for f in (sampled, halved)]
    # Steps of at most 0.55 h: the finer run's order-8 error is <= 0.55^8 < 1 % of x_h's.
    assert longest[1] <= 0.55 * longest[0]
    states = sampled.outputs(plan).states
    fixed_step_error = 2.0 * float(np.max(np.abs(states - halved.outputs(plan).states)))
    # Count the reference's steps (scipy's DOP853 as motionuq's reference steps it: one
    # accepted step a `step()` call).
    from motionuq.models import reference as reference_module

    counted = []

    class Counting(reference_module.DOP853):
        def step(self):
            message = super().step()
            counted.append(1)
            return message

    monkeypatch.setattr(reference_module, "DOP853", Counting)
    truth = true_trajectories(built, plan, theta, built.grid)
    scale = float(np.max(np.abs(truth.states)))
    # Each reference step's local error within atol + rtol |x| in the RMS norm of the 8
    # states (sqrt(8) on one component), summed (the stiff loop damps errors); rounding:
    # about 100 operations a step over the half-step run's steps.
    reference_error = (sum(counted) * np.sqrt(8)
                       * (REFERENCE_RTOL * scale + REFERENCE_ATOL))  # fmt: skip
    rounding = rounding_tolerance(scale, 100 * halved.integrator.n_steps)
    tolerance = fixed_step_error + reference_error + rounding
    assert tolerance < 1e-5  # an unstable step would blow up by orders beyond it
    np.testing.assert_allclose(states, truth.states, rtol=0, atol=tolerance)
