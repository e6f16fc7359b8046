"""The compiled (numba) integration kernel against the numpy right-hand sides, and the
product's default integration against the adaptive reference.

1. `PlanarSystems.integrate_absolute` runs `motionuq.models.planar.kernels` (loops, Cholesky);
   `FixedStepIntegrator.integrate` with `PlanarArm.absolute_state_derivative(_with_tangents)`
   runs the readable numpy equations (matrix inverse) through the same Runge-Kutta steps.
   Same arithmetic up to the order of operations, so every step agrees to rounding: the
   kernel's step from the numpy run's state at each node is within a derived one-step
   rounding bound (one_step_rounding) of the numpy run's next node, on 2- and 3-link
   batches with per-sample parameters and joint damping, with and without tangent
   columns. The environment switch MOTIONUQ_NUMBA=0 (read at import) is checked in a
   subprocess: the numpy path is selected and a whole propagation with sensitivities is
   the same to that rounding carried by the flow (switch_bound).
2. The default integration (`numerics.method` dop853, steps <= duration / 200, see
   `pipeline.max_step`) agrees with `reference_trajectory` (scipy DOP853, rtol 1e-10,
   restarted at knots) on the grid, every state of every collocation sample of the paper
   problem, for its default (torque-saturated) plan and for random plans: the product
   requirement is 1e-6 (docs/method.md states ~1e-8). Each plan is held to its own bound:
   the fixed step's step-doubling estimate plus the reference's error (2x its distance to
   a 10x looser run) plus rounding (tests/integration_bounds), and that bound must meet
   the requirement. tests/test_integrate.py compares every selectable method at this step
   with a tighter reference.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from integration_bounds import (
    RICHARDSON_SAFETY,
    halved_knots,
    propagated_rounding,
    richardson_error,
    stepping_rounding,
    tighter_run_error,
)
from tests_support import ROUNDING_FLOOR, UNIT_ROUNDOFF

from motionuq.checks.montecarlo import true_trajectories
from motionuq.dual import COMPLEX_STEP
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar import model as planar_model
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.model import PlanarSystems
from motionuq.models.reference import REFERENCE_ATOL, REFERENCE_RTOL, reference_trajectory
from motionuq.nlp.assemble import DEFAULT_STEPS_PER_TASK, build, formulation, max_step
from motionuq.nlp.splines import ClampedSpline
from motionuq.planning.starts import initial_plan
from motionuq.spec import DEFAULT_METHOD, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"

# The product requirement on the default integration [rad, rad/s]: within 1e-6 of the
# reference on every state. The tests below hold it to a bound derived for each plan
# (reference_bound) and check that this bound meets the requirement.
REQUIREMENT = 1e-6


def test_numba_kernel_is_in_use():
    """Otherwise the comparisons below would compare the numpy path with itself."""
    if os.environ.get("MOTIONUQ_NUMBA", "1") == "0":
        pytest.fail("MOTIONUQ_NUMBA=0 is set: the kernel tests need the compiled path")
    assert planar_model.KERNELS is not None


# ---------------------------------------------------------------------------- kernel vs numpy


def integrate_arm(integrator, arm, y0, forces):
    """The compiled path: absolute states and tangents (n_t, n_s, 2n, n_col)."""
    return PlanarSystems(arm, y0[..., 0]).integrate_absolute(integrator, y0, forces)


def arm_batch(n_joints: int, n_samples: int, seed: int) -> PlanarArm:
    """Arms with per-sample lengths, masses, payloads, gravity and non-zero joint damping;
    explicit centres of mass and inertias (not uniform rods) to exercise D in full."""
    rng = np.random.default_rng(seed)
    lengths = rng.uniform(0.4, 1.2, (n_samples, n_joints))
    masses = rng.uniform(0.5, 1.5, (n_samples, n_joints))
    params = ArmParameters.broadcast(
        n_samples,
        lengths,
        masses,
        com=lengths * rng.uniform(0.3, 0.7, (n_samples, n_joints)),
        inertia=masses * lengths**2 * rng.uniform(0.05, 0.12, (n_samples, n_joints)),
        payload=rng.uniform(0.2, 1.5, n_samples),
        gravity=rng.uniform(0.5, 9.81, n_samples),
        damping=rng.uniform(0.05, 0.5, (n_samples, n_joints)),
    )
    return PlanarArm(params)


def kernel_case(n_joints: int, seed: int, with_tangents: bool):
    """Integrator, arm, initial states/tangents (n_s, 2n, n_col) and generalised forces
    (n_steps, n_stages, n, n_col) of a random torque spline and its control-point tangents."""
    n_samples = 4
    duration = 1.0
    grid = np.linspace(0.0, duration, 41)
    spline = ClampedSpline(duration, degree=3, n_ctrl=8)
    integrator = FixedStepIntegrator(grid, spline.breakpoints, "dop853", duration / 200)
    arm = arm_batch(n_joints, n_samples, seed)
    rng = np.random.default_rng(100 + seed)
    control_points = rng.uniform(-2.0, 2.0, (spline.n_ctrl, n_joints))
    design = spline.design_matrix(integrator.stage_times)  # (n_steps, n_stages, n_ctrl)
    tau = design @ control_points  # (n_steps, n_stages, n)
    columns = [tau]
    if with_tangents:
        # d tau / d P[c, j] = B_c(t) e_j, one column per control point component.
        for c in range(spline.n_ctrl):
            for j in range(n_joints):
                tangent = np.zeros_like(tau)
                tangent[..., j] = design[..., c]
                columns.append(tangent)
    torques = np.stack(columns, axis=-1)  # (n_steps, n_stages, n, n_col)
    forces = PlanarArm.generalised_torque(np.moveaxis(torques, -1, -2))  # along joints
    forces = np.moveaxis(forces, -2, -1)
    n_col = forces.shape[-1]
    x0 = np.concatenate(
        [
            rng.uniform(-1.0, 1.0, (n_samples, n_joints)),
            rng.uniform(-0.5, 0.5, (n_samples, n_joints)),
        ],
        axis=1,
    )
    y0 = np.zeros((n_samples, 2 * n_joints, n_col))
    y0[..., 0] = PlanarArm.to_absolute(x0)
    if with_tangents:
        # Non-zero initial tangents too (the sensitivity equations are linear in them).
        y0[..., 1:] = 1e-2 * rng.standard_normal((n_samples, 2 * n_joints, n_col - 1))
    return integrator, arm, y0, forces


def one_step_rounding(integrator, arm, states, forces, steps=None) -> np.ndarray:
    """Bound (2n, n_col) on one step's |kernel - numpy| from the same state, relative to
    each state and column's scale (max over the times and samples of `states`, the run at
    the start of the given steps (default: every node), (n_steps, n_s, 2n, n_col)).

    Both paths run the same Runge-Kutta step; each rounds the stage sums and the update
    (s + 2 operations on operands up to the state's scale) and each of the s right-hand
    sides. One acceleration component of the right-hand side in absolute angles: per
    other joint a difference, its sin (4 ulps), a square and two products in the velocity
    sum and the damping sum (11 n), the gravity cos and product and the force (8), and the
    Cholesky solve with H = D cos(phi_k - phi_l) (cos and product, 6, and the n-term
    substitutions, 3 n): 14 n + 14 operations, whose result is off by cond(H) times their
    rounding. The tangent columns differentiate every term (product rule) and reuse the
    factor: 3x as many. A slope error moves the update by h sum |b_i| |k|, with |k| the
    largest slope at a node times 2 (the stages lie within one step of a node). Counted
    for both paths (2x). A relative error rho in the right-hand side moves a step by
    rho h |k|, so the bound detects rho above ~8u s (14 n + 14) cond(H) ~1e-10."""
    tableau = integrator.tableau
    n = arm.n_joints
    n_col = states.shape[-1]
    scale = np.max(np.abs(states), axis=(0, 1))
    scale = np.where(scale > 0, scale, 1.0)
    steps = range(integrator.n_steps) if steps is None else steps
    slopes = np.stack(
        [
            arm.absolute_state_derivative_with_tangents(states[k], forces[i, 0])
            for k, i in enumerate(steps)
        ]
    )
    h = float(np.max(integrator.steps))
    update = 2 * h * float(np.abs(tableau.b).sum()) * np.max(np.abs(slopes), axis=(0, 1)) / scale
    phi = states[:, :, :n, 0]
    cond = float(np.max(np.linalg.cond(arm.D * np.cos(phi[..., :, None] - phi[..., None, :]))))
    rhs_ops = (14 * n + 14) * np.where(np.arange(n_col) == 0, 1, 3)
    operations = (tableau.n_stages + 2) + tableau.n_stages * rhs_ops * cond * update
    return 2 * 4 * UNIT_ROUNDOFF * np.maximum(operations, ROUNDING_FLOOR / (4 * UNIT_ROUNDOFF))


def assert_every_step_matches(integrator, arm, y0, forces) -> np.ndarray:
    """The kernel's step from the numpy run's state at every node against the numpy run's
    next node, within one_step_rounding: the per-step maps agree to rounding. (Over the
    whole run the rounding is amplified by the flow, |Phi(t, s)| up to ~1e2 .. 1e3 here,
    and the worst-case bound sum_s |Phi(t, s)| x one step's comes to ~1e-8 .. 1e-5
    relative: the per-step test is the sharp one.) Returns the numpy run at every node."""
    every = FixedStepIntegrator(integrator.nodes, None, integrator.method, None)
    # exact: the grid is the node array itself, no knots, no split: the same nodes.
    np.testing.assert_array_equal(every.nodes, integrator.nodes)  # exact, above
    if y0.shape[-1] == 1:  # the numpy value path the product runs without tangents
        states = every.integrate(arm.absolute_state_derivative, y0[..., 0], forces[..., 0])
        states = states[..., None]
    else:
        states = every.integrate(arm.absolute_state_derivative_with_tangents, y0, forces)
    scale = np.max(np.abs(states), axis=(0, 1))
    bound = one_step_rounding(integrator, arm, states, forces) * np.where(scale > 0, scale, 1.0)
    for i in range(integrator.n_steps):
        one = FixedStepIntegrator(integrator.nodes[i : i + 2], None, integrator.method, None)
        kernel = integrate_arm(one, arm, np.ascontiguousarray(states[i]), forces[i : i + 1])[1]
        excess = np.abs(kernel - states[i + 1]) / bound
        worst = np.unravel_index(np.argmax(excess), excess.shape)
        assert excess[worst] <= 1.0, (
            f"step {i}: off by {excess[worst]:.3g} x the rounding bound "
            f"{bound[worst[1:]]:.3g} at (sample, state, column) {worst}"
        )
    return states


@pytest.mark.parametrize("n_joints", [2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_values_match_numpy_rhs(n_joints, seed):
    integrator, arm, y0, forces = kernel_case(n_joints, seed, with_tangents=False)
    assert arm.damping_abs is not None  # the damped equations are the ones under test
    kernel = integrate_arm(integrator, arm, y0, forces)  # (n_t, n_s, 2n, 1)
    assert kernel.shape == (len(integrator.grid), *y0.shape)
    states = assert_every_step_matches(integrator, arm, y0, forces)
    # The motion is not trivial (a zero state would agree for any kernel).
    assert np.max(np.abs(states[-1] - states[0])) > 0.1


@pytest.mark.parametrize("n_joints", [2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_tangents_match_numpy_sensitivity_rhs(n_joints, seed):
    integrator, arm, y0, forces = kernel_case(n_joints, seed, with_tangents=True)
    kernel = integrate_arm(integrator, arm, y0, forces)  # (n_t, n_s, 2n, 1 + n_dir)
    assert kernel.shape == (len(integrator.grid), *y0.shape)
    states = assert_every_step_matches(integrator, arm, y0, forces)
    assert np.min(np.max(np.abs(states[-1, ..., 1:]), axis=(0, 1))) > 1e-4  # every column moves


@pytest.mark.parametrize("n_joints", [2, 3])
@pytest.mark.parametrize("with_tangents", [False, True])
def test_side_by_side_is_one_by_one_bit_for_bit(n_joints, with_tangents):
    """`integrate_arm`'s two ways (samples one by one, samples side by side: the same
    operations on each sample in the same order) give the same bits, with joint damping
    and a PD stiffness, values and tangents; the dispatch picks one of them."""
    import numba

    from motionuq.models.planar import kernels

    integrator, arm, y0, forces = kernel_case(n_joints, 3, with_tangents)
    n_s = y0.shape[0]
    rng = np.random.default_rng(7)
    gains = rng.uniform(5.0, 50.0, (n_s, n_joints))
    difference = np.eye(n_joints) - np.eye(n_joints, k=-1)
    stiffness = np.einsum("ji,sj,jk->sik", difference, gains, difference)  # S^-T Kp S^-1
    record = np.full(integrator.n_steps + 1, -1, dtype=np.int64)
    record[integrator.grid_index] = np.arange(len(integrator.grid))
    tab = integrator.tableau
    args = tuple(np.ascontiguousarray(v, dtype=float) for v in (
        arm.D, arm.gravity_moment, arm.damping_abs))  # fmt: skip
    args = (*args[:3], True, np.ascontiguousarray(stiffness), True,
            np.ascontiguousarray(y0), np.ascontiguousarray(forces),
            np.ascontiguousarray(tab.a), np.ascontiguousarray(tab.b),
            np.ascontiguousarray(integrator.steps), record)  # fmt: skip
    one = kernels._integrate_one_by_one(*args)
    side = kernels._integrate_side_by_side(*args)
    assert np.all(np.isfinite(one)) and np.max(np.abs(one[-1] - one[0])) > 0.1
    if numba.config.USING_SVML:  # pragma: no cover - not in the locked environment
        pytest.skip("numba uses Intel SVML: the samples' cos and sin vectorised, other bits")
    assert np.array_equal(one, side)  # exact: the same operations in the same order
    assert np.array_equal(kernels.integrate_arm(*args), one)  # exact: one of the two


def test_kernel_tangents_are_derivatives_of_the_values():
    """The tangent columns are d(state)/dP of the value column (central differences of
    the kernel's own values; guards against both paths sharing one wrong equation)."""
    integrator, arm, y0, forces = kernel_case(3, 0, with_tangents=True)
    tangents = integrate_arm(integrator, arm, y0, forces)[..., 1:]
    direction = 5  # control point 1, joint 2
    h = 1e-6
    y0_values = y0[..., :1]
    shifted = []
    for sign in (1.0, -1.0):
        y_start = y0_values + sign * h * y0[..., 1 + direction : 2 + direction]
        f = forces[..., :1] + sign * h * forces[..., 1 + direction : 2 + direction]
        shifted.append(integrate_arm(integrator, arm, y_start, f)[..., 0])
    fd = (shifted[0] - shifted[1]) / (2 * h)
    exact = tangents[..., direction]
    # Central differences: O(h^2) truncation and eps/h ~ 1e-10 rounding on O(1) states.
    np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd)))


