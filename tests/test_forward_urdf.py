"""Open-loop (forward) plans of spatial robots: never a confident plan the true dynamics
do not follow.

A forward plan's statistics rest on the planner's fixed-step propagation of the
collocation systems. `plan_record` replays the same systems on the true dynamics (the
adaptive reference integrator) and `judge_accuracy` makes a converged plan `inaccurate`
when the two differ by more than REPLAY_TOLERANCE = 1e-4 rad or rad/s. Measured on the
Panda's open-loop problem (tests/data/urdf-problems/panda.yaml, formulation forward, on 2
cores): `motionuq solve` ends `infeasible` (exit 1) after 3 min 7 s, its best plan 38.5
rad/s past a joint's velocity limit, and the two integrations of that plan differ by 72
rad (the robot falls under gravity; open loop amplifies every integration error), so no
status of that problem could be `converged`. The tests use small deterministic
problems (11 grid points, one system) that run in about a second.
"""

from __future__ import annotations

import numpy as np
from integration_bounds import (
    RICHARDSON_SAFETY,
    richardson_error,
    stepping_rounding,
    tighter_run_error,
)
from scipy.integrate import solve_ivp
from tests_support import ROOT, rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.models.reference import REFERENCE_ATOL, REFERENCE_RTOL
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5
from motionuq.planning.planner import plan
from motionuq.planning.record import REPLAY_TOLERANCE, judge_accuracy, outcome_record, plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
PANDA = ROOT / "tests" / "data" / "urdf-problems" / "panda.yaml"
SMALL = ("uncertainty=null", "task.time_points=11")
# One classical Runge-Kutta step per grid interval (0.1 s; the grid caps the 0.25 s
# step): the discrete dynamics SLSQP converges on are not the robot's (measured: 0.098
# rad/s apart at the plan).
COARSE = ("numerics.method=rk4", "numerics.max_step=0.25")


def _reference_states(
    built, control_points: np.ndarray, rtol: float = 1e-11, atol: float = 1e-12
) -> np.ndarray:
    """The nominal robot's states (n_t, 2n) under the torque spline, integrated here by
    scipy's DOP853 (default rtol 1e-11) in one piece across the knots (the replay restarts
    at each knot: an independent integration)."""
    systems = built.model.nominal()
    spline = built.spline.spline(control_points)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return systems.state_derivative(x[None], spline(t)[None])[0]

    solution = solve_ivp(rhs, (0.0, built.duration), systems.x0[0], method="DOP853",
                         t_eval=built.grid, rtol=rtol, atol=atol)  # fmt: skip
    assert solution.success
    return solution.y.T


def test_a_forward_plan_the_robot_does_not_follow_is_inaccurate():
    """SLSQP converges on the coarse discrete dynamics; the record says the plan is not
    the robot's, with the difference, which matches an integration of our own within both
    integrations' errors (against a difference of 0.1)."""
    built = build(load_problem(TEST_ARM, overrides=(*SMALL, *COARSE)))
    outcome = plan(built)
    assert outcome.result.status == "converged"
    record = outcome_record(built, outcome)
    assert record.status == "inaccurate"
    assert "replayed on the true dynamics" in record.message
    points = outcome.result.control_points
    propagated = planning_problem(built).evaluate(points).outputs.states[0]
    reference = _reference_states(built, points)
    difference = np.max(np.abs(reference - propagated))
    assert difference > 100 * REPLAY_TOLERANCE
    # Both are max |propagated - x| over the grid, x the replay or our reference: they
    # differ by at most max |replay - reference| <= E(replay) + E(reference). The replay
    # runs at REFERENCE_RTOL: E <= 3 |run - 10x tighter run| for our run at those
    # tolerances (see the next test), E(reference) <= 2 |that run - reference|.
    loose = _reference_states(built, points, REFERENCE_RTOL, REFERENCE_ATOL)
    spread = float(np.max(np.abs(loose - reference)))
    bound = 3 * spread + tighter_run_error(loose, reference) + rounding_tolerance(difference)
    assert abs(record.attrs["replay_state_error"] - difference) <= bound


def test_the_same_plan_at_the_default_step_stays_converged():
    """With the default step (duration / 200, DOP853) the propagation is the robot's to
    within its error bound and the converged status stands: the record's replay error is
    at most the propagation's error (step doubling) plus the replay's own."""
    built = build(load_problem(TEST_ARM, overrides=SMALL))
    outcome = plan(built)
    record = outcome_record(built, outcome)
    assert record.status == "converged", record.message
    points = outcome.result.control_points
    nlp = planning_problem(built)
    integrator = nlp.formulation.integrator
    propagated = nlp.evaluate(points).outputs.states[0]
    # The fixed-step run's error by halving its step (order 8; integration_bounds), plus
    # its rounding over the steps.
    step = f"numerics.max_step={built.duration / (2 * integrator.n_steps)}"
    halved = build(load_problem(TEST_ARM, overrides=(*SMALL, step)))
    half = planning_problem(halved)
    assert half.formulation.integrator.n_steps == 2 * integrator.n_steps
    scale = float(np.max(np.abs(propagated)))
    propagation_error = RICHARDSON_SAFETY * richardson_error(
        propagated, half.evaluate(points).outputs.states[0], 8
    ) + stepping_rounding(scale, integrator.n_steps, integrator.tableau.n_stages)
    # The replay's error (DOP853 at REFERENCE_RTOL): that of our run at the same
    # tolerances, at most 3 |run - run at 10x tighter| (E(tight) <= 2 |loose - tight|,
    # tighter_run_error, and E(loose) <= |loose - tight| + E(tight)).
    loose = _reference_states(built, points, REFERENCE_RTOL, REFERENCE_ATOL)
    tight = _reference_states(built, points, REFERENCE_RTOL / 10, REFERENCE_ATOL / 10)
    replay_error = float(np.max(np.abs(loose - tight))) + tighter_run_error(loose, tight)
    assert record.attrs["replay_state_error"] <= propagation_error + replay_error
    assert propagation_error + replay_error < REPLAY_TOLERANCE / 100  # far from the rule


