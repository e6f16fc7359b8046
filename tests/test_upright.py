"""configs/examples/upright-three-link.yaml: an arm above the horizontal that open loop
cannot serve. Its inverse form (position control) solves in worst-case mode and certifies
on the true dynamics with no system breaking a constraint by more than 0.1 mm. The
closed-loop form at full size takes ~90 s, most of it certify's 2,400 closed-loop systems
(measured in the README and the example's comment block, not here); a reduced closed-loop
design is solved and certified below, against our own integration of the loop."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import BSpline

from motionuq.checks import certify as certify_module
from motionuq.checks.certify import FINE_FACTOR
from motionuq.commands import workflows
from motionuq.nlp.assemble import build
from motionuq.planning import planner
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
UPRIGHT = ROOT / "configs" / "examples" / "upright-three-link.yaml"


def test_the_upright_arm_is_certified_in_the_inverse_form(tmp_path: Path) -> None:
    output = workflows.solve(UPRIGHT, tmp_path, ("controller=null",), figures=False)
    record = output.record
    assert record.status == "converged", record.message
    check = record.sections["certify"]  # the planner's final check (2,000 + 400 systems)
    assert check["systems"] == 2400
    assert check["share_violating_beyond_tolerance"] == 0.0
    assert check["worst_violation"] <= 1e-4
    assert check["share_torque_exceeding"] == 0.0


# The closed-loop form, reduced to fit the suite (the README's full figures, 0 of 2,400
# systems at 101 grid times, 12 path control points and order 3, are measured by the
# command in the example's comment block): 26 grid times, 10 control points, order 2, and
# the planner's checks and ours on CLOSED_SAMPLES random systems plus a support grid of
# CLOSED_GRID payloads (instead of 200 / 2,000 + 400). Worst-case mode, the saturated PD
# loop on the true dynamics, the pipe and the floor are kept.
CLOSED_REDUCED = ("task.time_points=26", "controls.control_points=10", "uncertainty.order=2")
CLOSED_SAMPLES, CLOSED_GRID = 10, 4
# Two integrations of the same loop (certify's DOP853 at rtol 1e-10, restarted at the
# knots; ours at 1e-11 in one piece): ~1e-9 rad apart on a 2 s task, 1e-9 m at the 1.5 m
# arm; held at 1e-7 m.
LOOP_INTEGRATION = 1e-7


def _clearance_by_hand(problem, q: np.ndarray) -> float:
    """Smallest clearance [m] at t > 0 of the planar arm at relative angles q (n_t, 3):
    joints and tip by cumulative angles, each moving one's height above the floor (y >= 0),
    each link segment's distance to the pipe's centre minus its radius."""
    lengths = np.array([link.length for link in problem.system.links])
    phi = np.cumsum(q[1:], axis=-1)
    steps = lengths[:, None] * np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # (n_t, 3, 2)
    joints = np.concatenate([np.zeros((len(phi), 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    floor = np.min(joints[:, 1:, 1])
    (pipe,) = problem.environment.obstacles
    centre = np.array(pipe.center)
    start, end = joints[:, :-1], joints[:, 1:]
    along = end - start
    s = np.clip(np.sum((centre - start) * along, -1) / np.sum(along**2, -1), 0.0, 1.0)
    nearest = start + s[..., None] * along
    links = np.min(np.linalg.norm(centre - nearest, axis=-1)) - pipe.radius
    return float(min(floor, links))


def _saturated_loop(built, control_points: np.ndarray, masses: np.ndarray, fine: np.ndarray):
    """The systems' true closed loop on `fine`, integrated here (all together, in one
    piece, DOP853 at rtol 1e-11): tau = clip(tau_ff + kp (q_ref - q) + kd (qd_ref - qd)),
    tau_ff the nominal arm's inverse dynamics of the path. States (n_s, n_f, 6) and the
    unsaturated torques (n_s, n_f, 3)."""
    path = BSpline(built.spline.knots, control_points, built.spline.degree)
    rate, acceleration = path.derivative(1), path.derivative(2)
    systems, nominal = built.model.systems(masses[:, None]), built.model.nominal()
    kp, kd = built.feedback.kp, built.feedback.kd
    low, high = built.torque_limits
    n_s = len(masses)

    def commanded(t: float, x: np.ndarray) -> np.ndarray:
        q_ref, qd_ref = path(t), rate(t)
        ff = nominal.inverse_dynamics(q_ref[None, None], qd_ref[None, None],
                                      acceleration(t)[None, None])[0, 0]  # fmt: skip
        return ff + kp * (q_ref - x[..., :3]) + kd * (qd_ref - x[..., 3:])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = y.reshape(n_s, 6)
        tau = np.clip(commanded(t, x), low, high)
        return systems.state_derivative(x, tau).ravel()

    solution = solve_ivp(rhs, (0.0, fine[-1]), systems.x0.ravel(), method="DOP853",
                         t_eval=fine, rtol=1e-11, atol=1e-12)  # fmt: skip
    assert solution.success
    states = np.moveaxis(solution.y.T.reshape(len(fine), n_s, 6), 1, 0)
    torques = np.array([commanded(t, states[:, k]) for k, t in enumerate(fine)])
    return states, np.moveaxis(torques, 1, 0)


def test_the_upright_arm_is_certified_in_closed_loop(tmp_path: Path, monkeypatch) -> None:
    """The closed-loop worst-case design (reduced, above) converges, and certify finds no
    system breaking a constraint and none saturating; certify's worst clearance, tip error
    and torque headroom are those of our own saturated closed loop of the lightest and
    heaviest payloads (the worst system is one of them), so the 0 is not vacuous."""
    monkeypatch.setattr(planner, "TIGHTEN_CHECK_SAMPLES", CLOSED_SAMPLES)
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", CLOSED_SAMPLES)
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", CLOSED_GRID)
    output = workflows.solve(UPRIGHT, tmp_path, CLOSED_REDUCED, figures=False)
    record = output.record
    assert record.status == "converged", record.message
    assert record.attrs["controller"] == "pd"
    check = record.sections["certify"]  # the planner's final check
    assert check["systems"] == CLOSED_SAMPLES + CLOSED_GRID
    # exact: shares of a count of systems.
    assert check["share_violating"] == 0.0 and check["share_torque_exceeding"] == 0.0
    assert check["worst_violation"] <= 0.0
    problem = load_problem(UPRIGHT, CLOSED_REDUCED)
    built = build(problem)
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    ends = np.array([0.3, 0.7])  # the lightest and the heaviest payload
    states, tau = _saturated_loop(built, record.control_points, ends, fine)
    clearance = [_clearance_by_hand(problem, x[:, :3]) for x in states]
    low, high = built.torque_limits
    headroom = [float(np.max(np.maximum(t - high, low - t))) for t in tau]
    assert check["worst_parameters"]["payload_mass"] in (0.3, 0.7)
    assert 0.0 < min(clearance) < 0.05  # kept, and within 5 cm: a constraint that bites
    assert check["geometric_violation"] == pytest.approx(-min(clearance), abs=LOOP_INTEGRATION)
    # The torque excess is a max over every system: at least the two ends' (one of which
    # holds it when the excess is monotone in the payload, as here: measured).
    assert check["torque_violation"] >= max(headroom) - LOOP_INTEGRATION * 1e3
    assert max(headroom) < 0.0
    # The payload moves the loop: the two ends' paths differ by > 1 mrad.
    assert np.max(np.abs(states[0, :, :3] - states[1, :, :3])) > 1e-3


def test_the_upright_closed_loop_meets_the_replay_rule_implicitly(tmp_path: Path,
                                                                 monkeypatch) -> None:  # fmt: skip
    """The reduced closed-loop design above integrated by the W-method
    (`numerics.closed_loop_integrator: implicit`), its step fixed by the step rule along the
    deterministic optimum (`motionuq.nlp.steprule`): converged, its replay on the true
    dynamics within REPLAY_TOLERANCE. On its plan the rule's step-doubling estimate bounds
    the true error, and the knot rule's step (what the rule replaced) misses the replay
    tolerance: the rule is what makes the plan pass."""
    from motionuq.nlp import steprule
    from motionuq.nlp.assemble import planning_problem
    from motionuq.planning.record import REPLAY_TOLERANCE, replay_state_error

    monkeypatch.setattr(planner, "TIGHTEN_CHECK_SAMPLES", CLOSED_SAMPLES)
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", CLOSED_SAMPLES)
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", CLOSED_GRID)
    overrides = (*CLOSED_REDUCED, "numerics.closed_loop_integrator=implicit")
    record = workflows.solve(UPRIGHT, tmp_path, overrides, figures=False).record
    assert record.status == "converged", record.message
    assert record.attrs["integration_method"] == "ros34pw2"
    assert record.attrs["replay_state_error"] <= REPLAY_TOLERANCE
    built = build(load_problem(UPRIGHT, overrides))
    plan = record.control_points
    choice = steprule.choose_step(built, plan)
    assert choice.met and choice.step < choice.knot_step

    def true_error(step: float) -> float:
        problem = planning_problem(dataclasses.replace(built, implicit_step=step))
        return replay_state_error(built, problem, plan, problem.evaluate(plan).outputs)

    # Step doubling: for a method of order >= 2 the error of x_h is at most 4/3 of
    # |x_h - x_{h/2}| (the estimate) up to higher-order terms, held at 2x; the reference's
    # own error (rtol 1e-10 over ~30 restarts) <= 1e-8.
    assert true_error(choice.step) <= 2.0 * choice.estimate + 1e-8
    assert true_error(choice.knot_step) > REPLAY_TOLERANCE  # measured 1.7e-4 rad/s
