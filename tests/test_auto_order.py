"""`uncertainty.order: auto`: the order chosen for a requested accuracy meets it.

Truth, computed here (`tests/arm_reference.py`): the true dynamics on a Gauss rule of the
uncertain inputs at the chosen plan (the closed-form two-link arm, integrated by scipy's
solve_ivp for a torque plan; its inverse dynamics along scipy's BSpline of the path for a
joint-path plan), the geometry written out, and the statistics as weighted sums. The
quantities are those the objective and the constraints are built from: the terminal tip
(mean and std), the terminal state (mean), the wall and obstacle distances after t = 0
(mean and std) and, where they differ between systems, the torques over the grid (mean
and std: the effort E[sum tau^2] = sum (mean^2 + variance) of a joint-path plan, and its
torque-limit rows). The planar arm has no joint limits, hence no joint-limit rows; the
same arm written as a URDF (tests/data/urdf: +-2 pi rad, 100 rad/s) has them: q and qd
after t = 0 (mean and std). The error of an order: the largest |surrogate statistic -
true statistic| over a quantity's entries relative to the quantity's true spread (its
largest std), largest over the quantities; a quantity that no uncertain input moves has
no spread and is left out.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from arm_reference import (
    Arm,
    clamped_spline,
    gauss_uniform,
    link_circle_distances,
    open_loop_states,
    pd_law,
    states_under,
    wall_distances,
    weighted_mean_std,
)
from tests_support import rounding_tolerance

from motionuq.nlp.assemble import build, planning_problem
from motionuq.output.report import plan_summary
from motionuq.planning import order as order_module
from motionuq.planning.order import order_accuracy, plan_auto_order, solve_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper" / "uncertain-effort.yaml"
TOLERANCE = 1e-3
Q0 = np.full(2, np.pi / 6)  # the paper task's start, at rest [rad]
OBSTACLE = ((0.75, 0.95), 0.23)  # the paper's circle: centre [m], radius [m]
AUTO = ("uncertainty.order=auto", f"uncertainty.tolerance={TOLERANCE}")
# An inverse-formulation problem whose geometry no uncertain input moves (link 2's mass and
# centre of mass): its only uncertain outputs are the torques, cubic in the inputs
# (m2 * lc2^2 in the mass matrix), so order 2 is not exact and order 3 is.
INVERSE = (
    "formulation=inverse", "task.time_points=41", "controls.control_points=10",
    "controls.torque_limits=[-30, 30]",
    "uncertainty.parameters={links.1.mass: {distribution: uniform, low: 0.5, high: 1.5}, "
    "links.1.com: {distribution: uniform, low: 0.3, high: 0.7}}",
)  # fmt: skip


def _auto(tolerance: float = TOLERANCE):
    return load_problem(
        PAPER, overrides=("uncertainty.order=auto", f"uncertainty.tolerance={tolerance}")
    )


def _quantities(weights, states, joints, torque) -> dict:
    """(mean, std or None) of each quantity over the systems (leading axis), weighted:
    states (n_s, n_t, 4), joints (n_s, n_t, 3, 2), torque (n_s, n_t, 2) or None."""
    found = {
        "terminal tip": weighted_mean_std(weights, joints[:, -1, -1]),
        "terminal state": (weighted_mean_std(weights, states[:, -1])[0], None),
        "terminal state spread": (None, weighted_mean_std(weights, states[:, -1])[1]),
        "wall": weighted_mean_std(weights, wall_distances(joints)[:, 1:]),
        "obstacles": weighted_mean_std(weights, link_circle_distances(joints, *OBSTACLE)[:, 1:]),
    }
    if torque is not None:
        found["torque"] = weighted_mean_std(weights, torque)
    return found


def _surrogate(overrides: tuple[str, ...], order: int, plan: np.ndarray) -> dict:
    """The same quantities from the order's gPC surrogate at the plan (the code under test:
    its propagation, its coefficients' mean and std)."""
    nlp = planning_problem(build(load_problem(PAPER, (*overrides, f"uncertainty.order={order}"))))
    outputs = nlp.formulation.outputs(plan)

    def stats(values):
        return nlp.mean_std(nlp.coefficients(values))

    n_s, n_t = outputs.tip.shape[:2]
    found = {
        "terminal tip": stats(outputs.tip[:, -1]),
        "terminal state": (stats(outputs.states[:, -1])[0], None),
        "wall": stats(outputs.wall[:, 1:]),
        "obstacles": stats(outputs.obstacles[:, 1:].reshape(n_s, n_t - 1, -1)),
    }
    if outputs.torque is not None and outputs.torque.shape[0] > 1:
        found["torque"] = stats(outputs.torque)
    return found