def test_the_command_exits_1_with_the_reason(tmp_path):
    """`motionuq solve` of the coarse problem: exit 1, the file's status `inaccurate` and
    its message naming the replay."""
    runner = CliRunner()
    args = ["solve", str(TEST_ARM), "-o", str(tmp_path), "--no-figures", "-q"]
    for override in (*SMALL, *COARSE):
        args += ["--set", override]
    result = runner.invoke(cli.app, args)
    assert result.exit_code == 1, result.output
    record = hdf5.read_plan(tmp_path / "test-arm.h5")
    assert record.status == "inaccurate"
    assert "fixed-step propagation" in record.message


def test_the_pandas_open_loop_plan_is_not_confident():
    """The upright Panda, open loop: a plan claimed converged at the default step (0.01 s)
    is turned `inaccurate` (the two integrations of the inverse-dynamics guess differ by
    2e-3 rad, measured); with a step four times smaller they agree to ~1e-6 and the claim
    stands. The rule is about the propagation, not the robot."""
    claims = {}
    for step in ("0.01", "0.0025"):
        built = build(load_problem(PANDA, overrides=(*SMALL, f"numerics.max_step={step}")))
        record = plan_record(built, initial_plan(built), "converged", "claimed")
        claims[step] = judge_accuracy(record, built.max_loo_error)
    assert claims["0.01"].status == "inaccurate"
    assert claims["0.01"].attrs["replay_state_error"] > 10 * REPLAY_TOLERANCE
    assert claims["0.0025"].status == "converged"
    assert claims["0.0025"].attrs["replay_state_error"] < REPLAY_TOLERANCE / 10


def test_nothing_integrated_nothing_to_replay():
    """The inverse formulation's states are its planned path: the replay error is 0."""
    built = build(load_problem(TEST_ARM, overrides=(*SMALL, "formulation=inverse")))
    record = plan_record(built, initial_plan(built), "converged", "")
    # exact: with no integrator the error is the literal 0.0, not a computed difference.
    assert record.attrs["replay_state_error"] == 0.0


def test_open_loop_torques_of_the_nominal_payload_fail_every_other_payload():
    """Why the Panda needs a path plan: the torques exact for a 1.5 kg payload (the
    nominal inverse dynamics of the rest-to-rest path, on a 1 ms grid, a C2 cubic between)
    run open loop by DOP853 (rtol 1e-10) over Pinocchio's ABA. The nominal robot arrives
    (measured 6e-5 m off: the cubic's torque error, amplified by the upright arm's unstable
    modes); 0.5 and 2.5 kg end 0.58 and 1.05 m off target with collision spheres 0.53 and
    0.43 m through the table. The issue's independent-engine figures: 0.48-1.26 m."""
    from scipy.interpolate import CubicSpline

    from benchmarks.urdf import BASE_PROBLEM, problem_text
    from motionuq.dual import Dual
    from motionuq.spec.load import load_problem_text

    text = problem_text().replace("payload: {mass: 1.0", "payload: {mass: 1.5")
    built = build(load_problem_text(text, str(BASE_PROBLEM), ("formulation=inverse",)))
    path = planning_problem(built, deterministic=True).formulation.joint_path
    fine = np.linspace(0.0, built.duration, 2001)
    q, qd, qdd = path.at(initial_plan(built), path.designs(fine), None)
    nominal = built.model.nominal()
    tau = nominal.inverse_dynamics(q.value[:, None], qd.value[:, None], qdd.value[:, None])
    torque = CubicSpline(fine, tau[:, 0], axis=0)
    masses = np.array([0.5, 1.5, 2.5])
    systems = built.model.systems(masses[:, None])
    target = nominal.tip(np.asarray(built.problem.task.qf, dtype=float)[None, None])[0, 0]
    n = built.model.n_joints
    misses, depths = [], []
    for s in range(len(masses)):
        def rhs(t: float, x: np.ndarray, s: int = s) -> np.ndarray:
            return systems.state_derivative(np.tile(x, (len(masses), 1)), torque(t)[None])[s]

        solution = solve_ivp(rhs, (0.0, built.duration), systems.x0[s], method="DOP853",
                             t_eval=fine, rtol=1e-10, atol=1e-10)  # fmt: skip
        assert solution.success
        angles = solution.y[:n].T[None]
        misses.append(float(np.linalg.norm(nominal.tip(angles)[0, -1] - target)))
        clearances = built.environment.clearances(Dual(nominal.points(angles)))
        depths.append(float(clearances.wall.value.min()))
    assert misses[1] < 1e-3 and depths[1] > 0.0
    for k in (0, 2):
        assert misses[k] > 0.3 and depths[k] < -0.1, (masses[k], misses[k], depths[k])
