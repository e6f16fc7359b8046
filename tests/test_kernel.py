"""The compiled (numba) integration kernel against the numpy right-hand sides, and the
product's default integration against the adaptive reference.

1. `PlanarSystems.integrate_absolute` runs `motionuq.models.planar.kernels` (loops, Cholesky);
   `FixedStepIntegrator.integrate` with `PlanarArm.absolute_state_derivative(_with_tangents)`
   runs the readable numpy equations (matrix inverse) through the same Runge-Kutta steps.
   Same arithmetic up to the order of operations, so they agree to rounding: 1e-12
   relative to each state's (and each tangent's) magnitude, on 2- and 3-link batches with
   per-sample parameters and joint damping, with and without tangent columns. The
   environment switch MOTIONUQ_NUMBA=0 (read at import) is checked in a subprocess: the
   numpy path is selected and a whole propagation with sensitivities is the same.
2. The default integration (`numerics.method` dop853, steps <= duration / 200, see
   `pipeline.max_step`) agrees with `reference_trajectory` (scipy DOP853, rtol 1e-10,
   restarted at knots) on the grid, every state of every collocation sample of the paper
   problem, for its default (torque-saturated) plan and for random plans: the product
   requirement is 1e-6, docs/method.md states ~1e-8, and the test holds 3e-8 (3x the
   largest measured error). tests/test_integrate.py compares every selectable method at
   this step with a tighter reference.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motionuq.checks.montecarlo import true_trajectories
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar import model as planar_model
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.model import PlanarSystems
from motionuq.nlp.assemble import DEFAULT_STEPS_PER_TASK, build, formulation, initial_plan, max_step
from motionuq.nlp.splines import ClampedSpline
from motionuq.spec import DEFAULT_METHOD, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"

KERNEL_RTOL = 1e-12
# [rad, rad/s] on the grid. The product requirement is 1e-6; measured max |fixed step -
# reference|: 9.1e-9 (default plan, states up to 21 rad/s), 1.4e-10 .. 4.3e-9 (random
# plans), 3.8e-9 (nominal arm), most of it the rtol-1e-10 reference's own error
# (test_integrate.test_reference_accuracy). 3e-8 is 3x the largest.
REFERENCE_ATOL = 3e-8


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


def assert_rounding_close(got: np.ndarray, expected: np.ndarray, axes=(0, 1)) -> None:
    """Entry-wise within KERNEL_RTOL of the largest magnitude of that state and column
    over `axes` (time and samples; a state that crosses zero is judged at its own scale)."""
    assert got.shape == expected.shape
    scale = np.max(np.abs(expected), axis=axes, keepdims=True)
    excess = np.abs(got - expected) / (KERNEL_RTOL * np.where(scale > 0, scale, 1.0))
    worst = np.unravel_index(np.argmax(excess), excess.shape)
    assert excess[worst] <= 1.0, (
        f"off by {excess[worst]:.3g} x {KERNEL_RTOL:g} of its scale at index {worst}: "
        f"{got[worst]!r} vs {expected[worst]!r}"
    )


@pytest.mark.parametrize("n_joints", [2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_values_match_numpy_rhs(n_joints, seed):
    integrator, arm, y0, forces = kernel_case(n_joints, seed, with_tangents=False)
    assert arm.damping_abs is not None  # the damped equations are the ones under test
    kernel = integrate_arm(integrator, arm, y0, forces)  # (n_t, n_s, 2n, 1)
    numpy = integrator.integrate(arm.absolute_state_derivative, y0[..., 0], forces[..., 0])
    assert kernel.shape == (len(integrator.grid), *y0.shape)
    # The motion is not trivial (a zero state would agree for any kernel).
    assert np.max(np.abs(numpy[-1] - numpy[0])) > 0.1
    assert_rounding_close(kernel[..., 0], numpy)


@pytest.mark.parametrize("n_joints", [2, 3])
@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_tangents_match_numpy_sensitivity_rhs(n_joints, seed):
    integrator, arm, y0, forces = kernel_case(n_joints, seed, with_tangents=True)
    kernel = integrate_arm(integrator, arm, y0, forces)  # (n_t, n_s, 2n, 1 + n_dir)
    numpy = integrator.integrate(arm.absolute_state_derivative_with_tangents, y0, forces)
    assert kernel.shape == numpy.shape == (len(integrator.grid), *y0.shape)
    assert np.min(np.max(np.abs(numpy[-1, ..., 1:]), axis=(0, 1))) > 1e-4  # every column moves
    assert_rounding_close(kernel, numpy)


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
from motionuq.nlp.assemble import build, initial_plan, formulation
from motionuq.spec import load_problem
built = build(load_problem(sys.argv[1]))
control_points = initial_plan(built)
outputs = formulation(built).outputs(control_points, with_directions=True)
np.savez(sys.argv[2], states=outputs.states, control_points=control_points)
print(json.dumps({"kernels": planar_model.KERNELS is not None}))
"""


def test_numpy_path_selected_by_environment_gives_same_propagation(tmp_path):
    """MOTIONUQ_NUMBA=0 at import: numpy right-hand sides; the propagation with
    sensitivities of the paper problem's default plan is the compiled one to rounding."""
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
    compiled = formulation(built).outputs(numpy_path["control_points"], with_directions=True)
    # Complex layout value + i h tangent (h = 1e-30): compare values and tangents apart.
    for part in (np.real, np.imag):
        # (n_s, n_dir, n_t, 2n): each state and direction at its own scale.
        assert_rounding_close(part(compiled.states), part(numpy_path["states"]), axes=(0, 2))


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
    error = np.abs(states - reference)
    worst = np.unravel_index(np.argmax(error), error.shape)
    assert error[worst] <= REFERENCE_ATOL, (
        f"{label}: |fixed - reference| = {error[worst]:.3g} at sample {worst[0]}, "
        f"t = {built.grid[worst[1]]:.4g} s, state {worst[2]}"
    )


def test_default_integration_meets_reference_for_the_nominal_arm(paper):
    built, _ = paper
    control_points = initial_plan(built)
    states = formulation(built, deterministic=True).outputs(control_points).states
    reference = true_trajectories(built, control_points, np.empty((1, 0)), built.grid).states
    np.testing.assert_allclose(states, reference, rtol=0, atol=REFERENCE_ATOL)
