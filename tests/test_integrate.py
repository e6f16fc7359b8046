"""Fixed-step Runge-Kutta integration (motionuq.models.integrate) against the reference.

The "paper arm": two unit links of unit mass, a tip payload U[0.5, 1.5] (18 samples),
gravity 1, t_f = 1.5 s, a 101-point grid, the paper task's start q0 = (pi/6, pi/6) at rest,
and a cubic clamped torque spline of 12 control points drawn in [-5, 5] N m.
"""

from __future__ import annotations

import functools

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
from tests_support import PAPER, UNIT_ROUNDOFF, rounding_tolerance

from motionuq.errors import SimulationError
from motionuq.models.integrate import TABLEAUS, FixedStepIntegrator, step_nodes
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.reference import reference_trajectory
from motionuq.nlp import assemble
from motionuq.nlp.splines import ClampedSpline
from motionuq.spec import load_problem

DURATION = 1.5
GRID = np.linspace(0.0, DURATION, 101)
SPLINE = ClampedSpline(DURATION, degree=3, n_ctrl=12)
INTERIOR_KNOTS = SPLINE.breakpoints[1:-1]
N_SAMPLES = 18


@functools.cache
def paper_case(seed: int):
    """Arm, initial states, control points and three references (default, tight, and a
    10x looser twin of the tight one that bounds its error)."""
    params = ArmParameters.broadcast(
        N_SAMPLES, [1.0, 1.0], [1.0, 1.0], payload=np.linspace(0.5, 1.5, N_SAMPLES), gravity=1.0
    )
    arm = PlanarArm(params)
    x0 = np.tile([np.pi / 6, np.pi / 6, 0.0, 0.0], (N_SAMPLES, 1))
    control_points = np.random.default_rng(seed).uniform(-5.0, 5.0, (SPLINE.n_ctrl, 2))
    torque = SPLINE.spline(control_points)
    reference = reference_trajectory(arm, torque, x0, GRID)  # rtol 1e-10: the product's
    tight = reference_trajectory(arm, torque, x0, GRID, rtol=1e-13, atol=1e-13)
    return arm, x0, control_points, reference, tight


@functools.cache
def tight_error(seed: int) -> float:
    """Error bound of the rtol-1e-13 reference: 2 |rtol-1e-12 run - it| (tests/
    integration_bounds.tighter_run_error)."""
    arm, x0, control_points, _, tight = paper_case(seed)
    looser = reference_trajectory(
        arm, SPLINE.spline(control_points), x0, GRID, rtol=1e-12, atol=1e-12
    )
    return tighter_run_error(looser, tight)


def fixed_step(
    seed: int, method: str, step: float | None, knots: np.ndarray = INTERIOR_KNOTS
) -> np.ndarray:
    arm, x0, control_points, _, _ = paper_case(seed)
    integrator = FixedStepIntegrator(GRID, knots, method, step)
    torques = SPLINE.design_matrix(integrator.stage_times) @ control_points
    return integrator.integrate(arm.state_derivative, x0, torques)


# ---------------------------------------------------------------------------- tableaus


@pytest.mark.parametrize("method", sorted(TABLEAUS))
def test_tableau_consistency(method):
    tab = TABLEAUS[method]
    assert tab.a.shape == (tab.n_stages, tab.n_stages)
    assert np.all(np.triu(tab.a) == 0)  # explicit
    # Order >= 1 needs sum(b) = 1; row sums of a equal c for the stage times passed to
    # the caller to be the times the stages are really evaluated at. rounding: rational
    # coefficients stored as floats (half an ulp each) and a sum of n_stages terms, sized
    # by the terms' absolute sum (DOP853's a has entries up to 43, rows summing to 96 in
    # absolute value) -> rounding_tolerance(sum |terms|, n_stages + 2), absolute.
    n = tab.n_stages

    def atol(terms) -> float:
        return rounding_tolerance(float(np.abs(terms).sum(axis=-1).max()), n + 2)

    np.testing.assert_allclose(tab.b.sum(), 1.0, rtol=0, atol=atol(tab.b))
    np.testing.assert_allclose(tab.a.sum(axis=1), tab.c, rtol=0, atol=atol(tab.a))
    # Order >= 2 and >= 3 conditions, same rounding argument (b A c: two products of n).
    np.testing.assert_allclose(tab.b @ tab.c, 0.5, rtol=0, atol=atol(tab.b * tab.c))
    np.testing.assert_allclose(tab.b @ tab.c**2, 1 / 3, rtol=0, atol=atol(tab.b * tab.c**2))
    np.testing.assert_allclose(
        tab.b @ tab.a @ tab.c, 1 / 6, rtol=0,
        atol=2 * atol(np.abs(tab.b) * (np.abs(tab.a) @ np.abs(tab.c))),
    )