def _errors(found: dict, truth: dict) -> dict[str, float]:
    """Each quantity's largest error relative to its true spread (module docstring)."""
    errors = {}
    for name, (mean, std) in found.items():
        if name == "terminal state spread":
            continue
        true_mean, true_std = truth[name]
        spread_std = truth["terminal state spread"][1] if std is None else true_std
        size = max(1.0, float(np.max(np.abs(true_mean))))
        spread = float(np.max(spread_std))
        # No input moves it: its true std is rounding (~1e-16 of its size), no spread.
        if spread <= 1e-9 * size:
            continue
        error = np.max(np.abs(mean - true_mean))
        if std is not None:
            error = max(error, np.max(np.abs(std - true_std)))
        errors[name] = float(error) / spread
    return errors


def _forward_truth(plan: np.ndarray, grid: np.ndarray, rtol: float) -> dict:
    """The paper problem's truth: 40-point Gauss-Legendre payloads on U[0.5, 1.5] kg."""
    payloads, weights = gauss_uniform(0.5, 1.5, 40)
    arm = Arm(payload=payloads)
    torque = clamped_spline(grid[-1], 3, plan)
    states = open_loop_states(arm, torque, Q0, np.zeros(2), grid, len(payloads), rtol)
    return _quantities(weights, states, arm.joints(states[..., :2]), None)


def _check_orders(trials, true_errors: dict[int, float], allowance: float) -> None:
    """The chosen (last) order meets the tolerance against the truth; every order's
    estimate bounds its true error (the factor 2 of motionuq.planning.order), within the
    truth's own error `allowance`; the lower orders did not meet the tolerance."""
    chosen = trials[-1]
    assert true_errors[chosen.order] < TOLERANCE, (chosen, true_errors)
    for trial in trials:
        assert trial.estimate + allowance >= true_errors[trial.order], (trial, true_errors)
    assert all(trial.estimate > TOLERANCE for trial in trials[:-1])


def test_the_chosen_order_meets_the_tolerance_against_quadrature() -> None:
    """The paper problem at tolerance 1e-3 (docs/gpc-auto-order.md: order 5, true error
    2.8e-4)."""
    built, outcome, selection = plan_auto_order(load_problem(PAPER, AUTO))
    assert selection.met and outcome.result.status == "converged"
    plan = outcome.result.control_points
    tight = _forward_truth(plan, built.grid, 1e-12)
    loose = _forward_truth(plan, built.grid, 1e-10)
    # The truth's own error: DOP853 at rtol 1e-12 errs far less than at 1e-10, so their
    # difference bounds it (in the error's units), plus the rounding of the statistics.
    allowance = max(_errors(loose, tight).values()) + rounding_tolerance(1.0, 1000)
    true_errors = {
        trial.order: max(_errors(_surrogate((), trial.order, plan), tight).values())
        for trial in selection.trials
    }
    assert set(_errors(_surrogate((), 2, plan), tight)) == {
        "terminal tip", "terminal state", "wall", "obstacles"}  # fmt: skip
    _check_orders(selection.trials, true_errors, allowance)


