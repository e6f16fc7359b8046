"""Torque B-splines (motionuq.nlp.splines): the basis properties the planner relies on."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline
from tests_support import rounding_tolerance

from motionuq.nlp.splines import ClampedSpline, rest_to_rest_path

CASES = [(1.5, 3, 12), (2.0, 1, 5), (1.0, 2, 7), (3.0, 5, 9)]  # (duration, degree, n_ctrl)


def basis_operations(degree: int) -> int:
    """Operations behind one basis value B_c(t) <= 1: degree levels of Cox-de Boor, each
    two differences, two quotients, two products and a sum (7), and one more for t."""
    return 7 * degree + 1


def fine_grid(duration: float) -> np.ndarray:
    return np.linspace(0.0, duration, 1001)


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_knot_vector_is_clamped_and_uniform(duration, degree, n_ctrl):
    spline = ClampedSpline(duration, degree, n_ctrl)
    # scipy's convention: n_ctrl + degree + 1 knots, ends repeated degree + 1 times.
    assert spline.knots.shape == (n_ctrl + degree + 1,)
    # exact: the end knots are np.zeros / np.full(duration) and linspace's end points,
    # which numpy sets to start and stop themselves (no arithmetic).
    np.testing.assert_array_equal(spline.knots[: degree + 1], 0.0)  # exact, above
    np.testing.assert_array_equal(spline.knots[-degree - 1 :], duration)  # exact, above
    breakpoints = spline.breakpoints
    assert breakpoints.shape == (n_ctrl - degree + 1,)
    # Uniform interior knots from linspace: spacing equal up to rounding. linspace's
    # start + i * step and the difference of two knots are rounded at the knots' size (up
    # to the duration): rounding_tolerance(duration, 4) absolute, on top of rtol 1e-12.
    np.testing.assert_allclose(
        np.diff(breakpoints), duration / (n_ctrl - degree), rtol=1e-12,
        atol=rounding_tolerance(duration, 4),
    )


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_partition_of_unity_and_nonnegativity(duration, degree, n_ctrl):
    design = ClampedSpline(duration, degree, n_ctrl).design_matrix(fine_grid(duration))
    assert design.shape == (1001, n_ctrl)
    # Cox-de Boor builds the basis from products and sums of nonnegative ratios, so
    # B >= 0 exactly, and the rows sum to one up to rounding: degree + 1 values of
    # basis_operations each, and their sum, on operands <= 1.
    assert np.all(design >= 0)
    np.testing.assert_allclose(
        design.sum(axis=1), 1.0, rtol=0,
        atol=rounding_tolerance(1.0, (degree + 1) * (basis_operations(degree) + 1)),
    )
    # Local support: at most degree + 1 nonzero basis functions at any time.
    assert np.all(np.count_nonzero(design, axis=1) <= degree + 1)


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_design_matrix_reproduces_bspline(duration, degree, n_ctrl):
    spline = ClampedSpline(duration, degree, n_ctrl)
    control_points = np.random.default_rng(degree).uniform(-5, 5, (n_ctrl, 2))
    times = fine_grid(duration)
    expected = BSpline(spline.knots, control_points, degree)(times)
    # Same basis evaluated by two scipy code paths: values ~5, rounding ~1e-15.
    np.testing.assert_allclose(
        spline.design_matrix(times) @ control_points, expected, rtol=1e-12, atol=1e-12
    )
    np.testing.assert_allclose(spline.spline(control_points)(times), expected,
                               rtol=1e-12, atol=1e-12)


def test_design_matrix_keeps_the_shape_of_times():
    spline = ClampedSpline(1.5, 3, 12)
    times = np.random.default_rng(0).uniform(0, 1.5, (7, 4))  # e.g. (n_steps, n_stages)
    design = spline.design_matrix(times)
    assert design.shape == (7, 4, 12)
    # identity: design_matrix ravels the times itself, so both calls evaluate the same flat
    # array on the same path; the claim is the reshape.
    np.testing.assert_array_equal(design.reshape(28, 12), spline.design_matrix(times.ravel()))


def test_stage_time_rounding_past_the_end_is_clamped():
    """A stage time one ulp past t_f (node + h * c with c = 1) must give tau(t_f)."""
    spline = ClampedSpline(1.5, 3, 12)
    past_end = np.nextafter(1.5, 2.0)
    # identity: the claim is that the time is clamped to t_f itself, so both calls then
    # evaluate the same input on the same path.
    np.testing.assert_array_equal(spline.design_matrix(np.array([past_end])),  # identity, above
                                  spline.design_matrix(np.array([1.5])))


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_derivative_matches_finite_differences(duration, degree, n_ctrl):
    spline = ClampedSpline(duration, degree, n_ctrl)
    control_points = np.random.default_rng(10 + degree).uniform(-5, 5, (n_ctrl, 2))
    step = 1e-6
    # Away from the knots (where a degree-1 spline's derivative jumps) and the ends.
    knots = spline.breakpoints
    times = np.linspace(knots[0], knots[-1], 397)[1:-1]
    times = times[np.min(np.abs(times[:, None] - knots[None, :]), axis=1) > 10 * step]
    central = (
        spline.design_matrix(times + step) @ control_points
        - spline.design_matrix(times - step) @ control_points
    ) / (2 * step)
    derivative = spline.spline(control_points).derivative()(times)
    # Central differences: truncation ~step^2 |tau'''| ~ 1e-8 and cancellation
    # ~eps |tau| / step ~ 1e-9 against derivatives ~10-1000 N m/s: rtol 1e-6, atol 1e-5.
    np.testing.assert_allclose(central, derivative, rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_clamped_ends(duration, degree, n_ctrl):
    spline = ClampedSpline(duration, degree, n_ctrl)
    control_points = np.random.default_rng(20 + degree).uniform(-5, 5, (n_ctrl, 3))
    ends = spline.design_matrix(np.array([0.0, duration])) @ control_points
    # Clamping makes B_0(0) = B_last(t_f) = 1 exactly; only rounding remains: a basis value
    # (basis_operations) times a control point of size <= 5, summed over n_ctrl terms
    # (de Boor's recursion in BSpline has as many) -> rounding_tolerance(5, ...).
    end_atol = rounding_tolerance(5.0, basis_operations(degree) + n_ctrl)
    np.testing.assert_allclose(ends[0], control_points[0], rtol=0, atol=end_atol)
    np.testing.assert_allclose(ends[1], control_points[-1], rtol=0, atol=end_atol)
    curve = spline.spline(control_points)
    np.testing.assert_allclose(curve(0.0), control_points[0], rtol=0, atol=end_atol)
    np.testing.assert_allclose(curve(duration), control_points[-1], rtol=0, atol=end_atol)


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_convex_hull(duration, degree, n_ctrl):
    spline = ClampedSpline(duration, degree, n_ctrl)
    rng = np.random.default_rng(30 + degree)
    for _ in range(20):
        control_points = rng.uniform(-10, 10, (n_ctrl, 2))
        torque = spline.design_matrix(fine_grid(duration)) @ control_points
        # Convex combinations of the control points: an exact bound, plus the rounding of
        # a sum of <= degree + 1 products (basis value x control point of size <= 10)
        # and of the basis values themselves (they sum to 1 only up to rounding).
        allowance = rounding_tolerance(10.0, (degree + 1) * (basis_operations(degree) + 2))
        assert np.all(torque >= control_points.min(axis=0) - allowance)
        assert np.all(torque <= control_points.max(axis=0) + allowance)


@pytest.mark.parametrize(("duration", "degree", "n_ctrl"), CASES)
def test_fit_recovers_control_points(duration, degree, n_ctrl):
    spline = ClampedSpline(duration, degree, n_ctrl)
    control_points = np.random.default_rng(40 + degree).uniform(-5, 5, (n_ctrl, 2))
    times = np.linspace(0.0, duration, 101)
    fitted = spline.fit(times, spline.design_matrix(times) @ control_points)
    assert fitted.shape == control_points.shape
    # A spline lies in its own space, so least squares is exact up to cond(B) * eps with
    # cond(B) ~ 10-100 for a uniform clamped basis sampled at 101 points.
    np.testing.assert_allclose(fitted, control_points, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize(("degree", "n_ctrl"), [(0, 5), (3, 3), (4, 2)])
def test_invalid_sizes_rejected(degree, n_ctrl):
    with pytest.raises(ValueError, match=r"need 1 <= degree < n_ctrl"):
        ClampedSpline(1.0, degree, n_ctrl)


def test_rest_to_rest_path_boundary_conditions():
    q0, qd0 = np.array([np.pi / 6, np.pi / 6]), np.array([0.1, -0.2])
    qf, qdf = np.array([-np.pi / 6, -np.pi / 6]), np.array([0.0, 0.3])
    path = rest_to_rest_path(1.5, q0, qd0, qf, qdf)
    velocity, acceleration = path.derivative(), path.derivative(2)
    # Hermite conditions are imposed exactly by BPoly; only rounding of O(1) values.
    for value, expected in [
        (path(0.0), q0), (velocity(0.0), qd0), (acceleration(0.0), 0.0),
        (path(1.5), qf), (velocity(1.5), qdf), (acceleration(1.5), 0.0),
    ]:
        np.testing.assert_allclose(value, expected, rtol=1e-12, atol=1e-12)
    # A quintic per joint: one piece with six Bernstein coefficients.
    assert path.x.shape == (2,)
    assert path.c.shape[0] == 6