_NUMPY_PATH_SCRIPT = """
import json, sys
import numpy as np
from motionuq.models.planar import model as planar_model
from motionuq.nlp.assemble import build, formulation
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem
built = build(load_problem(sys.argv[1]))
control_points = initial_plan(built)
outputs = formulation(built).outputs(control_points, with_directions=True)
np.savez(sys.argv[2], states=outputs.states, control_points=control_points)
print(json.dumps({"kernels": planar_model.KERNELS is not None}))
"""


def switch_bound(prop, control_points) -> tuple[np.ndarray, np.ndarray]:
    """Bound on |compiled - numpy| over the whole propagation of the plan [relative
    states: rad, rad/s], values (2n,) and tangents (n_dir, 2n): one_step_rounding (at the
    grid times) carried by the flow (integration_bounds.propagated_rounding), the
    propagators Phi and Psi by differences of the compiled run (any accurate run gives
    the flow's sensitivity; its own rounding is ~u / ETA relative). A relative angle is
    the difference of two absolute ones: twice the absolute bound of its block."""
    eta = 1e-7
    systems, integrator = prop.systems, prop.integrator
    arm, n = systems.arm, systems.arm.n_joints
    design = prop.stage_design  # (n_steps, n_stages, n_ctrl)
    tau = design @ control_points
    columns = [tau]
    for c in range(prop.spline.n_ctrl):  # directions row-major over P: c * n + j
        for j in range(n):
            tangent = np.zeros_like(tau)
            tangent[..., j] = design[..., c]
            columns.append(tangent)
    forces = np.moveaxis(
        PlanarArm.generalised_torque(np.moveaxis(np.stack(columns, axis=-1), -1, -2)), -2, -1
    )
    y0 = np.zeros((systems.n_samples, 2 * n, forces.shape[-1]))
    y0[..., 0] = PlanarArm.to_absolute(systems.x0)
    base = systems.integrate_absolute(integrator, y0, forces)  # (n_t, n_s, 2n, n_col)
    identity = np.zeros((systems.n_samples, 2 * n, 1 + 2 * n))
    identity[..., 0], identity[..., 1:] = y0[..., 0], np.eye(2 * n)
    free = np.zeros((*forces.shape[:-1], 1 + 2 * n))
    free[..., 0] = forces[..., 0]
    phi = systems.integrate_absolute(integrator, identity, free)[..., 1:]
    psi = np.empty((*base.shape[:2], base.shape[-1] - 1, 2 * n, 2 * n))  # (t, s, dir, k, j)
    for j in range(2 * n):
        shifted = y0.copy()
        shifted[:, j, 0] += eta
        moved = systems.integrate_absolute(integrator, shifted, forces)
        psi[..., j] = np.moveaxis((moved - base)[..., 1:], -1, -2) / eta
    steps = integrator.grid_index[:-1]
    scale = np.max(np.abs(base), axis=(0, 1))
    per_step = one_step_rounding(integrator, arm, base[:-1], forces, steps) * scale
    bound = propagated_rounding(phi, per_step, integrator.n_steps, psi)  # (2n, n_col)
    values, tangents = bound[:, 0], bound[:, 1:].T

    def relative(bound: np.ndarray) -> np.ndarray:
        blocks = bound.reshape(*bound.shape[:-1], 2, n).max(axis=-1, keepdims=True)
        return np.broadcast_to(2 * blocks, (*bound.shape[:-1], 2, n)).reshape(bound.shape)

    return relative(values), relative(tangents)