def test_unknown_method_lists_valid_names():
    with pytest.raises(ValueError, match=r"unknown integration method 'euler'.*dop853"):
        FixedStepIntegrator(GRID, None, "euler")


# ---------------------------------------------------------------------------- step nodes


@pytest.mark.parametrize("max_step", [None, 0.015, 0.004, 0.001])
def test_step_nodes_merge_grid_and_knots(max_step):
    nodes, grid_index = step_nodes(GRID, SPLINE.breakpoints, max_step)
    steps = np.diff(nodes)
    assert np.all(steps > 0)
    # Grid times are step boundaries exactly (bitwise), so outputs need no interpolation.
    # identity: the nodes copy the grid times (np.unique of the concatenation, and each
    # interval's linspace ends on its stop itself); the claim is that no arithmetic
    # touches them.
    np.testing.assert_array_equal(nodes[grid_index], GRID)  # identity, above
    # Every knot is a step boundary, so no step straddles one. A knot that equals a grid
    # time in real arithmetic is dropped for it, so it is off by the rounding of the two
    # linspace values (start + i * step, two operations each, on times up to DURATION).
    for knot in SPLINE.breakpoints:
        assert np.min(np.abs(nodes - knot)) <= rounding_tolerance(DURATION, 4)
    if max_step is not None:
        # A step can exceed max_step only by the rounding of an even split (1e-12 rel).
        assert steps.max() <= max_step * (1 + 1e-12)
        # ...and the split is minimal: one fewer sub-step per interval would be too long.
        merged = np.unique(np.concatenate([GRID, INTERIOR_KNOTS]))
        expected = sum(int(np.ceil(w / max_step - 1e-9)) for w in np.diff(merged))
        assert len(steps) == expected
    else:
        assert len(steps) == len(GRID) - 1 + len(INTERIOR_KNOTS) - np.sum(
            np.isin(INTERIOR_KNOTS, GRID)
        )


def test_step_nodes_drop_near_duplicates_and_outside_points():
    grid = np.linspace(0.0, 1.0, 11)
    nodes, grid_index = step_nodes(grid, np.array([-0.5, 0.3 + 1e-12, 0.35, 2.0]), None)
    # 0.3 + 1e-12 is within 1e-9 of a grid time (dropped: no 1e-12 s step), -0.5 and 2.0
    # lie outside the grid; only 0.35 is added.
    # identity: the nodes are copies of the grid times and of the kept knot (no split:
    # max_step None), sorted; the claim is which points are kept.
    np.testing.assert_array_equal(nodes, np.sort(np.append(grid, 0.35)))  # identity, above
    np.testing.assert_array_equal(nodes[grid_index], grid)  # identity, above


def test_an_evenly_divisible_interval_is_not_over_split():
    nodes, _ = step_nodes(np.array([0.0, 1.0]), np.empty(0), 0.25)
    # exact: linspace(0, 1, 5) is 0 + i * 0.25, dyadic values computed without rounding.
    np.testing.assert_array_equal(nodes, [0.0, 0.25, 0.5, 0.75, 1.0])  # exact, above


