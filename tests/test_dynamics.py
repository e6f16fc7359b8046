"""Truths about the batched planar-arm equations of motion (motionuq.models.planar.dynamics).

Every check compares PlanarArm against something derived independently of its
absolute-angle formulation: the textbook two-link closed form, a sympy Lagrangian in
relative angles, conservation and balance of energy, and exact algebraic identities.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from integration_bounds import (
    RICHARDSON_SAFETY,
    halved_knots,
    richardson_error,
    stepping_rounding,
    tighter_run_error,
)
from scipy.interpolate import BSpline
from tests_support import rounding_tolerance

from motionuq.models.integrate import FixedStepIntegrator
from motionuq.models.planar import kinematics
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.reference import reference_trajectory

EPS = np.finfo(float).eps


def random_parameters(
    rng: np.random.Generator, n_samples: int, n_joints: int, damped: bool = True
) -> ArmParameters:
    """A batch of physically distinct arms: every parameter differs between samples, and
    com/inertia are not those of uniform rods (so a formula that silently assumed rods fails).
    """
    lengths = rng.uniform(0.5, 1.5, (n_samples, n_joints))
    masses = rng.uniform(0.5, 2.0, (n_samples, n_joints))
    return ArmParameters.broadcast(
        n_samples,
        lengths,
        masses,
        com=rng.uniform(0.2, 0.8, (n_samples, n_joints)) * lengths,
        inertia=rng.uniform(0.02, 0.2, (n_samples, n_joints)) * masses * lengths**2,
        payload=rng.uniform(0.2, 1.5, n_samples),
        gravity=rng.uniform(5.0, 12.0, n_samples),
        damping=rng.uniform(0.1, 0.5, (n_samples, n_joints)) if damped else 0.0,
    )


def random_state(rng: np.random.Generator, n_samples: int, n_joints: int):
    q = rng.uniform(-np.pi, np.pi, (n_samples, n_joints))
    qd = rng.uniform(-3.0, 3.0, (n_samples, n_joints))
    tau = rng.uniform(-10.0, 10.0, (n_samples, n_joints))
    return q, qd, tau


# ---------------------------------------------------------------------------- parameters


def test_broadcast_defaults_are_uniform_rods_per_sample():
    params = ArmParameters.broadcast(3, [[1.0, 2.0], [0.5, 1.0], [2.0, 4.0]], [1.0, 3.0])
    assert params.lengths.shape == params.masses.shape == (3, 2)
    assert params.payload.shape == params.gravity.shape == (3,)
    # rounding: l/2 is one operation, m l^2 / 12 three, on exactly representable inputs,
    # each correctly rounded -> relative rounding_tolerance(1, 3) (the floor); atol 0
    # because nothing is near zero.
    rod_rtol = rounding_tolerance(1.0, 3)
    np.testing.assert_allclose(params.com, params.lengths / 2, rtol=rod_rtol)
    np.testing.assert_allclose(
        params.inertia, params.masses * params.lengths**2 / 12, rtol=rod_rtol, atol=0
    )
    # exact: the defaults are the literals 9.81 and 0.0, broadcast with no arithmetic.
    np.testing.assert_array_equal(params.gravity, 9.81)  # exact, above
    np.testing.assert_array_equal(params.damping, 0.0)  # exact, above


# ---------------------------------------------------------------------------- kinematics


def test_joint_positions_closed_form_two_link():
    rng = np.random.default_rng(1)
    params = random_parameters(rng, 5, 2)
    arm = PlanarArm(params)
    q = rng.uniform(-np.pi, np.pi, (5, 2))
    l1, l2 = params.lengths.T
    elbow = np.stack([l1 * np.cos(q[:, 0]), l1 * np.sin(q[:, 0])], axis=-1)
    tip = elbow + np.stack(
        [l2 * np.cos(q[:, 0] + q[:, 1]), l2 * np.sin(q[:, 0] + q[:, 1])], axis=-1
    )
    points = arm.joint_positions(q)
    # rounding: coordinates are sums of l cos(phi) / l sin(phi) over two links (operands up
    # to l1 + l2 <= 3 m): an angle sum, a cos or sin (4 ulps), a product and a sum per link,
    # both sides -> rounding_tolerance(3 m, 10), absolute (coordinates cross zero).
    position_atol = rounding_tolerance(3.0, 10)
    # exact: the base is the origin, built as zeros with no arithmetic.
    np.testing.assert_allclose(points[:, 0], 0.0, rtol=0, atol=0)
    np.testing.assert_allclose(points[:, 1], elbow, rtol=0, atol=position_atol)
    np.testing.assert_allclose(points[:, 2], tip, rtol=0, atol=position_atol)
    np.testing.assert_allclose(arm.tip_position(q), tip, rtol=0, atol=position_atol)
    # The free-function kinematics module agrees with the arm's own method.
    np.testing.assert_allclose(
        kinematics.joint_positions(q, params.lengths), points, rtol=0, atol=position_atol
    )
    np.testing.assert_allclose(
        kinematics.tip_position(q, params.lengths), tip, rtol=0, atol=position_atol
    )


@pytest.mark.parametrize("n_joints", [1, 3, 5])
def test_link_lengths_preserved(n_joints):
    rng = np.random.default_rng(n_joints)
    params = random_parameters(rng, 4, n_joints)
    arm = PlanarArm(params)
    points = arm.joint_positions(rng.uniform(-np.pi, np.pi, (4, n_joints)))
    segment = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    # Rigid links: joint-to-joint distances equal the lengths up to rounding. The angle's
    # own rounding does not change a step's length; what remains is cos/sin and the product
    # (~10 ulps of l), the cumulative sum of n steps and the difference (rounded at the size
    # of the coordinates, up to the arm's total length), and the norm: rounding_tolerance
    # (total length, 2n + 12).
    total = params.lengths.sum(-1).max()
    np.testing.assert_allclose(
        segment, params.lengths, rtol=0, atol=rounding_tolerance(total, 2 * n_joints + 12)
    )


# ---------------------------------------------------------------------------- mass matrix


@pytest.mark.parametrize("n_joints", [1, 2, 3, 4, 5])
def test_mass_matrix_symmetric_positive_definite(n_joints):
    rng = np.random.default_rng(10 + n_joints)
    n_samples = 7
    arm = PlanarArm(random_parameters(rng, n_samples, n_joints))
    q = rng.uniform(-np.pi, np.pi, (6, n_samples, n_joints))  # extra leading batch axis
    mass = arm.mass_matrix(q)
    assert mass.shape == (6, n_samples, n_joints, n_joints)
    # M is assembled by cumulative sums of a symmetric H; asymmetry can only come from
    # summation order: rounding of at most n^2 additions on entries up to max|M| (the
    # operands, also for the small off-diagonal entries) -> rounding_tolerance(max|M|, n^2).
    np.testing.assert_allclose(
        mass, np.swapaxes(mass, -1, -2), rtol=0,
        atol=rounding_tolerance(np.abs(mass).max(), n_joints**2),
    )
    eigenvalues = np.linalg.eigvalsh(mass)
    # Each eigenvalue must be positive by more than the rounding of the decomposition
    # (~eps * largest eigenvalue): a real PD margin, not a rounding accident.
    assert np.all(eigenvalues > 1e3 * EPS * eigenvalues[..., -1:])


@pytest.mark.parametrize("n_joints", [1, 2, 3, 5])
def test_kinetic_energy_is_quadratic_form_of_mass_matrix(n_joints):
    """T = 1/2 qd^T M(q) qd: energy() minus its value at rest equals the quadratic form."""
    rng = np.random.default_rng(20 + n_joints)
    arm = PlanarArm(random_parameters(rng, 5, n_joints))
    q, qd, _ = random_state(rng, 5, n_joints)
    kinetic = arm.energy(np.concatenate([q, qd], -1)) - arm.energy(
        np.concatenate([q, 0 * qd], -1)
    )
    quadratic = 0.5 * np.einsum("sk,skl,sl->s", qd, arm.mass_matrix(q), qd)
    # Difference of energies of size ~50 J: cancellation leaves ~1e-14 absolute error;
    # atol 1e-11 covers that, rtol 1e-12 the evaluation of two independent forms.
    np.testing.assert_allclose(kinetic, quadratic, rtol=1e-12, atol=1e-11)


# ---------------------------------------------------------------------------- closed forms


def two_link_textbook(params: ArmParameters, q, qd, tau):
    """Spong/Craig two-link terms; the tip payload is a second point body on link 2."""
    l1, l2 = params.lengths.T
    m1, m2 = params.masses.T
    lc1, lc2 = params.com.T
    i1, i2 = params.inertia.T
    mp, g = params.payload, params.gravity
    q1, q2 = q[..., 0], q[..., 1]
    qd1, qd2 = qd[..., 0], qd[..., 1]
    # Bodies riding on link 2: (mass, distance from joint 2, inertia about own com).
    link2_bodies = [(m2, lc2, i2), (mp, l2, 0.0)]
    m11 = m1 * lc1**2 + i1 + sum(
        m * (l1**2 + lc**2 + 2 * l1 * lc * np.cos(q2)) + inertia
        for m, lc, inertia in link2_bodies
    )
    m12 = sum(m * (lc**2 + l1 * lc * np.cos(q2)) + inertia for m, lc, inertia in link2_bodies)
    m22 = sum(m * lc**2 + inertia for m, lc, inertia in link2_bodies)
    h = -sum(m * l1 * lc for m, lc, _ in link2_bodies) * np.sin(q2)
    coriolis = np.stack([h * qd2**2 + 2 * h * qd1 * qd2, -h * qd1**2], axis=-1)
    gravity = np.stack(
        [
            m1 * lc1 * g * np.cos(q1)
            + sum(m * (l1 * g * np.cos(q1) + lc * g * np.cos(q1 + q2)) for m, lc, _ in
                  link2_bodies),
            sum(m * lc for m, lc, _ in link2_bodies) * g * np.cos(q1 + q2),
        ],
        axis=-1,
    )
    mass = np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)
    rhs = tau - coriolis - gravity - params.damping * qd
    return mass, coriolis + gravity, np.linalg.solve(mass, rhs[..., None])[..., 0]


def test_two_link_matches_textbook_closed_form():
    rng = np.random.default_rng(3)
    n_samples = 16
    params = random_parameters(rng, n_samples, 2)
    arm = PlanarArm(params)
    q, qd, tau = random_state(rng, n_samples, 2)
    mass, bias, qdd = two_link_textbook(params, q, qd, tau)
    # Entries of size ~10 from two different groupings of the same sums: ~1e-15 relative.
    np.testing.assert_allclose(arm.mass_matrix(q), mass, rtol=1e-12, atol=1e-12)
    # Accelerations ~10-100 rad/s^2 from a 2x2 solve whose conditioning is modest
    # (cond(M) < 1e3 for these parameters): rounding ~1e-13 relative, so 1e-10 leaves
    # ample margin and still catches any wrong term (those are O(1) relative).
    np.testing.assert_allclose(arm.acceleration(q, qd, tau), qdd, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(
        arm.inverse_dynamics(q, qd, qdd), tau, rtol=1e-10, atol=1e-10
    )
    # And C qd + N alone: inverse dynamics at qdd = 0 without damping is the bias.
    undamped = PlanarArm(ArmParameters(**{**params.__dict__, "damping": 0 * params.damping}))
    np.testing.assert_allclose(
        undamped.inverse_dynamics(q, qd, 0 * qd), bias, rtol=1e-12, atol=1e-11
    )


@functools.cache
def symbolic_three_link():
    """M(q) and C(q, qd) qd + N(q) of a 3-link arm from its Lagrangian, in relative angles.

    Independent of PlanarArm: positions are written in relative angles, velocities come
    from their q-Jacobians, and Lagrange's equations are differentiated by sympy.
    """
    n = 3
    q, qd = sp.symbols("q0:3"), sp.symbols("qd0:3")
    lengths, masses = sp.symbols("l0:3"), sp.symbols("m0:3")
    com, inertia = sp.symbols("c0:3"), sp.symbols("I0:3")
    payload, gravity = sp.symbols("m_p g")
    phi = [sum(q[: i + 1]) for i in range(n)]

    def point(link, distance):
        x = sum(lengths[k] * sp.cos(phi[k]) for k in range(link)) + distance * sp.cos(phi[link])
        y = sum(lengths[k] * sp.sin(phi[k]) for k in range(link)) + distance * sp.sin(phi[link])
        return x, y

    bodies = [(masses[i], point(i, com[i])) for i in range(n)]
    bodies.append((payload, point(n - 1, lengths[n - 1])))
    kinetic, potential = 0, 0
    for mass, (x, y) in bodies:
        xd = sum(sp.diff(x, q[j]) * qd[j] for j in range(n))
        yd = sum(sp.diff(y, q[j]) * qd[j] for j in range(n))
        kinetic += mass * (xd**2 + yd**2) / 2
        potential += mass * gravity * y
    for i in range(n):
        kinetic += inertia[i] * sum(qd[: i + 1]) ** 2 / 2
    momentum = [sp.diff(kinetic, qd[i]) for i in range(n)]
    mass_matrix = [[sp.diff(momentum[i], qd[j]) for j in range(n)] for i in range(n)]
    # d/dt dT/dqd_i - dT/dq_i + dV/dq_i = sum_j M_ij qdd_j + bias_i
    bias = [
        sum(sp.diff(momentum[i], q[j]) * qd[j] for j in range(n))
        - sp.diff(kinetic, q[i])
        + sp.diff(potential, q[i])
        for i in range(n)
    ]
    args = (q, qd, lengths, masses, com, inertia, payload, gravity)
    mass_f = [[sp.lambdify(args, entry, "numpy") for entry in row] for row in mass_matrix]
    bias_f = [sp.lambdify(args, entry, "numpy") for entry in bias]
    return mass_f, bias_f


def symbolic_terms(params: ArmParameters, q, qd):
    mass_f, bias_f = symbolic_three_link()
    args = (
        tuple(q.T), tuple(qd.T), tuple(params.lengths.T), tuple(params.masses.T),
        tuple(params.com.T), tuple(params.inertia.T), params.payload, params.gravity,
    )
    shape = q.shape[:-1]
    mass = np.stack(
        [np.stack([np.broadcast_to(f(*args), shape) for f in row], -1) for row in mass_f], -2
    )
    bias = np.stack([np.broadcast_to(f(*args), shape) for f in bias_f], -1)
    return mass, bias


def test_three_link_matches_sympy_lagrangian():
    rng = np.random.default_rng(4)
    n_samples = 12
    params = random_parameters(rng, n_samples, 3)
    arm = PlanarArm(params)
    q, qd, tau = random_state(rng, n_samples, 3)
    mass, bias = symbolic_terms(params, q, qd)
    qdd = np.linalg.solve(mass, (tau - bias - params.damping * qd)[..., None])[..., 0]
    # Same physics, different algebra (absolute-angle D/H form vs relative-angle sympy
    # expressions): agreement is limited only by rounding, ~1e-14 relative for these
    # well-conditioned 3x3 systems; 1e-10 (the brief's bound) is loose against rounding
    # and tight against any modelling slip.
    np.testing.assert_allclose(arm.mass_matrix(q), mass, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(arm.acceleration(q, qd, tau), qdd, rtol=1e-10, atol=1e-10)
    qdd_any = rng.uniform(-20, 20, (n_samples, 3))
    expected_tau = (
        np.einsum("skl,sl->sk", mass, qdd_any) + bias + params.damping * qd
    )
    np.testing.assert_allclose(
        arm.inverse_dynamics(q, qd, qdd_any), expected_tau, rtol=1e-10, atol=1e-10
    )


# ---------------------------------------------------------------------------- identities


@pytest.mark.parametrize("n_joints", [1, 2, 3, 5])
def test_inverse_dynamics_inverts_acceleration(n_joints):
    rng = np.random.default_rng(30 + n_joints)
    n_samples = 9
    arm = PlanarArm(random_parameters(rng, n_samples, n_joints))
    q, qd, tau = random_state(rng, n_samples, n_joints)
    qdd = arm.acceleration(q, qd, tau)
    # Round trip through a solve: error ~ cond(M) * eps * (|tau| + |bias|) with cond(M)
    # up to ~1.5e3 for 5 random links and torques/bias ~100 N m -> ~1e-11 absolute.
    np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), tau, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("damped", [False, True])
@pytest.mark.parametrize("n_joints", [1, 2, 4])
def test_absolute_form_matches_relative_form(n_joints, damped):
    rng = np.random.default_rng(40 + n_joints)
    n_samples = 6
    arm = PlanarArm(random_parameters(rng, n_samples, n_joints, damped=damped))
    q, qd, tau = random_state(rng, n_samples, n_joints)
    x = np.concatenate([q, qd], -1)
    x_abs = arm.to_absolute(x)
    # rounding: the maps are inverses up to the rounding of the cumulative sum (n additions)
    # and the difference (one), on operands up to the largest cumulative angle or rate
    # (n pi rad, 3 n rad/s) -> rounding_tolerance(n pi, n + 1), absolute.
    cumulative_atol = rounding_tolerance(n_joints * np.pi, n_joints + 1)
    np.testing.assert_allclose(arm.to_relative(x_abs), x, rtol=0, atol=cumulative_atol)
    np.testing.assert_allclose(
        x_abs[..., :n_joints], np.cumsum(q, -1), rtol=0, atol=cumulative_atol
    )
    relative = arm.state_derivative(x, tau)
    absolute = arm.absolute_state_derivative(x_abs, arm.generalised_torque(tau))
    # to_absolute is linear, so d/dt x_abs = to_absolute(d/dt x) (cumsum of the relative
    # derivative). Two solves of differently assembled systems: rounding ~1e-13 of
    # accelerations ~100 rad/s^2 -> rtol/atol 1e-10.
    np.testing.assert_allclose(absolute, arm.to_absolute(relative), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(arm.to_relative(absolute), relative, rtol=1e-10, atol=1e-10)


def test_generalised_torque_virtual_work():
    """Q . dphi = tau . dq for every virtual displacement: Q = S^T tau."""
    rng = np.random.default_rng(5)
    tau = rng.normal(size=(4, 3))
    dq = rng.normal(size=(4, 3))
    work_q = np.sum(PlanarArm.generalised_torque(tau) * np.cumsum(dq, -1), -1)
    # Sums of three O(1) products: rounding ~1e-15.
    np.testing.assert_allclose(work_q, np.sum(tau * dq, -1), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("n_joints", [2, 3])
def test_power_balance(n_joints):
    """dE/dt along the motion equals tau . qd - qd^T B qd (work of torques and damping).

    dE/dt = grad E . f(x) is taken by complex step (exact to rounding), so this checks
    the damping sign and the torque mapping against energy() at a single state.
    """
    rng = np.random.default_rng(50 + n_joints)
    n_samples = 8
    params = random_parameters(rng, n_samples, n_joints)
    arm = PlanarArm(params)
    q, qd, tau = random_state(rng, n_samples, n_joints)
    x = np.concatenate([q, qd], -1)
    step = 1e-30
    rate = arm.energy(x + 1j * step * arm.state_derivative(x, tau)).imag / step
    power = np.sum(tau * qd, -1) - np.sum(params.damping * qd * qd, -1)
    # The complex step has no cancellation; the remaining error is rounding in terms of
    # size ~|M qd qdd| ~ 1e3 W, i.e. ~1e-12 absolute.
    np.testing.assert_allclose(rate, power, rtol=1e-11, atol=1e-10)


# ---------------------------------------------------------------------------- complex step


def solve_tolerance(arm: PlanarArm, q, qdd, operations: int) -> float:
    """Rounding allowance of an acceleration qdd solved from the absolute-angle inertia
    matrix H(q) by a backward-stable solve: |error| <= cond(H) (|phidd| + |rhs| / |H|) c u
    <= 2 cond(H) c u |phidd|, with c u from rounding_tolerance of `operations` and
    |phidd| <= n max|qdd| (phidd = cumsum(qdd))."""
    phi = np.cumsum(q, -1)
    inertia_matrix = arm.D * np.cos(phi[..., :, None] - phi[..., None, :])
    condition = float(np.linalg.cond(inertia_matrix).max())
    phidd_size = q.shape[-1] * float(np.abs(qdd).max())
    return 2.0 * condition * rounding_tolerance(phidd_size, operations)


def test_complex_step_derivative_in_torque_is_inverse_mass_matrix():
    rng = np.random.default_rng(6)
    n_samples, n_joints = 5, 3
    arm = PlanarArm(random_parameters(rng, n_samples, n_joints))
    q, qd, tau = random_state(rng, n_samples, n_joints)
    inverse_mass = np.linalg.inv(arm.mass_matrix(q))
    step_complex, step_fd = 1e-20, 1e-3
    for j in range(n_joints):
        direction = np.zeros(n_joints)
        direction[j] = 1.0
        complex_step = arm.acceleration(q, qd, tau + 1j * step_complex * direction)
        derivative = complex_step.imag / step_complex
        central = (
            arm.acceleration(q, qd, tau + step_fd * direction)
            - arm.acceleration(q, qd, tau - step_fd * direction)
        ) / (2 * step_fd)
        # qdd is affine in tau, so central differences have no truncation error; what
        # remains is cancellation, eps * |qdd| / step_fd ~ 1e-11 relative: rtol 1e-6 (the
        # brief's bound) is generous, atol 1e-9 covers entries of M^-1 near zero.
        np.testing.assert_allclose(derivative, central, rtol=1e-6, atol=1e-9)
        # Exact linearity: d qdd / d tau_j is the j-th column of M^-1, and the real part
        # of the complex evaluation is the real acceleration (step^2 terms vanish).
        np.testing.assert_allclose(derivative, inverse_mass[..., j], rtol=1e-10, atol=1e-12)
        # a solve: the right-hand sides agree (tau's imaginary part, 1e-20, is far below an
        # ulp of the real parts), but the complex and the real solve take different LAPACK
        # kernels. Each is backward stable, so within 2 cond(H) x the rounding of its ~n
        # operations per entry relative to |phidd| (H the absolute-angle inertia matrix);
        # 10 n operations also cover the difference phidd -> qdd.
        real = arm.acceleration(q, qd, tau)
        np.testing.assert_allclose(
            complex_step.real, real, rtol=0, atol=solve_tolerance(arm, q, real, 10 * n_joints)
        )


def test_complex_step_derivative_in_state_matches_finite_differences():
    """The nonlinear paths (q and qd enter through sin/cos and squares) are analytic too."""
    rng = np.random.default_rng(7)
    n_samples, n_joints = 4, 3
    arm = PlanarArm(random_parameters(rng, n_samples, n_joints))
    q, qd, tau = random_state(rng, n_samples, n_joints)
    x = np.concatenate([q, qd], -1)
    step_complex, step_fd = 1e-20, 1e-5
    for k in range(2 * n_joints):
        direction = np.zeros(2 * n_joints)
        direction[k] = 1.0
        derivative = arm.state_derivative(x + 1j * step_complex * direction, tau).imag
        derivative /= step_complex
        central = (
            arm.state_derivative(x + step_fd * direction, tau)
            - arm.state_derivative(x - step_fd * direction, tau)
        ) / (2 * step_fd)
        # Central differences: truncation ~step^2 |f'''| ~ 1e-9 and cancellation
        # ~eps |f| / step ~ 1e-9 for |f| ~ 100, so 1e-6 relative is safe; atol 1e-6 covers
        # derivative entries that vanish (e.g. d qdot / d q).
        np.testing.assert_allclose(derivative, central, rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------------------- energy


def free_motion_case(n_joints: int, damped: bool = False):
    rng = np.random.default_rng(60 + n_joints)
    n_samples = 4
    params = ArmParameters.broadcast(
        n_samples,
        rng.uniform(0.6, 1.2, (n_samples, n_joints)),
        rng.uniform(0.5, 2.0, (n_samples, n_joints)),
        payload=rng.uniform(0.3, 1.5, n_samples),  # nonzero payload on every sample
        gravity=9.81,
        damping=0.3 if damped else 0.0,
    )
    pose = np.concatenate([rng.uniform(-1.0, 1.0, n_joints), rng.uniform(-2.0, 2.0, n_joints)])
    return PlanarArm(params), np.tile(pose, (n_samples, 1))


GRID = np.linspace(0.0, 1.5, 151)


def zero_torque(n_joints: int) -> BSpline:
    # Cubic clamped spline with all-zero control points: tau(t) = 0 for the reference.
    knots = np.concatenate([np.zeros(4), np.full(4, GRID[-1])])
    return BSpline(knots, np.zeros((4, n_joints)), 3)


def energy_rounding(arm: PlanarArm, states: np.ndarray, n_steps: int, n_stages: int) -> float:
    """Rounding in E [J] of a run of n_steps Runge-Kutta steps, and of E's evaluation.

    E is an invariant of the exact flow, so a state perturbation made by a step's rounding
    shifts E by grad E . delta and the flow then carries that shift unchanged (it is not
    amplified like the state error of a chaotic arm). Each state component k is rounded by
    at most stepping_rounding(max |y_k|, ...) over the run (tests/integration_bounds), and
    moves E by |dE/dy_k| (complex step) times that. energy() itself: cos (4 ulps), the
    n^2-term quadratic form and the n-term potential, 4 n^2 + 8 operations on operands up
    to 1/2 sum |D_kl| |phid_k| |phid_l| + sum |G_k|; counted twice (E(t) - E(0))."""
    n = arm.n_joints
    gradient = np.stack(
        [
            arm.energy(states + 1j * 1e-30 * np.eye(2 * n)[k]).imag / 1e-30
            for k in range(2 * n)
        ],
        axis=-1,
    )
    stepping = sum(
        float(np.max(np.abs(gradient[..., k])))
        * stepping_rounding(float(np.max(np.abs(states[..., k]))), n_steps, n_stages)
        for k in range(2 * n)
    )
    phid = np.abs(np.cumsum(states[..., n:], axis=-1))
    operand = 0.5 * np.einsum("...k,skl,...l->...", phid, np.abs(arm.D), phid) + np.sum(
        np.abs(arm.gravity_moment), axis=-1
    )
    return stepping + 2 * rounding_tolerance(float(np.max(operand)), 4 * n * n + 8)


def fixed_step_energy(arm: PlanarArm, x0: np.ndarray, n_joints: int):
    """E on GRID of the fixed DOP853 run at 5 ms, and the run's error bound in E [J]: step
    doubling on E (the run at 2.5 ms, safety 2) plus energy_rounding."""
    coarse = FixedStepIntegrator(GRID, None, "dop853", max_step=0.005)
    fine = FixedStepIntegrator(GRID, halved_knots(coarse.nodes), "dop853", None)
    assert fine.n_steps == 2 * coarse.n_steps
    runs = [
        run.integrate(
            arm.state_derivative, x0, np.zeros((run.n_steps, run.tableau.n_stages, n_joints))
        )
        for run in (coarse, fine)
    ]
    energies = [arm.energy(states) for states in runs]
    truncation = richardson_error(*energies, coarse.tableau.order)
    rounding = energy_rounding(arm, runs[0], coarse.n_steps, coarse.tableau.n_stages)
    return energies[0], RICHARDSON_SAFETY * truncation + rounding


class CountingArm:
    """The arm's state_derivative, counting its calls (the reference's step count)."""

    def __init__(self, arm: PlanarArm) -> None:
        self.arm, self.calls = arm, 0

    def state_derivative(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        self.calls += 1
        return self.arm.state_derivative(x, tau)


@pytest.mark.parametrize("n_joints", [2, 3])
def test_energy_conserved_reference(n_joints):
    arm, x0 = free_motion_case(n_joints)
    counted = CountingArm(arm)
    states = reference_trajectory(counted, zero_torque(n_joints), x0, GRID, rtol=1e-12, atol=1e-12)
    looser = reference_trajectory(arm, zero_torque(n_joints), x0, GRID, rtol=1e-11, atol=1e-11)
    energy = arm.energy(states)
    assert np.all(np.abs(energy[0]) > 1.0)  # a drift is measured against a real energy
    # The exact flow conserves E, so E(t) - E(0) of the rtol-1e-12 run is its integration
    # error in E: at most 2 |E of its 10x looser twin - E| (the tighter-run assumption of
    # tests/integration_bounds, applied to E), plus E's evaluation and the run's rounding
    # (energy_rounding; DOP853 takes 12 evaluations a step, so calls / 12 bounds its step
    # count). A wrong Coriolis or gravity term drifts by O(1) J in both runs alike.
    bound = tighter_run_error(arm.energy(looser), energy) + energy_rounding(
        arm, states, counted.calls // 12 + 1, 12
    )
    drift = float(np.max(np.abs(energy - energy[0])))
    assert drift <= bound, (drift, bound)
    assert np.ptp(states[:, :, :n_joints]) > 1.0  # the arm really moved


@pytest.mark.parametrize("n_joints", [2, 3])
def test_energy_conserved_fixed_step(n_joints):
    arm, x0 = free_motion_case(n_joints)
    energy, bound = fixed_step_energy(arm, x0, n_joints)
    # E(t) - E(0) is the fixed run's error in E: within its step-doubling bound. A
    # tableau whose order is lower than claimed, or dynamics that do not conserve E, fail.
    drift = float(np.max(np.abs(energy - energy[0])))
    assert drift <= bound, (drift, bound)


@pytest.mark.parametrize("n_joints", [2, 3])
def test_energy_non_increasing_with_damping(n_joints):
    arm, x0 = free_motion_case(n_joints, damped=True)
    energy, bound = fixed_step_energy(arm, x0, n_joints)
    # Damping only dissipates: E(t + dt) <= E(t) in exact arithmetic; each of the two
    # values carries the run's error bound in E (as in the undamped test), so an increase
    # beyond 2 x that bound between grid points is a real energy source.
    assert np.all(np.diff(energy, axis=0) <= 2 * bound), (np.max(np.diff(energy, axis=0)), bound)
    # And damping really dissipates: the loss is visible, not just within tolerance.
    assert np.all(energy[0] - energy[-1] > 1e-2)


@pytest.mark.parametrize("damped", [False, True])
@pytest.mark.parametrize("n_joints", [1, 2, 3])
def test_forward_sensitivities_match_complex_step(n_joints, damped):
    """Hand-written tangents of absolute_state_derivative equal its complex-step derivative."""
    rng = np.random.default_rng(70 + n_joints)
    n_samples, n_dir = 5, 4
    arm = PlanarArm(random_parameters(rng, n_samples, n_joints, damped=damped))
    q, qd, tau = random_state(rng, n_samples, n_joints)
    x_abs = arm.to_absolute(np.concatenate([q, qd], -1))
    force = arm.generalised_torque(tau)
    dx = rng.normal(size=(n_samples, 2 * n_joints, n_dir))
    dforce = rng.normal(size=(n_samples, n_joints, n_dir))
    combined = arm.absolute_state_derivative_with_tangents(
        np.concatenate([x_abs[..., None], dx], -1), np.concatenate([force[..., None], dforce], -1)
    )
    assert combined.shape == (n_samples, 2 * n_joints, 1 + n_dir)
    # Column 0 is the plain derivative (same operations up to inv vs solve: rounding).
    np.testing.assert_allclose(combined[..., 0], arm.absolute_state_derivative(x_abs, force),
                               rtol=1e-11, atol=1e-11)
    step = 1e-30
    for d in range(n_dir):
        expected = arm.absolute_state_derivative(
            x_abs + 1j * step * dx[..., d], force + 1j * step * dforce[..., d]
        ).imag / step
        # The complex step is exact to rounding; the tangents go through an explicit
        # inverse of H (cond <= ~1e2 here) on terms ~1e2-1e3: 1e-10 relative is safe and
        # any wrong chain-rule term is O(1).
        np.testing.assert_allclose(combined[..., 1 + d], expected, rtol=1e-10, atol=1e-10)
