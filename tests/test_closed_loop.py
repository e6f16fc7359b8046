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
5. Certify saturates at the torque limits and reports the share of systems that do.
6. The paper problem: the closed-loop design's terminal tip-error std is >= 10x smaller
   than the open-loop design's.
7. Bad input, exit 2 with the key path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from motionuq import cli
from motionuq.checks.certify import certify
from motionuq.checks.montecarlo import compare, monte_carlo
from motionuq.checks.replay import tracking_law, true_trajectories
from motionuq.commands import workflows
from motionuq.models.base import JointFeedback
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.model import PlanarSystems
from motionuq.nlp.assemble import build, initial_plan, planning_problem
from motionuq.nlp.closedloop import ClosedLoopFormulation
from motionuq.planning.record import plan_record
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
    relative-angle dynamics. DOP853 at duration / 400: measured 5e-13 (RK45 at the same
    steps: 1.2e-7, falling 100x a halving, its order); held at 1e-10."""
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

    torque = drive(integrator.stage_times)[..., None]  # (n_steps, n_stages, n, 1)
    motion = PlanarSystems(arm, x0).motion(integrator, torque, JointFeedback(kp, kd))
    states = motion.states.value  # (n_s, n_t, 6)

    def rhs(t, y):
        x = y.reshape(3, 6)
        tau = drive(t) - kp * x[:, :3] - kd * x[:, 3:]
        return arm.state_derivative(x, tau).ravel()

    reference = solve_ivp(rhs, (0, 1), x0.ravel(), method="DOP853", rtol=1e-12, atol=1e-12,
                          t_eval=grid).y.T.reshape(len(grid), 3, 6)
    np.testing.assert_allclose(states, np.moveaxis(reference, 1, 0), rtol=0, atol=1e-10)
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
        np.testing.assert_allclose(tangents[..., d], fd, rtol=0, atol=1e-7 * (1 + np.abs(fd).max()))


# ---------------------------------------------------------------------------- formulation


def test_the_nominal_arm_tracks_its_planned_path():
    built = _built()
    plan = initial_plan(built)
    formulation = ClosedLoopFormulation(
        built.model, built.spline, built.grid, np.empty((1, 0)), built.environment,
        built.model.q0, built.model.qd0, built.q_target, built.qd_target, built.feedback,
        method="dop853", max_step=built.duration / 200,
    )  # fmt: skip
    outputs = formulation.outputs(plan)
    q_ref, qd_ref, _ = formulation.path(plan)
    # The fixed-step integration error only (DOP853 at duration / 200: ~1e-9 measured).
    np.testing.assert_allclose(outputs.q[0], q_ref, rtol=0, atol=1e-7)
    np.testing.assert_allclose(outputs.qd[0], qd_ref, rtol=0, atol=1e-6)
    np.testing.assert_allclose(outputs.torque[0], formulation.torque_on_grid(plan), atol=1e-4)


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
        # Central differences of a smooth function at h = 1e-6: ~1e-8 relative.
        np.testing.assert_allclose(evaluation.total_gradient @ d, fd_total, rtol=1e-6)
        fd_rows = (plus.inequality - minus.inequality) / (2 * step)
        # Worst-case rows are minima over a point set: kinks where the minimiser switches.
        tolerance = 1e-6 if mode == "sigma" else 1e-4
        np.testing.assert_allclose(evaluation.inequality_jacobian @ d, fd_rows, rtol=0,
                                   atol=tolerance * (1 + np.max(np.abs(fd_rows))))


def test_gpc_statistics_agree_with_monte_carlo_of_the_true_closed_loop():
    """A fixed path (the default guess, limits widened so nothing saturates): the gPC tip
    and torque statistics against 2,000 true closed-loop systems (DOP853, rtol 1e-10),
    within 4 standard errors at every grid time."""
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


def test_certify_saturates_and_counts_the_systems_that_do():
    """The true closed loop clips the PD torque at the limits. With limits of +-3 N m the
    default path cannot be tracked: every system saturates, and the saturated motion is
    what the geometry is checked on (it differs from the unsaturated one)."""
    built = _built("controls.torque_limits=[-3, 3]")
    plan = initial_plan(built)
    theta = np.array([[0.5], [1.5]])
    motion = true_trajectories(built, plan, theta, built.grid)
    law = tracking_law(built, plan)
    np.testing.assert_allclose(motion.torque, law.commanded(built.grid, motion.states))
    assert np.max(np.abs(motion.torque)) > 3.0  # asked for more than the drives give
    wide = true_trajectories(_built("controls.torque_limits=[-1000, 1000]"), plan, theta,
                             built.grid)  # fmt: skip
    assert np.max(np.abs(wide.states - motion.states)) > 1e-2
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


def test_stiff_gains_shorten_the_step_and_the_loop_stays_true(tmp_path: Path):
    """kp 2e4, kd 1e3 on the paper arm: closed-loop modes near 3e3 /s, beyond what the
    default step (duration / 200) keeps stable. The formulation shortens its step to the
    closed loop's stability limit, and its nominal and sampled motions agree with the
    true closed loop (DOP853 rtol 1e-10) to 1e-6 rad on the grid."""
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
    sampled = ClosedLoopFormulation(
        built.model, built.spline, built.grid, theta, built.environment, built.model.q0,
        built.model.qd0, built.q_target, built.qd_target, built.feedback, method="dop853",
        max_step=default_step,
    )  # fmt: skip
    assert sampled.integrator.n_steps == formulation.integrator.n_steps
    truth = true_trajectories(built, plan, theta, built.grid)
    np.testing.assert_allclose(sampled.outputs(plan).states, truth.states, rtol=0, atol=1e-6)