@pytest.mark.parametrize("method", sorted(TABLEAUS))
def test_outputs_land_on_grid_times(method):
    """x' = t^3 is integrated exactly by every method (order >= 4): x = t^4 / 4."""
    grid = np.array([0.0, 0.1, 0.35, 0.4, 1.0])
    integrator = FixedStepIntegrator(grid, np.array([0.2, 0.7]), method, max_step=0.13)
    times = integrator.stage_times[..., None]  # input u = t at every stage, shape (.., 1)
    out = integrator.integrate(lambda x, t: np.broadcast_to(t**3, x.shape), np.zeros(1), times)
    assert out.shape == (len(grid), 1)
    # Exact quadrature of a cubic: only rounding remains. Each step adds h sum b_i k_i
    # (k_i = t^3 <= 1, h <= 0.13) to x <= 1/4: n_stages + 2 operations on operands up to
    # 1/4 + 0.13 sum |b_i|, over n_steps steps -> rounding_tolerance(that, n_steps (s + 2));
    # an output recorded one step early or late would be off by ~1e-3.
    tableau = integrator.tableau
    operand = 0.25 + 0.13 * float(np.abs(tableau.b).sum())
    operations = integrator.n_steps * (tableau.n_stages + 2)
    np.testing.assert_allclose(
        out[:, 0], grid**4 / 4, rtol=0, atol=rounding_tolerance(operand, operations)
    )


# ---------------------------------------------------------------------------- accuracy


# The product's step: numerics.max_step null -> duration / 200 (nlp.assemble.max_step), with
# the spline's breakpoints as step ends (nlp.forward passes spline.breakpoints): 208 steps
# on this grid. max_step None (one step per grid interval) is never used by the product.
DEFAULT_STEP = DURATION / assemble.DEFAULT_STEPS_PER_TASK
SEEDS = (0, 1, 2, 34)  # seed 34 is the most demanding torque (rates up to 14 rad/s)


def test_the_default_step_is_the_products():
    problem = load_problem(PAPER)
    assert (problem.task.duration, problem.task.time_points) == (DURATION, len(GRID))
    assert problem.controls.control_points == SPLINE.n_ctrl
    assert assemble.max_step(problem) == DEFAULT_STEP
    product = assemble.planning_problem(assemble.build(problem)).formulation.integrator
    ours = FixedStepIntegrator(GRID, SPLINE.breakpoints, product.method, DEFAULT_STEP)
    # identity: the same step_nodes on the same grid, breakpoints and step (asserted equal
    # above): the claim is that the product passes these inputs.
    np.testing.assert_array_equal(ours.nodes, product.nodes)  # identity, above
    assert product.n_steps == 208


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("method", sorted(TABLEAUS))
def test_every_method_at_the_default_step_matches_the_reference(method, seed):
    """Every selectable method (numerics.method) at the product's default step against a
    solve_ivp DOP853 reference at rtol 1e-13, within the method's own error bound: the
    step-doubling estimate from the same run at half the step, plus the reference's error
    (bounded by its rtol-1e-12 twin) and the steps' rounding (tests/integration_bounds)."""
    arm, x0, control_points, reference, tight = paper_case(seed)
    coarse = FixedStepIntegrator(GRID, SPLINE.breakpoints, method, DEFAULT_STEP)
    fine = FixedStepIntegrator(GRID, halved_knots(coarse.nodes), method, None)
    assert fine.n_steps == 2 * coarse.n_steps  # every step split in two, nothing else
    states, halved = (
        run.integrate(
            arm.state_derivative, x0, SPLINE.design_matrix(run.stage_times) @ control_points
        )
        for run in (coarse, fine)
    )
    truncation = richardson_error(states, halved, coarse.tableau.order)
    scale = float(np.max(np.abs(tight)))
    # The fixed-step run's error bound (safety 2 on the leading-order estimate) plus the
    # reference's: a method of a lower order than its tableau claims (a coefficient off by
    # 1e-6 makes it first order, its error ~1e-6 at any step) breaks it.
    bound = (
        RICHARDSON_SAFETY * truncation
        + tight_error(seed)
        + stepping_rounding(scale, fine.n_steps, coarse.tableau.n_stages)
    )
    error = float(np.max(np.abs(states - tight)))
    assert error <= bound, (error, truncation, tight_error(seed))
    if method == "dop853":
        # docs/method.md: the planner's integrator agrees with scipy's adaptive DOP853 at
        # rtol 1e-10 (the product's reference) to ~1e-8. A documented claim, not a derived
        # tolerance: it follows from the fixed step's bound above plus the rtol-1e-10
        # reference's own error (its distance to the tight run plus the tight run's bound),
        # and it holds.
        reference_error = float(np.max(np.abs(reference - tight))) + tight_error(seed)
        assert bound + reference_error <= 1e-8, (bound, reference_error)
        assert float(np.max(np.abs(states - reference))) <= 1e-8
    if method == "rk45":
        # The product requirement the old xfail (at max_step None) missed: rk45 within
        # an absolute 1e-6 of the rtol-1e-10 reference on every state. A requirement,
        # not a derived tolerance: the claim is that the default step meets it.
        np.testing.assert_allclose(states, reference, rtol=0, atol=1e-6)


