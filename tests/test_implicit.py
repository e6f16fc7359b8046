"""The linearly implicit closed-loop integrator (`motionuq.models.implicit`).

1. The tableaus: L-stable (R(z) -> 0 as z -> -inf, |R| <= 1 on the left half-plane) and
   of their order on y' = lambda (y - sin t) + cos t (solution sin t), non-stiff and stiff,
   the W-method written here in a few lines from its defining equations.
2. The URDF stepper is that W-method: `UrdfSystems.motion` (an armatured ABA a stage, the
   compiled stage sums) against the scheme written plainly with Pinocchio's mass matrix
   and a dense solve of (I - h gamma T) k = f + h T g.
3. Its tangents are the derivatives of the discrete map: central differences, on gains
   stiff enough that RK4 at the same step diverges.
4. The closed-loop formulation with it: its outputs' tangents (the drive's time column
   included) against central differences; the nominal arm tracks its path (the exact
   solution) and every arm agrees with DOP853 at rtol 1e-10 to the error the step-halving
   estimate gives, far inside the replay rule's tolerance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from motionuq.errors import SimulationError
from motionuq.models.base import JointFeedback
from motionuq.models.implicit import (
    W_TABLEAUS,
    LinearlyImplicitIntegrator,
    accurate_step,
    w_stability_function,
)
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.nlp import assemble
from motionuq.nlp.closedloop import ClosedLoopFormulation
from motionuq.planning.record import REPLAY_TOLERANCE
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
CLOSED = ("formulation=inverse", "controller.kind=pd", "controller.kp=[400, 200]",
          "controller.kd=[40, 20]", "numerics.closed_loop_integrator=implicit")  # fmt: skip
PROBLEMS = {
    "urdf": (TEST_ARM, CLOSED),
    "planar": (PAPER, (*CLOSED, "controls.control_points=10", "task.time_points=21",
                       "uncertainty.order=2")),
}  # fmt: skip


def _scalar_error(name: str, lam: float, h: float) -> float:
    """|y(1) - sin 1| of the W-method on y' = lam (y - sin t) + cos t, y(0) = 0, with T = lam
    and the time column T_t = -lam cos t_n (the stiff part of df/dt, at the step start)."""
    tab = W_TABLEAUS[name]
    weights = tab.gamma + tab.gamma_off.sum(axis=1)
    y, t = 0.0, 0.0
    for _ in range(round(1.0 / h)):
        k = np.zeros(tab.n_stages)
        for i in range(tab.n_stages):
            stage = y + h * (tab.alpha[i, :i] @ k[:i])
            rhs = lam * (stage - np.sin(t + tab.c[i] * h)) + np.cos(t + tab.c[i] * h)
            rhs += h * lam * (tab.gamma_off[i, :i] @ k[:i]) - h * weights[i] * lam * np.cos(t)
            k[i] = rhs / (1.0 - h * tab.gamma * lam)
        y += h * (tab.b @ k)
        t += h
    return abs(y - np.sin(1.0))


@pytest.mark.parametrize("name", sorted(W_TABLEAUS))
def test_w_tableaus_are_l_stable_and_of_their_order(name: str) -> None:
    tab = W_TABLEAUS[name]
    # Consistency: b sums to 1 (a few roundings of O(1) coefficients).
    assert abs(tab.b.sum() - 1.0) < 1e-13
    # L-stable: R(z) = O(1/z) far out, |R| <= 1 on a grid of the left half-plane.
    assert abs(w_stability_function(tab, -1e9)) < 1e-6
    side = np.linspace(0.0, 200.0, 81)
    worst = max(abs(w_stability_function(tab, complex(-x, y))) for x in side for y in side)
    assert worst <= 1.0 + 1e-12
    # Order: halving the step divides the non-stiff error by ~2^order (taken over three
    # halvings, at least 2^(order - 0.3) each), and a stiff problem (lam = -1e5) stays at
    # least second order (without the time column it is first order: ratios ~2).
    steps = (0.05, 0.025, 0.0125, 0.00625)
    for lam, order in ((-1.0, tab.order), (-1e5, 2)):
        errors = np.array([_scalar_error(name, lam, h) for h in steps])
        ratios = errors[:-1] / errors[1:]
        assert np.all(ratios >= 2.0 ** (order - 0.3)), (lam, errors)


def test_accurate_step_is_the_shortest_knot_interval_over_the_rule() -> None:
    from motionuq.models.implicit import STEPS_PER_KNOT

    knots = np.array([0.0, 0.0, 0.3, 0.5, 1.0, 1.0])
    assert accurate_step(knots, 1.0, None) == pytest.approx(0.2 / STEPS_PER_KNOT, rel=1e-13)
    assert accurate_step(knots, 1.0, 1e-3) == 1e-3  # exact: the cap itself


@pytest.fixture(scope="module")
def arm():
    """The test arm's two robots (sample 0 the nominal)."""
    built = assemble.build(load_problem(TEST_ARM, CLOSED))
    theta = np.array([_nominal(built), built.gpc.theta[-1]])
    return built, built.model.systems(theta)