def test_an_inverse_plan_meets_the_tolerance_in_its_torques() -> None:
    """A joint-path plan: its objective and its torque rows are torque statistics, which the
    chosen order must get right. Truth: a 12 x 12 Gauss-Legendre rule (exact for the
    cubic torques) of link 2's mass on U[0.5, 1.5] kg and centre of mass on U[0.3, 0.7] m,
    the closed-form inverse dynamics along the path."""
    built, outcome, selection = plan_auto_order(load_problem(PAPER, (*INVERSE, *AUTO)))
    assert outcome.result.status == "converged", outcome.result.message
    plan = outcome.result.control_points
    masses, mass_weights = gauss_uniform(0.5, 1.5, 12)
    coms, com_weights = gauss_uniform(0.3, 0.7, 12)
    arm = Arm(m2=np.repeat(masses, 12), lc2=np.tile(coms, 12))
    weights = np.outer(mass_weights, com_weights).ravel()
    curve = clamped_spline(built.duration, 3, plan)
    grid = built.grid[:, None]  # (n_t, 1) against the systems (n_s,)
    q, qd, qdd = curve(grid), curve.derivative(1)(grid), curve.derivative(2)(grid)
    torque = np.moveaxis(arm.inverse_dynamics(q, qd, qdd), 1, 0)  # (n_s, n_t, 2)
    n_s = len(weights)
    states = np.broadcast_to(np.concatenate([q, qd], -1)[:, 0], (n_s, len(built.grid), 4))
    joints = np.broadcast_to(Arm().joints(q[:, 0]), (n_s, len(built.grid), 3, 2))
    truth = _quantities(weights, states, joints, torque)
    true_errors = {
        trial.order: max(_errors(_surrogate(INVERSE, trial.order, plan), truth).values())
        for trial in selection.trials
    }
    assert set(_errors(_surrogate(INVERSE, 2, plan), truth)) == {"torque"}
    assert true_errors[2] > TOLERANCE  # order 2 is not enough here
    # The truth is a quadrature exact for these polynomials: its error is the rounding of
    # torques of size ~30 N m relative to their spread (~5 N m), over ~1000 operations.
    allowance = rounding_tolerance(30.0 / 5.0, 1000)
    assert selection.met
    _check_orders(selection.trials, true_errors, allowance)


def test_the_record_says_which_order_and_why(tmp_path) -> None:
    record = solve_record(_auto())
    section = record.sections["order_selection"]
    assert record.status == "converged", record.message
    assert section["orders"][0] == 2 and section["chosen_order"] == section["orders"][-1]
    assert section["chosen_estimate"] <= TOLERANCE
    assert record.attrs["n_b"] == section["chosen_order"] + 1  # one uncertain input
    # The summary says which order and why.
    summary = plan_summary(record)
    assert f"order (auto, tolerance 0.001)  {section['chosen_order']} (met)" in summary


def test_an_order_cap_below_the_need_is_inaccurate(monkeypatch) -> None:
    monkeypatch.setattr(order_module, "MAX_AUTO_ORDER", 3)
    record = solve_record(_auto())
    section = record.sections["order_selection"]
    assert section["orders"] == [2, 3] and not section["met"]
    assert record.status == "inaccurate"
    assert "uncertainty.tolerance" in record.message


CLOSED = (
    "formulation=inverse", "controller.kind=pd", "task.time_points=41",
    "controls.control_points=10", "controls.torque_limits=[-30, 30]",
)  # fmt: skip
GAINS = (100.0, 20.0)  # the default kp, kd of every joint