def test_reference_accuracy():
    """The default reference (rtol 1e-10) against a tighter one: the error budget it leaves."""
    _, _, _, reference, tight = paper_case(0)
    # Local tolerance 1e-10 relative on states up to ~10 accumulates over ~100 steps to a
    # few 1e-9; 1e-8 bounds it and keeps it 100x below the 1e-6 requirement it checks.
    np.testing.assert_allclose(reference, tight, rtol=0, atol=1e-8)


@pytest.mark.parametrize(("method", "min_ratio"), [("rk4", 12.0), ("rk45", 24.0)])
def test_convergence_order(method, min_ratio):
    """Halving max_step cuts the error by ~2^order (16 for rk4, 32 for rk45).

    Seed 34 is the most demanding torque of the set (rates up to 14 rad/s), so even rk45's
    finest error (~7e-9) stays far above the tight reference's (~1e-12).
    """
    _, _, _, _, tight = paper_case(34)
    errors = np.array(
        [np.max(np.abs(fixed_step(34, method, h) - tight)) for h in (0.015, 0.0075, 0.00375)]
    )
    ratios = errors[:-1] / errors[1:]
    # Asymptotic ratios are 16 / 32; the thresholds 12 / 24 leave room for the
    # pre-asymptotic first halving, yet an order lower by one (8 / 16) fails them.
    assert np.all(ratios > min_ratio), (errors, ratios)
    assert errors[-1] > 1e-10  # still above the reference's own error: ratios mean something


def test_absolute_form_integrates_to_the_same_trajectory():
    """The planner integrates [phi, phidot] with Q = S^T tau; mapped back it is the same."""
    arm, x0, control_points, _, _ = paper_case(0)
    integrator = FixedStepIntegrator(GRID, INTERIOR_KNOTS, "rk45", None)
    torques = SPLINE.design_matrix(integrator.stage_times) @ control_points

    def run(start):
        return integrator.integrate(arm.state_derivative, start, torques)

    relative = run(x0)
    absolute = integrator.integrate(
        arm.absolute_state_derivative, arm.to_absolute(x0), arm.generalised_torque(torques)
    )
    # Same method, same steps, algebraically equal right-hand sides: the two runs differ
    # by their rounding, carried by the flow (integration_bounds.propagated_rounding, the
    # propagator by differences of the relative run). Per step and component k, each run
    # rounds the update (s + 2 operations on |x_k|) and s right-hand sides, whose solve
    # (M in relative, H = D cos(phi_k - phi_l) in absolute angles) turns the 14 n + 14
    # rounded operations of one acceleration component (tests/test_kernel.one_step_rounding
    # counts them) into cond x that relative error of the slope, moving the update by
    # h sum |b_i| |k| (|k| the largest slope at a grid time, x2 between them). The
    # absolute run's error maps to relative angles and rates as differences of two
    # components (2x): 1 + 2 = 3 runs' worth.
    tableau, n = integrator.tableau, arm.n_joints
    eta = 1e-7
    directions = np.eye(2 * n)
    phi = np.stack([(run(x0 + eta * e) - relative) / eta for e in directions], axis=-1)
    steps = integrator.grid_index[:-1]
    slopes = np.stack(
        [arm.state_derivative(relative[g], torques[i, 0]) for g, i in enumerate(steps)]
    )
    q = relative[..., :n]
    angles = np.cumsum(q, axis=-1)
    cond = max(
        float(np.max(np.linalg.cond(arm.mass_matrix(q)))),
        float(np.max(np.linalg.cond(arm.D * np.cos(angles[..., :, None] - angles[..., None, :])))),
    )
    h = float(np.max(integrator.steps))
    update = 2 * h * float(np.abs(tableau.b).sum()) * np.max(np.abs(slopes), axis=(0, 1))
    size = np.max(np.abs(relative), axis=(0, 1))
    operations = (tableau.n_stages + 2) * size + tableau.n_stages * (14 * n + 14) * cond * update
    per_step = 3 * 4 * UNIT_ROUNDOFF * operations
    bound = propagated_rounding(phi, per_step[:, None], integrator.n_steps)[:, 0]
    excess = np.abs(arm.to_relative(absolute) - relative) / bound
    assert np.max(excess) <= 1.0, (np.max(excess), bound)