def _nominal(built) -> np.ndarray:
    return np.array([built.problem.nominal_value(path) for path in built.model.uncertain_paths])


def _plain_w_method(systems, integrator, torque, feedback) -> np.ndarray:
    """States (n_s, n_steps + 1, 2n) of the W-method from its defining equations: f from
    Pinocchio's mass matrix (crba) and nonlinear effects, T = [[0, I], [-M^-1 Kp, -M^-1 D]]
    at each stage's q, a dense solve of (I - h gamma T) k = f + h T g."""
    tab = integrator.tableau
    n = systems.n_joints
    out = []
    for s, (model, data) in enumerate(zip(systems.models, systems.datas, strict=True)):
        damping = systems.damping[s] + feedback.kd
        x = systems.x0[s].copy()
        states = [x.copy()]
        for step, h in enumerate(integrator.steps):
            k = np.zeros((tab.n_stages, 2 * n))
            for i in range(tab.n_stages):
                stage = x + h * (tab.alpha[i, :i] @ k[:i])
                g = tab.gamma_off[i, :i] @ k[:i]
                q, v = stage[:n], stage[n:]
                mass = pin.crba(model, data, q)
                mass = np.triu(mass) + np.triu(mass, 1).T
                effects = pin.nonLinearEffects(model, data, q, v)
                inverse = np.linalg.inv(mass)
                tau = torque[step, i, :, 0] - damping * v - feedback.kp * q
                f = np.concatenate([v, inverse @ (tau - effects)])
                jac = np.block([[np.zeros((n, n)), np.eye(n)],
                                [-inverse * feedback.kp, -inverse * damping]])  # fmt: skip
                k[i] = np.linalg.solve(np.eye(2 * n) - h * tab.gamma * jac, f + h * jac @ g)
            x = x + h * (tab.b @ k)
            states.append(x.copy())
        out.append(states)
    return np.array(out)


@pytest.mark.parametrize("method", sorted(W_TABLEAUS))
def test_urdf_motion_is_the_w_method_written_plainly(arm, method: str) -> None:
    _, systems = arm
    grid = np.linspace(0.0, 0.2, 5)
    integrator = LinearlyImplicitIntegrator(grid, [0.07], method, max_step=0.02)
    rng = np.random.default_rng(3)
    torque = rng.normal(size=(integrator.n_steps, integrator.tableau.n_stages, 2, 1)) * 3.0
    feedback = JointFeedback(kp=np.array([400.0, 200.0]), kd=np.array([40.0, 20.0]))
    got = systems.motion(integrator, torque, feedback).states.value
    plain = _plain_w_method(systems, integrator, torque, feedback)
    expected = plain[:, np.concatenate([[0], integrator.grid_index[1:]])]
    # The armatured ABA solves (M + A) kv = r, the plain form (I - h gamma T) k = f + h T g
    # with M^-1 formed: the same numbers in another order. Rounding of a 4x4 solve of
    # condition <= 1e4 on states and slopes of size <= 1e2 over ~30 stages: far below 1e-9.
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