def _closed_loop_truth(plan: np.ndarray, grid: np.ndarray, rtol: float) -> dict:
    """The closed loop's truth: 20-point Gauss-Legendre payloads on U[0.5, 1.5] kg (exact
    for polynomials of degree 39 in the payload, far beyond the orders compared), each
    arm under tau = tau_ff + Kp e + Kd e' (tau_ff: the nominal 1 kg arm's inverse dynamics
    of the path; unsaturated, as planned), the torques those the law asks."""
    payloads, weights = gauss_uniform(0.5, 1.5, 20)
    arm = Arm(payload=payloads)
    path = clamped_spline(grid[-1], 3, plan)
    law = pd_law(path, Arm(), *GAINS)
    states = states_under(arm, law, path.t, Q0, np.zeros(2), grid, len(payloads), rtol)
    torque = np.stack([law(t, states[:, i, :2], states[:, i, 2:]) for i, t in enumerate(grid)],
                      axis=1)  # fmt: skip
    return _quantities(weights, states, arm.joints(states[..., :2]), torque)


def test_a_closed_loop_plan_meets_the_tolerance_in_its_states_and_torques() -> None:
    """A PD-tracked path (uncertain payload): its states, geometry and commanded torques
    all vary, and the chosen order gets them right."""
    built, outcome, selection = plan_auto_order(load_problem(PAPER, (*CLOSED, *AUTO)))
    assert outcome.result.status == "converged", outcome.result.message
    plan = outcome.result.control_points
    tight = _closed_loop_truth(plan, built.grid, 1e-10)
    loose = _closed_loop_truth(plan, built.grid, 1e-8)
    # The difference bounds the error of the run at 1e-8, a fortiori of the one at 1e-10.
    allowance = max(_errors(loose, tight).values()) + rounding_tolerance(1.0, 1000)
    true_errors = {
        trial.order: max(_errors(_surrogate(CLOSED, trial.order, plan), tight).values())
        for trial in selection.trials
    }
    assert "torque" in _errors(_surrogate(CLOSED, 2, plan), tight)
    assert selection.met
    _check_orders(selection.trials, true_errors, allowance)


URDF_PROBLEM = Path(__file__).resolve().parent / "data" / "urdf-problems" / "paper-2link.yaml"


def test_the_estimate_bounds_the_joint_limit_rows_of_a_urdf_arm() -> None:
    """The paper's arm as a URDF (the same dynamics in the x-z plane, tests/
    test_planar_as_urdf.py), whose joint limits make q and qd after t = 0 constraint
    statistics: at the default plan, order p's error estimate (order_accuracy, p vs
    p + 1) bounds the true error of those statistics (the closed-form planar arm on a
    40-point Gauss rule of the payload). A full `order: auto` solve of it is too slow for
    the suite (orders up to 11 at tolerance 1e-3)."""
    base = ("task.time_points=41", "controls.control_points=8")
    builts = {p: build(load_problem(URDF_PROBLEM, (*base, f"uncertainty.order={p}")))
              for p in (3, 4, 5)}  # fmt: skip
    grid = builts[3].grid
    plan = initial_plan(builts[3])
    payloads, weights = gauss_uniform(0.5, 1.5, 40)
    torque = clamped_spline(grid[-1], 3, plan)

    def truth(rtol: float):
        states = open_loop_states(Arm(payload=payloads), torque, Q0, np.zeros(2), grid,
                                  len(payloads), rtol)  # fmt: skip
        return weighted_mean_std(weights, states[:, 1:])

    (true_mean, true_std), (loose_mean, loose_std) = truth(1e-12), truth(1e-10)
    spread = float(np.max(true_std))
    # The truth's own error: bounded by the difference of the two runs (as above).
    allowance = float(np.max(np.maximum(np.abs(loose_mean - true_mean),
                                        np.abs(loose_std - true_std)))) / spread  # fmt: skip
    for order in (3, 4):
        estimate, _ = order_accuracy(builts[order], builts[order + 1], plan)
        nlp = planning_problem(builts[order])
        mean, std = nlp.mean_std(nlp.coefficients(nlp.formulation.outputs(plan).states[:, 1:]))
        error = float(np.max(np.maximum(np.abs(mean - true_mean), np.abs(std - true_std))))
        error /= spread
        assert error > TOLERANCE  # the joint-limit rows need more than these orders
        assert estimate + allowance >= error, (order, estimate, error)