def test_complex_step_through_integration_matches_finite_differences():
    """d x(t) / d P_cj by complex step (the planner's gradients) equals central differences."""
    arm, x0, control_points, _, _ = paper_case(0)
    integrator = FixedStepIntegrator(GRID, INTERIOR_KNOTS, "rk45", None)
    design = SPLINE.design_matrix(integrator.stage_times)
    perturbation = np.zeros_like(control_points)
    perturbation[5, 1] = 1.0  # an interior control point of the elbow torque
    step_complex, step_fd = 1e-20, 1e-4

    def run(points):
        return integrator.integrate(arm.state_derivative, x0.astype(points.dtype),
                                    design @ points)

    derivative = run(control_points + 1j * step_complex * perturbation).imag / step_complex
    central = (
        run(control_points + step_fd * perturbation) - run(control_points - step_fd * perturbation)
    ) / (2 * step_fd)
    assert np.max(np.abs(derivative)) > 1e-2  # the perturbation matters
    # Central differences: truncation ~step^2 |x'''| ~ 1e-8 and cancellation
    # ~eps |x| / step ~ 1e-11; rtol 1e-6 with atol 1e-7 for entries that vanish
    # (the state before the perturbed basis function's support).
    np.testing.assert_allclose(derivative, central, rtol=1e-6, atol=1e-7)


# ---------------------------------------------------------------------------- failures


def test_non_finite_state_raises_with_time_and_sample():
    grid = np.linspace(0.0, 1.0, 11)
    integrator = FixedStepIntegrator(grid, None, "rk4")
    times = integrator.stage_times[..., None, None]  # (n_steps, n_stages, 1, 1)

    def rhs(x, t):
        # Sample 2 blows up once t > 0.5; the others decay smoothly.
        blown = np.zeros(x.shape, dtype=bool)
        blown[2] = True
        return np.where(blown & (t > 0.5), np.inf, -x)

    with pytest.raises(SimulationError, match=r"non-finite.*sample 2.*t = 0\.6 s") as info:
        integrator.integrate(rhs, np.ones((4, 2)), times)
    # The first grid time whose state is non-finite: the step (0.5, 0.6] evaluates
    # t > 0.5 at its later stages. rounding: the grid time is linspace's 0 + 6 * 0.1 (two
    # operations on times up to 1 s) -> rounding_tolerance(1.0, 2).
    np.testing.assert_allclose(info.value.time, 0.6, rtol=0, atol=rounding_tolerance(1.0, 2))
    assert info.value.sample == 2


def test_singular_mass_matrix_raises_simulation_error():
    """A massless arm (M = 0) cannot be accelerated: SimulationError at the first stage."""
    params = ArmParameters.broadcast(2, [1.0, 1.0], [0.0, 0.0], payload=0.0)
    arm = PlanarArm(params)
    integrator = FixedStepIntegrator(GRID, None, "rk4")
    torques = np.zeros((integrator.n_steps, integrator.tableau.n_stages, 2))
    with pytest.raises(SimulationError, match=r"could not be evaluated.*t = 0 s") as info:
        integrator.integrate(arm.state_derivative, np.zeros((2, 4)), torques)
    assert info.value.time == 0.0  # exact: the first grid time, linspace's start itself