def test_urdf_implicit_tangents_equal_central_differences(arm) -> None:
    _, systems = arm
    grid = np.linspace(0.0, 0.3, 7)
    integrator = LinearlyImplicitIntegrator(grid, None, "ros34pw2", max_step=0.025)
    n_stages = integrator.tableau.n_stages
    # Damping 20x the elbow's: |lambda| h ~ 60 on the fast mode, where RK4 diverges.
    feedback = JointFeedback(kp=np.array([2000.0, 1000.0]), kd=np.array([400.0, 200.0]))
    rk4 = FixedStepIntegrator(grid, None, "rk4", max_step=0.025)
    hold = systems.inverse_dynamics(systems.x0[:, :2], np.zeros((2, 2)), np.zeros((2, 2)))[0]
    with pytest.raises(SimulationError, match="non-finite"):
        systems.motion(rk4, np.broadcast_to(hold[:, None], (rk4.n_steps, 4, 2, 1)).copy()
                       + 0.0, feedback)  # fmt: skip
    rng = np.random.default_rng(8)
    n_dir = 3
    torque = np.empty((integrator.n_steps, n_stages, 2, 1 + n_dir))
    drive = hold + feedback.kp * systems.x0[0, :2]
    torque[..., 0] = drive + 5.0 * np.sin(11.0 * integrator.stage_times)[..., None]
    torque[..., 1:] = rng.normal(size=(integrator.n_steps, n_stages, 2, n_dir)) * 10.0
    motion = systems.motion(integrator, torque, feedback)
    assert np.all(np.isfinite(motion.states.value))
    h = 1e-4
    for d in range(n_dir):
        step = h * torque[..., 1 + d : 2 + d]
        plus = systems.motion(integrator, torque[..., :1] + step, feedback)
        minus = systems.motion(integrator, torque[..., :1] - step, feedback)
        for name in ("states", "tip"):
            fd = (getattr(plus, name).value - getattr(minus, name).value) / (2 * h)
            tangent = getattr(motion, name).tangent[..., d]
            # Central differences of a smooth map: truncation h^2 |x'''| / 6 with |x'''|
            # (third derivative along a unit-size torque direction) <= 1e2 of the tangent's
            # scale: <= 1e-6 of it; rounding u |x| / h ~ 1e-11.
            scale = np.abs(tangent).max()
            np.testing.assert_allclose(tangent, fd, rtol=0, atol=1e-6 * scale)


def _closed_loop(built, theta: np.ndarray, max_step: float | None) -> ClosedLoopFormulation:
    return ClosedLoopFormulation(
        built.model, built.spline, built.grid, theta, built.environment,
        q0=built.model.q0, qd0=built.model.qd0, qf=np.array(built.problem.task.qf),
        qdf=np.array(built.problem.task.qdf), feedback=built.feedback, max_step=max_step,
        integrator="implicit",
    )  # fmt: skip


@pytest.fixture(scope="module", params=sorted(PROBLEMS))
def formulation(request):
    """The test arm's (URDF) and the paper arm's (planar kernel) closed loop on two arms,
    the nominal one and a collocation node, at the problem's own step (`assemble.max_step`:
    at most duration / 200)."""
    built = assemble.build(load_problem(*PROBLEMS[request.param]))
    theta = np.array([_nominal(built), built.gpc.theta[-1]])
    return built, _closed_loop(built, theta, assemble.max_step(built.problem))


def test_closed_loop_outputs_tangents_equal_central_differences(formulation) -> None:
    built, form = formulation
    assert isinstance(form.integrator, LinearlyImplicitIntegrator)
    plan = initial_plan(built)
    tangents = form.outputs(plan, with_directions=True)
    x0 = form.decision_of(plan)
    rng = np.random.default_rng(2)
    direction = rng.normal(size=x0.shape)
    h = 1e-5
    plus = form.outputs(form.plan_of(x0 + h * direction))
    minus = form.outputs(form.plan_of(x0 - h * direction))
    for name in ("states", "tip", "torque"):
        fd = (getattr(plus, name) - getattr(minus, name)) / (2 * h)
        dual = getattr(tangents, f"{name}_dual")
        tangent = dual.tangent @ direction
        # Truncation h^2 |x'''| / 6 <= 1e-8 of the tangent's scale (|x'''| <= 1e2 of it
        # along a unit direction), rounding u |x| / h ~ 1e-10 of it.
        scale = np.abs(tangent).max()
        np.testing.assert_allclose(tangent, fd, rtol=0, atol=1e-7 * scale)