def test_numpy_path_selected_by_environment_gives_same_propagation(tmp_path):
    """MOTIONUQ_NUMBA=0 at import: numpy right-hand sides; the propagation with
    sensitivities of the paper problem's default plan is the compiled one to rounding
    carried by the flow (switch_bound: worst case, ~1e-7 .. 1e-6 relative for the values,
    ~1e-5 for the tangents; a different problem, plan or equation is off by order one. The
    sharp kernel-vs-numpy comparison is the per-step one above)."""
    out = tmp_path / "numpy.npz"
    env = dict(os.environ, MOTIONUQ_NUMBA="0", OPENBLAS_NUM_THREADS="1")
    completed = subprocess.run(
        [sys.executable, "-c", _NUMPY_PATH_SCRIPT, str(PAPER), str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        check=False,
        timeout=300,
    )
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout.strip().splitlines()[-1]) == {"kernels": False}
    numpy_path = np.load(out)
    built = build(load_problem(PAPER))
    # identity: initial_plan runs no kernel (numpy inverse dynamics and lstsq), so the
    # subprocess ran the same code on the same file; MOTIONUQ_NUMBA does not reach it,
    # and the npz round trip is bit-exact. The claim: both propagations start from it.
    np.testing.assert_array_equal(numpy_path["control_points"], initial_plan(built))
    prop = formulation(built)
    compiled = prop.outputs(numpy_path["control_points"], with_directions=True)
    values, tangents = switch_bound(prop, numpy_path["control_points"])
    # Complex layout (n_s, n_dir, n_t, 2n): value + i COMPLEX_STEP tangent.
    got, expected = compiled.states, numpy_path["states"]
    assert got.shape == expected.shape
    excess = np.abs(got.real - expected.real) / values
    assert np.max(excess) <= 1.0, np.unravel_index(np.argmax(excess), excess.shape)
    excess = np.abs(got.imag - expected.imag) / (COMPLEX_STEP * tangents[None, :, None, :])
    assert np.max(excess) <= 1.0, np.unravel_index(np.argmax(excess), excess.shape)