@pytest.mark.parametrize("method", sorted(TABLEAUS))
def test_stability_polynomial_is_the_stability_function(method):
    """The coefficients b^T A^(k-1) 1 against the same products in exact rational
    arithmetic of the tableau's floats (to the float products' rounding: k products of n
    terms, sized by |b|^T |A|^(k-1) 1, the operands); and the polynomial against
    R(z) = 1 + z b^T (I - z A)^-1 1 by a linear solve, to the rounding of both: the
    solve's operands are bounded by the Neumann series |(I - z A)^-1| <= sum_k |z|^k
    |A|^k (A strictly lower triangular), so both sides are sums of terms of size at most
    sum_k |z|^k |b|^T |A|^(k-1) 1; Horner's s complex multiply-adds and the solve's
    s-term substitutions are 4 s operations on them."""
    from fractions import Fraction

    from motionuq.models.integrate import stability_function, stability_polynomial

    tableau = TABLEAUS[method]
    coefficients = stability_polynomial(tableau)
    a = [[Fraction(float(v)) for v in row] for row in tableau.a]
    b = [Fraction(float(v)) for v in tableau.b]
    power = [Fraction(1)] * tableau.n_stages
    exact = [Fraction(1)]
    for _ in range(tableau.n_stages):
        exact.append(sum((bi * pi for bi, pi in zip(b, power, strict=True)), Fraction(0)))
        power = [sum((aij * pj for aij, pj in zip(row, power, strict=True)), Fraction(0))
                 for row in a]  # fmt: skip
    sizes, absolute = [1.0], np.ones(tableau.n_stages)
    for _ in range(tableau.n_stages):
        sizes.append(float(np.abs(tableau.b) @ absolute))
        absolute = np.abs(tableau.a) @ absolute
    for k, (got, want, size) in enumerate(zip(coefficients[::-1], exact, sizes, strict=True)):
        assert abs(got - float(want)) <= rounding_tolerance(size, (k + 1) * tableau.n_stages)
    rng = np.random.default_rng(3)
    for z in rng.normal(0.0, 2.0, 20) + 1j * rng.normal(0.0, 2.0, 20):
        scale = np.polyval(np.array(sizes[::-1]), abs(z))
        error = abs(np.polyval(coefficients, z) - stability_function(tableau, complex(z)))
        assert error <= rounding_tolerance(scale, 4 * tableau.n_stages)


def test_stable_step_takes_the_tightest_rate_of_many():
    """Many rates at once: the step is the smallest of the single-rate steps (conjugates
    share theirs), each found by the scan and bisection."""
    from motionuq.models.integrate import stable_step

    tableau = TABLEAUS["rk4"]
    rates = np.array([-50.0, -3.0 + 40.0j, -3.0 - 40.0j, -900.0 + 10.0j, 0.0])
    singles = [stable_step(tableau, [rate]) for rate in rates[:-1]]
    # All rays at once vs one at a time: another evaluation order of |R|, which can flip a
    # bisection decision only where |R| is within rounding of its threshold, i.e. next to
    # the limit itself. Either way the bisection ends within its final bracket, 0.01 / 2^30
    # in |z|, of the same limit: both within that bracket (x safety 0.8 / |lambda|, the
    # smallest |lambda| the widest) of each other.
    bracket = 0.8 * 0.01 * 2.0**-30 / np.abs(rates[:-1]).min()
    assert stable_step(tableau, rates) == pytest.approx(min(singles), rel=0, abs=2 * bracket)
    # identity: stable_step folds a rate onto its conjugate with positive imaginary part
    # before anything is computed, so both calls run on the same input.
    assert stable_step(tableau, [-3.0 + 40.0j]) == stable_step(tableau, [-3.0 - 40.0j])
    assert stable_step(tableau, [0.0]) == np.inf  # exact: no rate, the literal inf