def test_closed_loop_is_accurate_against_the_reference(formulation) -> None:
    """On the initial plan: the nominal arm follows its path (the exact solution), and
    every arm agrees with DOP853 at rtol 1e-10 to within twice the step-halving estimate
    |x_h - x_{h/2}| (for a method of order >= 2 the error of x_h is at most 4/3 of it, up
    to higher-order terms), which is itself far inside REPLAY_TOLERANCE."""
    from motionuq.checks.replay import TrackingLaw
    from motionuq.models.reference import reference_closed_loop

    built, form = formulation
    plan = initial_plan(built)
    n = built.model.n_joints
    states = form.outputs(plan).states
    half = _closed_loop(built, form.theta, 0.5 * float(form.integrator.steps.max()))
    assert half.integrator.n_steps > form.integrator.n_steps
    estimate = np.abs(states - half.outputs(plan).states).max()
    unbounded = np.full(n, np.inf)
    law = TrackingLaw(built.spline.spline(plan), built.model.nominal(), built.feedback.kp,
                      built.feedback.kd, -unbounded, unbounded)  # fmt: skip
    systems = form.systems
    truth = np.moveaxis(
        reference_closed_loop(systems, law, law.breakpoints, systems.x0, built.grid), 1, 0
    )
    # The reference's own error: rtol 1e-10 of states of size <= 10, accumulated over the
    # ~20 restarts at knots and grid points: <= 1e-8.
    error = np.abs(states - truth).max()
    assert error <= 2.0 * estimate + 1e-8, (error, estimate)
    assert estimate <= 0.1 * REPLAY_TOLERANCE
    # The nominal arm (its feedforward is its own inverse dynamics) tracks q_ref exactly.
    q_ref, qd_ref, _ = form.path(plan)
    path_error = max(np.abs(states[0, :, :n] - q_ref).max(),
                     np.abs(states[0, :, n:] - qd_ref).max())  # fmt: skip
    assert path_error <= 2.0 * estimate + 1e-8


def test_planar_kernel_is_the_urdf_steppers_w_method() -> None:
    """The planar kind's W-method kernel (absolute angles, Cholesky of H + A) against the
    URDF stepper (Pinocchio's armatured ABA) on the same two-link arm from a URDF: two
    engines, one scheme; values and tangents, on gains RK4 could not step."""
    from test_urdf_dynamics import planar_arm, planar_spec

    from motionuq.models.planar.model import PlanarSystems
    from motionuq.models.urdf.model import UrdfModel

    model = UrdfModel.from_spec(planar_spec(), [0.3, -0.4], uncertain_paths=("payload.mass",))
    payloads = np.array([0.2, 1.4])
    systems = model.systems(payloads[:, None])
    planar = PlanarSystems(planar_arm(payloads), systems.x0)
    integrator = LinearlyImplicitIntegrator(np.linspace(0.0, 0.5, 6), [0.23], "ros34pw2",
                                            max_step=0.02)  # fmt: skip
    rng = np.random.default_rng(5)
    torque = np.empty((integrator.n_steps, 4, 2, 4))
    torque[..., 0] = np.array([25.0, 6.0]) * np.cos(3 * integrator.stage_times)[..., None]
    torque[..., 1:] = rng.normal(size=(integrator.n_steps, 4, 2, 3))
    feedback = JointFeedback(kp=np.array([4000.0, 2000.0]), kd=np.array([400.0, 200.0]))
    ours = systems.motion(integrator, torque, feedback)
    theirs = planar.motion(integrator, torque, feedback)
    # Rounding of two formulations (relative vs absolute angles, ABA vs a Cholesky solve of
    # condition <= 1e3) through 28 steps of 4 stages: values of order 1, tangents of order
    # 1e-2..1: far below 1e-9.
    pairs = [
        (ours.states.value, theirs.states.value),
        (ours.states.tangent, theirs.states.tangent),
        (ours.tip.value[..., [0, 2]], theirs.tip.value),
        (ours.tip.tangent[..., [0, 2], :], theirs.tip.tangent),
    ]
    for got, expected in pairs:
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9)


def test_graded_start_keeps_every_node_and_grows_the_steps_geometrically() -> None:
    from motionuq.models.implicit import GRADING_RATIO

    grid = np.linspace(0.0, 1.0, 11)
    regular = LinearlyImplicitIntegrator(grid, [0.33], "ros34pw2", max_step=0.02)
    graded = LinearlyImplicitIntegrator(grid, [0.33], "ros34pw2", max_step=0.02,
                                        graded_start=6)  # fmt: skip
    end = 0.02 / (GRADING_RATIO - 1.0)  # the graded span's length, about
    later = regular.nodes[regular.nodes >= end]
    assert set(later) <= set(graded.nodes)  # exact: the regular nodes after it, kept
    assert np.array_equal(graded.nodes[graded.grid_index], grid)  # exact: grid times kept
    assert 0.33 in set(graded.nodes)  # exact: the knot, kept
    steps = graded.steps
    # The first step is the largest over 2^6, step k at most that times ratio^k (a kept
    # grid time or knot only splits one), none beyond the regular step (rounding of a
    # cumulative sum of ~25 terms: below 1e-12 relative).
    assert steps[0] == pytest.approx(0.02 / 64, rel=1e-12)
    k = np.arange(len(steps))
    bound = np.minimum(0.02 / 64 * GRADING_RATIO**k, 0.02)
    assert np.all(steps <= bound * (1 + 1e-12))
    assert len(graded.steps) < len(regular.steps) + 50