# ---------------------------------------------------------------------------- default vs reference


@pytest.fixture(scope="module")
def paper():
    built = build(load_problem(PAPER))
    return built, formulation(built)


def test_default_integration_settings(paper):
    built, prop = paper
    problem = built.problem
    assert problem.numerics.method == DEFAULT_METHOD == "dop853"
    assert problem.numerics.max_step is None
    assert max_step(problem) == pytest.approx(problem.task.duration / DEFAULT_STEPS_PER_TASK)
    assert prop.integrator.method == "dop853"
    # Evenly split intervals: a step exceeds the bound only by rounding.
    assert np.max(prop.integrator.steps) <= max_step(problem) * (1 + 1e-12)


def reference_bound(built, prop, control_points, theta, reference) -> float:
    """Bound on |fixed step - reference| for this plan [rad, rad/s]: the product's fixed
    DOP853 run's step-doubling error (the same formulation with every step halved,
    safety 2), the rtol-1e-10 reference's own error (2 |its 10x looser twin - it|) and the
    steps' rounding (tests/integration_bounds)."""
    states = prop.outputs(control_points).states
    half = copy.copy(prop)
    half.integrator = FixedStepIntegrator(
        prop.grid, halved_knots(prop.integrator.nodes), prop.integrator.method, None
    )
    assert half.integrator.n_steps == 2 * prop.integrator.n_steps
    half.stage_design = built.spline.design_matrix(half.integrator.stage_times)
    truncation = richardson_error(
        states, half.outputs(control_points).states, prop.integrator.tableau.order
    )
    systems = built.model.systems(theta) if theta.shape[1] else built.model.nominal()
    torque = built.spline.spline(control_points)
    looser = reference_trajectory(
        systems, torque, systems.x0, built.grid, rtol=10 * REFERENCE_RTOL, atol=10 * REFERENCE_ATOL
    )
    integrator = prop.integrator
    rounding = stepping_rounding(
        float(np.max(np.abs(reference))), integrator.n_steps, integrator.tableau.n_stages
    )
    return (
        RICHARDSON_SAFETY * truncation
        + tighter_run_error(np.moveaxis(looser, 1, 0), reference)
        + rounding
    )


