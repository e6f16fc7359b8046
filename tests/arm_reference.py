"""Independent references for the paper's planar two-link arm (not a test module).

Nothing here calls motionuq: the clamped B-spline is scipy's `BSpline` on a knot vector
written from its definition, the dynamics are the textbook two-link closed form (Spong,
Craig: relative angles, uniform rods, the payload a point mass at the tip, no damping),
the forward dynamics are integrated by scipy's `solve_ivp` (DOP853), the geometry is
written out (joint positions, the wall distance of the moving joints, the link-circle
distance by the clamped projection onto the segment), and the Gauss rules and statistics
are numpy's Gauss-Legendre nodes with weighted sums.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import BSpline


def clamped_spline(duration: float, degree: int, control_points: np.ndarray) -> BSpline:
    """The clamped uniform B-spline of the control points (n_ctrl, n) on [0, duration]:
    the end knots repeated degree + 1 times, the interior knots evenly spaced."""
    n_ctrl = len(control_points)
    inner = np.linspace(0.0, duration, n_ctrl - degree + 1)[1:-1]
    knots = np.r_[np.zeros(degree + 1), inner, np.full(degree + 1, duration)]
    return BSpline(knots, np.asarray(control_points, dtype=float), degree)


@dataclass(frozen=True)
class Arm:
    """Two rods (lengths [m], masses [kg]; centre of mass of link 2 at lc2 [m] from its
    joint, l2 / 2 when None; inertia about the centre of mass m l^2 / 12, a uniform rod's)
    with a tip payload [kg] under gravity [m/s^2] along -y; every field may be an array
    over systems (broadcast)."""

    payload: np.ndarray | float = 1.0
    gravity: np.ndarray | float = 1.0
    l1: np.ndarray | float = 1.0
    l2: np.ndarray | float = 1.0
    m1: np.ndarray | float = 1.0
    m2: np.ndarray | float = 1.0
    lc2: np.ndarray | float | None = None

    def terms(self, q: np.ndarray, qd: np.ndarray):
        """M (..., 2, 2) and the bias C(q, qd) qd + G(q) (..., 2) of angles q (..., 2)."""
        l1, l2, m1, m2, mp, g = self.l1, self.l2, self.m1, self.m2, self.payload, self.gravity
        lc1, lc2 = l1 / 2, l2 / 2 if self.lc2 is None else self.lc2
        i1, i2 = m1 * l1**2 / 12, m2 * l2**2 / 12
        c1, c2, c12 = np.cos(q[..., 0]), np.cos(q[..., 1]), np.cos(q[..., 0] + q[..., 1])
        s2 = np.sin(q[..., 1])
        m11 = (m1 * lc1**2 + i1 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + i2
               + mp * (l1**2 + l2**2 + 2 * l1 * l2 * c2))  # fmt: skip
        m12 = m2 * (lc2**2 + l1 * lc2 * c2) + i2 + mp * (l2**2 + l1 * l2 * c2)
        m22 = m2 * lc2**2 + i2 + mp * l2**2 + 0 * c2
        h = -(m2 * l1 * lc2 + mp * l1 * l2) * s2
        qd1, qd2 = qd[..., 0], qd[..., 1]
        g1 = (m1 * lc1 + m2 * l1 + mp * l1) * g * c1 + (m2 * lc2 + mp * l2) * g * c12
        g2 = (m2 * lc2 + mp * l2) * g * c12
        bias = np.stack([h * qd2**2 + 2 * h * qd1 * qd2 + g1, -h * qd1**2 + g2], axis=-1)
        mass = np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)
        return mass, bias

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """tau = M(q) qdd + C(q, qd) qd + G(q) [N m]."""
        mass, bias = self.terms(q, qd)
        return np.einsum("...ij,...j->...i", mass, qdd) + bias

    def acceleration(self, q, qd, tau) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - G), the 2x2 inverse written out."""
        mass, bias = self.terms(q, qd)
        rhs = tau - bias
        det = mass[..., 0, 0] * mass[..., 1, 1] - mass[..., 0, 1] ** 2
        a1 = (mass[..., 1, 1] * rhs[..., 0] - mass[..., 0, 1] * rhs[..., 1]) / det
        a2 = (mass[..., 0, 0] * rhs[..., 1] - mass[..., 0, 1] * rhs[..., 0]) / det
        return np.stack([a1, a2], axis=-1)

    def joints(self, q: np.ndarray) -> np.ndarray:
        """Base, elbow and tip positions (..., 3, 2) [m]."""
        a1, a12 = q[..., 0], q[..., 0] + q[..., 1]
        l1, l2 = np.asarray(self.l1), np.asarray(self.l2)
        elbow = np.stack([l1 * np.cos(a1), l1 * np.sin(a1)], axis=-1)
        tip = elbow + np.stack([l2 * np.cos(a12), l2 * np.sin(a12)], axis=-1)
        return np.stack([np.zeros_like(elbow), elbow, tip], axis=-2)


def states_under(arm: Arm, law, breaks, q0, qd0, times, n_systems: int, rtol: float):
    """States [q, qd] (n_systems, n_t, 4) of n_systems arms (the fields of `arm` of shape
    (n_systems,) or scalars) driven by tau = law(t, q, qd) (q, qd (n_systems, 2)), from
    (q0, qd0), at `times`: solve_ivp (DOP853, rtol, atol rtol * 1e-2) of the stacked
    systems, restarted at every breakpoint (the knots: each step sees a polynomial)."""
    state = np.tile(np.r_[q0, qd0], (n_systems, 1)).ravel()

    def rhs(t, y):
        x = y.reshape(n_systems, 4)
        tau = np.broadcast_to(law(t, x[:, :2], x[:, 2:]), (n_systems, 2))
        return np.concatenate([x[:, 2:], arm.acceleration(x[:, :2], x[:, 2:], tau)], 1).ravel()

    breaks = np.unique(breaks)
    out = np.empty((len(times), n_systems * 4))
    for index, (left, right) in enumerate(itertools.pairwise(breaks)):
        last = index == len(breaks) - 2
        inside = (times >= left) & ((times < right) | last)
        t_eval = times[inside]
        if not t_eval.size or t_eval[-1] < right:
            t_eval = np.r_[t_eval, right]  # the state at the knot, for the next interval
        solution = solve_ivp(rhs, (left, right), state, method="DOP853", rtol=rtol,
                             atol=rtol * 1e-2, t_eval=t_eval)  # fmt: skip
        assert solution.success, solution.message
        out[inside] = solution.y[:, : int(inside.sum())].T
        state = solution.y[:, -1]
    return out.reshape(len(times), n_systems, 4).transpose(1, 0, 2)


def open_loop_states(arm: Arm, torque: BSpline, q0, qd0, times, n_systems: int, rtol: float):
    """`states_under` the torque spline, the same for every system."""
    return states_under(arm, lambda t, q, qd: torque(t), torque.t, q0, qd0, times, n_systems,
                        rtol)  # fmt: skip


def pd_law(path: BSpline, nominal: Arm, kp, kd):
    """tau(t, q, qd) = tau_ff(t) + Kp (q_ref - q) + Kd (qd_ref - qd), tau_ff the nominal
    arm's inverse dynamics of the path q_ref (unsaturated)."""
    rate, acceleration = path.derivative(1), path.derivative(2)

    def law(t, q, qd):
        q_ref, qd_ref = path(t), rate(t)
        feedforward = nominal.inverse_dynamics(q_ref, qd_ref, acceleration(t))
        return feedforward + np.asarray(kp) * (q_ref - q) + np.asarray(kd) * (qd_ref - qd)

    return law


def wall_distances(joints: np.ndarray) -> np.ndarray:
    """x of the moving joints (..., 2) [m]: the distance to the wall x >= 0."""
    return joints[..., 1:, 0]


def link_circle_distances(joints: np.ndarray, center, radius: float) -> np.ndarray:
    """Signed distance (..., 2) [m] of each link (segment between consecutive joints) to a
    circle: the distance of the centre to its closest point on the segment, minus r."""
    start, end = joints[..., :-1, :], joints[..., 1:, :]
    along = end - start
    to_center = np.asarray(center, dtype=float) - start
    s = np.clip(np.sum(to_center * along, -1) / np.sum(along * along, -1), 0.0, 1.0)
    closest = start + s[..., None] * along
    return np.hypot(*np.moveaxis(np.asarray(center) - closest, -1, 0)) - radius


def gauss_uniform(low: float, high: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss-Legendre rule of U[low, high]: nodes and weights (summing to 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return low + (high - low) * (x + 1) / 2, w / 2


def weighted_mean_std(weights: np.ndarray, values: np.ndarray):
    """Mean and std over the leading (system) axis under the rule's weights."""
    mean = np.tensordot(weights, values, axes=(0, 0))
    return mean, np.sqrt(np.tensordot(weights, (values - mean) ** 2, axes=(0, 0)))