def test_an_implicit_closed_loop_plan_is_converged_and_true(tmp_path: Path) -> None:
    """Through `motionuq solve`: the test arm tracked by PD (default gains), integrated
    by the W-method, converges (exit 0) with its collocation systems replayed on the true
    dynamics far inside the replay rule's tolerance, to the explicit loop's optimum
    within 0.1 % of effort (issue 20's acceptance)."""
    from typer.testing import CliRunner

    from motionuq import cli
    from motionuq.output import hdf5

    base = ("formulation=inverse", "controller.kind=pd", "uncertainty.order=1")
    records = {}
    for integrator in ("implicit", "explicit"):
        out = tmp_path / integrator
        args = ["solve", str(TEST_ARM), "-o", str(out), "--no-figures", "-q"]
        for override in (*base, f"numerics.closed_loop_integrator={integrator}"):
            args += ["--set", override]
        result = CliRunner().invoke(cli.app, args)
        assert result.exit_code == 0, result.output
        records[integrator] = hdf5.read_plan(out / "test-arm.h5")
    implicit, explicit = records["implicit"], records["explicit"]
    assert implicit.status == "converged"
    assert implicit.attrs["integration_method"] == "ros34pw2"
    assert implicit.attrs["replay_state_error"] <= 0.1 * REPLAY_TOLERANCE
    effort = {k: float(r.objective["total"]) for k, r in records.items()}
    assert abs(effort["implicit"] / effort["explicit"] - 1.0) <= 1e-3, effort
    assert explicit.attrs["integration_method"] != "ros34pw2"


def test_the_step_rule_keeps_the_largest_step_that_meets_its_tolerance() -> None:
    """`motionuq.nlp.steprule.choose_step` on the paper arm's closed loop along its initial
    plan, with a tolerance 20x below the knot rule's estimate (so it must shrink the
    step): the step kept meets it, every larger step tried misses it, the formulation
    built with it (`Built.implicit_step`) steps at it, and its step-doubling estimate is
    within 2x of the true error against DOP853 at rtol 1e-10 both ways."""
    import dataclasses

    from motionuq.nlp import steprule
    from motionuq.planning.record import replay_state_error

    built = assemble.build(load_problem(*PROBLEMS["planar"]))
    plan = initial_plan(built)
    knot = steprule.choose_step(built, plan)
    tolerance = knot.tried[knot.knot_step] / 20.0
    choice = steprule.choose_step(built, plan, tolerance)
    assert choice.step < choice.knot_step and choice.estimate <= tolerance
    assert all(error > tolerance for step, error in choice.tried.items() if step > choice.step)
    fixed = dataclasses.replace(built, implicit_step=choice.step)
    problem = assemble.planning_problem(fixed)
    assert problem.formulation.integrator.steps.max() <= choice.step * (1.0 + 1e-12)
    truth = replay_state_error(fixed, problem, plan, problem.evaluate(plan).outputs)
    # Step doubling of an order >= 2 method: the error of x_h is 4/3 (order 2) to 8/7
    # (order 3) of |x_h - x_{h/2}|, up to higher-order terms (held at 2x both ways; the
    # estimate takes 4/3); the reference's own error (rtol 1e-10, ~30 restarts) <= 1e-8.
    assert truth <= 2.0 * choice.estimate + 1e-8
    assert truth >= 0.5 * choice.estimate - 1e-8


def test_the_closed_loop_integrator_defaults_to_implicit_for_a_urdf_robot_only() -> None:
    """`numerics.closed_loop_integrator` unset: implicit for a URDF robot, explicit for a
    planar arm (the paper's numbers rest on it); set, it is what the file says."""
    base = ("formulation=inverse", "controller.kind=pd")
    urdf = load_problem(TEST_ARM, base).numerics.closed_loop_integrator
    planar = load_problem(PAPER, base).numerics.closed_loop_integrator
    chosen = load_problem(TEST_ARM, (*base, "numerics.closed_loop_integrator=explicit"))
    assert (urdf, planar, chosen.numerics.closed_loop_integrator) == (
        "implicit", "explicit", "explicit")  # exact: names