def _plans() -> dict[str, np.ndarray]:
    plans = {
        f"random-seed{seed}": np.random.default_rng(seed).uniform(-5.0, 5.0, (12, 2))
        for seed in range(6)
    }
    return {"default": None, **plans}


@pytest.mark.parametrize(("label", "control_points"), list(_plans().items()), ids=list(_plans()))
def test_default_integration_meets_reference(paper, label, control_points):
    built, prop = paper
    if control_points is None:
        control_points = initial_plan(built)
        low, high = -10.0, 10.0
        # The default plan is the clipped inverse-dynamics torque: it saturates.
        # exact: np.clip returns the bound itself where it clips.
        assert np.any(control_points == high) or np.any(control_points == low)
    assert control_points.shape == (built.spline.n_ctrl, built.model.n_joints)
    states = prop.outputs(control_points).states  # (n_s, n_t, 2n)
    reference = true_trajectories(built, control_points, built.gpc.theta, built.grid).states
    assert states.shape == reference.shape == (18, len(built.grid), 4)
    bound = reference_bound(built, prop, control_points, built.gpc.theta, reference)
    assert bound <= REQUIREMENT, bound  # the derived bound meets the product requirement
    error = np.abs(states - reference)
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error[worst] <= bound, (
        f"{label}: |fixed - reference| = {error[worst]:.3g} > {bound:.3g} at sample "
        f"{worst[0]}, t = {built.grid[worst[1]]:.4g} s, state {worst[2]}"
    )


def test_default_integration_meets_reference_for_the_nominal_arm(paper):
    built, _ = paper
    control_points = initial_plan(built)
    nominal = formulation(built, deterministic=True)
    states = nominal.outputs(control_points).states
    theta = np.empty((1, 0))
    reference = true_trajectories(built, control_points, theta, built.grid).states
    bound = reference_bound(built, nominal, control_points, theta, reference)
    assert bound <= REQUIREMENT, bound
    np.testing.assert_allclose(states, reference, rtol=0, atol=bound)
