"""The URDF's velocity limits on joint-path plans (README: "the URDF's torque, joint
position and rate limits on every plan"; docs/method.md "Joint limits"), held to an
independent computation: the limits read by Pinocchio from the URDF here
(`robots_support.IndependentRobot`), the path's rate from scipy's BSpline derivative, and
a closed loop integrated here by scipy's solve_ivp over Pinocchio's ABA.

1. Position control (inverse form): the Panda example's rest-to-rest path run in 0.7 s
   instead of 2 s passes joint 1's 2.175 rad/s; the planner's velocity rows are the rate's
   control points' residuals V_i + v and v - V_i (the convex hull of qd; position rows
   within), and certify reports the excess on its finer grid for every system.
2. Closed loop (PD tracking, saturated drives): the two-joint test robot's path peaks just
   at the shoulder's 2 rad/s, so only the payloads the loop lets overshoot break the rate
   limit: certify's share and worst excess against our own integration of each system.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from robots_support import IndependentRobot
from scipy.integrate import solve_ivp
from scipy.interpolate import BSpline

from motionuq.checks import certify as certify_module
from motionuq.checks.certify import FINE_FACTOR, certify
from motionuq.checks.montecarlo import sample_parameters
from motionuq.nlp.assemble import build, planning_problem
from motionuq.nlp.program import HULL_SLACK
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
PANDA = ROOT / "configs" / "robots" / "panda-table.yaml"
TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
FAST_PANDA = ("task.duration=0.7", "task.time_points=21", "controls.control_points=8",
              "uncertainty.order=1", "constraints.mode=sigma")  # fmt: skip
# A rate from the spline's derivative in another evaluation order than the planner's
# design matrix: 8 terms of |P| <= 3 rad times p / (knot spacing) <= 30 /s: 4u x 8 x 100
# = 7e-13 rad/s; held at 1e-11 (the row's statistic adds a std of rounding size).
RATE_ROUNDING = 1e-11


def _fine(built) -> np.ndarray:
    return np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)


def test_a_position_controlled_path_past_a_rate_limit_is_caught(monkeypatch) -> None:
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 4)
    problem = load_problem(PANDA, FAST_PANDA)
    built = build(problem)
    cp = initial_plan(built)
    robot = IndependentRobot(problem)
    spline = BSpline(built.spline.knots, cp, built.spline.degree)
    rate = spline.derivative(1)
    # The rows (the path's convex hull): P_c - lower, upper - P_c over c = 1 ... n - 2,
    # V_i + v, v - V_i over i = 1 ... n - 3 (V: scipy's derivative spline's coefficients,
    # padded by scipy to the parent's length), in blocks.
    evaluation = planning_problem(built).evaluate(cp)
    rows = evaluation.inequality[evaluation.joint_rows]
    n_ctrl, n = cp.shape
    positions = rows[: 2 * (n_ctrl - 2) * n].reshape(2, n_ctrl - 2, n)
    rates = rows[2 * (n_ctrl - 2) * n :].reshape(2, n_ctrl - 3, n)
    inner, inner_rates = cp[1:-1], rate.c[: n_ctrl - 1][1:-1]
    assert np.min(positions) > 0.05  # every angle well inside its limits ...
    # HULL_SLACK inside for the points the plan moves (all but P_1 and P_{n-2}).
    moved = np.ones_like(inner)
    moved[[0, -1]] = 0.0
    np.testing.assert_allclose(positions[0], inner - robot.lower - HULL_SLACK * moved, rtol=0,
                               atol=RATE_ROUNDING)  # fmt: skip
    np.testing.assert_allclose(rates[0], inner_rates + robot.velocity - HULL_SLACK, rtol=0,
                               atol=RATE_ROUNDING)  # fmt: skip
    np.testing.assert_allclose(rates[1], robot.velocity - inner_rates - HULL_SLACK, rtol=0,
                               atol=RATE_ROUNDING)  # fmt: skip
    assert np.min(rates[0]) < -0.3  # ... and joint 1 (moving down) past -2.175 rad/s by > 0.3
    # Certify, on its 10x finer grid: the rate alone breaks the limit, for every system.
    fine = _fine(built)
    excess = np.abs(rate(fine)) - robot.velocity
    position = np.maximum(robot.lower - spline(fine), spline(fine) - robot.upper)
    assert np.max(position) < 0.0 < np.max(excess)
    result = certify(built, cp, n_samples=5, seed=2)
    assert result.systems == 9
    assert result.joint_limit_violation == pytest.approx(np.max(excess), abs=RATE_ROUNDING)
    # exact: shares of a count of systems.
    assert result.share_joint_limit_exceeding == 1.0 and result.share_violating == 1.0
    assert result.share_violating_beyond_tolerance == 1.0


# ---------------------------------------------------------------------------- closed loop

# The test robot without its payload inertia, damping and uncertain link mass, centre of
# mass and start angle (what `IndependentRobot` models): an uncertain payload mass only,
# tracked by PD feedback. At 0.94 s the fitted rest-to-rest path peaks at 2.001 rad/s on
# the shoulder (its limit 2.0); light payloads lag behind and stay within, heavy ones
# overshoot and break it (measured -0.022 to +0.019 rad/s from 0.2 to 3 kg), and the
# heaviest saturate the shoulder's 40 N m.
CLOSED = (
    "task.duration=0.94", "task.time_points=11", "formulation=inverse",
    "controller={kind: pd, kp: [100, 50], kd: [10, 5]}",
    "system.payload={mass: 1.6, com: [0, 0, 0.03]}", "system.joint_damping=[0, 0]",
    "uncertainty={order: 2, parameters: {payload.mass: "
    "{distribution: uniform, low: 0.2, high: 3.0}}}",
)  # fmt: skip
RANDOM, GRID = 4, 4
# Both integrations (certify's DOP853 at rtol 1e-10, ours at 1e-11) are accurate to about
# their tolerance times the state (|qd| <= 3 rad/s) over O(1) error growth on 0.94 s:
# ~1e-9 rad/s; held at 1e-7 rad/s. No system's excess is within 1e-6 of 0, so no share
# can hinge on it.
INTEGRATION = 1e-7


def _closed_loop(problem, spline: BSpline, mass: float, fine: np.ndarray) -> tuple:
    """Our own closed loop of one system: tau = clip(tau_ff + kp (q_ref - q) + kd (qd_ref -
    qd)), tau_ff the nominal robot's RNEA along the path, the nominal payload the mean
    mass (1.6 kg); ABA of the system's robot; DOP853 (rtol 1e-11) in one piece. Returns
    the states (n_f, 2n) on fine and the unsaturated torques (n_f, n)."""
    nominal, system = IndependentRobot(problem, 1.6), IndependentRobot(problem, mass)
    kp, kd = np.array([100.0, 50.0]), np.array([10.0, 5.0])
    d1, d2 = spline.derivative(1), spline.derivative(2)
    n = 2

    def commanded(t: float, x: np.ndarray) -> np.ndarray:
        q_ref, qd_ref = spline(t), d1(t)
        ff = nominal.torques(q_ref[None], qd_ref[None], d2(t)[None])[0]
        return ff + kp * (q_ref - x[:n]) + kd * (qd_ref - x[n:])

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        tau = np.clip(commanded(t, x), -nominal.effort, nominal.effort)
        return np.concatenate([x[n:], system.acceleration(x[:n], x[n:], tau)])

    x0 = np.concatenate([problem.task.q0, problem.task.qd0])
    solution = solve_ivp(rhs, (0.0, fine[-1]), x0, method="DOP853", t_eval=fine,
                         rtol=1e-11, atol=1e-12)  # fmt: skip
    assert solution.success
    states = solution.y.T
    return states, np.array([commanded(t, x) for t, x in zip(fine, states, strict=True)])


def test_certify_checks_a_closed_loop_against_the_rate_limits(monkeypatch) -> None:
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", GRID)
    problem = load_problem(TEST_ARM, CLOSED)
    built = build(problem)
    assert built.is_closed_loop
    cp = initial_plan(built)
    seed = 3
    result = certify(built, cp, n_samples=RANDOM, seed=seed)
    # The systems certify checks: its seeded draw, then the support grid's even masses.
    random = sample_parameters(built, RANDOM, np.random.default_rng(seed))[:, 0]
    masses = np.concatenate([random, np.linspace(0.2, 3.0, GRID)])
    assert result.systems == len(masses)
    spline = BSpline(built.spline.knots, cp, built.spline.degree)
    fine = _fine(built)
    robot = IndependentRobot(problem)
    joints, torque = [], []
    for mass in masses:
        states, tau = _closed_loop(problem, spline, mass, fine)
        q, qd = states[:, :2], states[:, 2:]
        excess = np.maximum(np.maximum(robot.lower - q, q - robot.upper),
                            np.abs(qd) - robot.velocity)  # fmt: skip
        joints.append(np.max(excess))
        torque.append(np.max(np.abs(tau) - robot.effort))
    joints, torque = np.array(joints), np.array(torque)
    assert np.all(np.abs(joints) > 1e-6) and np.all(np.abs(torque) > 1e-6)
    assert 0 < np.sum(joints > 0) < len(masses)  # some systems break the limit, not all
    assert result.joint_limit_violation == pytest.approx(np.max(joints), abs=INTEGRATION)
    # exact: shares of a count of systems, decided away from the integration error.
    assert result.share_joint_limit_exceeding == np.mean(joints > 0)
    assert result.share_torque_exceeding == np.mean(torque > 0)
    assert result.share_violating == np.mean((joints > 0) | (torque > 0))
    assert result.torque_violation == pytest.approx(np.max(torque), abs=1e-5)
