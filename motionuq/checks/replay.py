"""A plan replayed on the true dynamics: what really happens to each realised system.

The reference integrator (`motionuq.models.reference`: adaptive DOP853, rtol 1e-10, the
model's compiled one per system or scipy's, `numerics.reference`) runs the plan as the
robot would, by the problem's formulation:

- forward (open loop): the torque spline, the same for every system;
- inverse (position control, ideal tracking): every system follows the planned path
  exactly, so nothing is integrated; its torques are its own inverse dynamics along the
  path, and a torque over a limit means the robot cannot follow the path;
- closed loop (PD tracking): tau = sat(tau_ff(t) + Kp (q_ref - q) + Kd (qd_ref - qd)),
  the feedforward the nominal arm's inverse dynamics of the path, saturated at the torque
  limits (what the drives can give), integrated through each system's forward dynamics.

`TrueMotion.torque` holds the torque each system asks for (before saturation), so the
share of systems that exceed a limit (inverse: cannot follow; closed loop: saturate) is
read off it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BSpline

from motionuq.models.base import Systems
from motionuq.models.reference import (
    TabulatedLaw,
    compiled_reference,
    reference_closed_loop,
    reference_trajectory,
)
from motionuq.models.world import distinct_of, take_rows
from motionuq.nlp.assemble import Built


@dataclass(frozen=True)
class TrueMotion:
    """The true dynamics of n_s systems on a grid: states [q, qd] (n_s, n_t, 2n), the
    model's geometry points (n_s, n_t, n_pts, n_dim), the tip (n_s, n_t, n_dim) and the
    torques the systems ask for, (n_s, n_t, n) [N m] (open loop: (1, n_t, n), the plan)."""

    states: NDArray
    points: NDArray
    tip: NDArray
    torque: NDArray


CHEBYSHEV_DEGREE = 40
"""Degree of the per-knot-interval Chebyshev tables of the tracking law's reference
(q_ref, qd_ref: polynomials of degree <= 3 there, held exactly; tau_ff: analytic there,
held to ~1e-13 relative, checked in the tests)."""


class PiecewiseChebyshev:
    """A vector function of time tabulated by Chebyshev interpolation on every interval
    between breakpoints: f(t) (..., m) from values at CHEBYSHEV_DEGREE + 1 Chebyshev points
    of each interval (exact for polynomials up to that degree, spectrally accurate for an
    analytic f). Evaluation is one Clenshaw sum: far cheaper than f itself."""

    def __init__(self, breakpoints: NDArray, f, degree: int = CHEBYSHEV_DEGREE) -> None:
        self.breaks = np.unique(np.asarray(breakpoints, dtype=float))
        nodes = np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))  # (k,) in (-1, 1)
        left, right = self.breaks[:-1], self.breaks[1:]
        times = 0.5 * (left + right)[:, None] + 0.5 * (right - left)[:, None] * nodes
        values = np.asarray(f(times.ravel()))  # (n_int * k, m)
        values = values.reshape(len(left), degree + 1, -1)
        vander = np.polynomial.chebyshev.chebvander(nodes, degree)  # (k, k)
        self.coefficients = np.linalg.solve(vander, values)  # (n_int, k, m)
        self._orders = np.arange(degree + 1, dtype=float)

    def __call__(self, t: float | NDArray) -> NDArray:
        """f at time(s) t [s]: (m,) for a scalar, (n_t, m) for times (n_t,). The Chebyshev
        polynomials as T_k(x) = cos(k arccos x), one product with the coefficients."""
        t = np.asarray(t, dtype=float)
        flat = np.atleast_1d(t)
        index = np.clip(np.searchsorted(self.breaks, flat, side="right") - 1, 0,
                        len(self.breaks) - 2)
        left, right = self.breaks[index], self.breaks[index + 1]
        x = np.clip((2.0 * flat - left - right) / (right - left), -1.0, 1.0)
        chebyshev = np.cos(np.arccos(x)[:, None] * self._orders)  # (n_t, k)
        out = np.einsum("tk,tkm->tm", chebyshev, self.coefficients[index])
        return out[0] if t.ndim == 0 else out


class TrackingLaw:
    """tau(t, x) = sat(tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd)) of a planned path.

    path: the joint path q_ref(t) (a BSpline [rad]); nominal: the nominal arm (a batch of
    one) whose inverse dynamics are the feedforward; kp, kd (n,); low, high (n,) [N m].
    The reference [q_ref, qd_ref, tau_ff] is tabulated once per knot interval
    (`PiecewiseChebyshev`): the adaptive integrator calls the law thousands of times.
    """

    def __init__(
        self,
        path: BSpline,
        nominal: Systems,
        kp: NDArray,
        kd: NDArray,
        low: NDArray,
        high: NDArray,
    ) -> None:
        self.q_ref, self.qd_ref, self.qdd_ref = path, path.derivative(1), path.derivative(2)
        self.breakpoints = np.unique(path.t)
        self.nominal = nominal
        self.kp, self.kd = np.asarray(kp, float), np.asarray(kd, float)
        self.low, self.high = np.asarray(low, float), np.asarray(high, float)
        self.table = PiecewiseChebyshev(self.breakpoints, self.reference)

    def reference(self, t: NDArray) -> NDArray:
        """[q_ref, qd_ref, tau_ff] (n_t, 3n) at times t (n_t,) [s], computed exactly."""
        q_ref, qd_ref, qdd_ref = self.q_ref(t), self.qd_ref(t), self.qdd_ref(t)
        tau_ff = self.nominal.inverse_dynamics(q_ref[:, None], qd_ref[:, None],
                                               qdd_ref[:, None])[:, 0]
        return np.concatenate([q_ref, qd_ref, tau_ff], axis=-1)

    def commanded(self, t: float | NDArray, x: NDArray) -> NDArray:
        """The unsaturated torque (..., n) at time(s) t (scalar, or (n_t,) with x (n_s,
        n_t, 2n)) of states x (..., 2n)."""
        n = len(self.kp)
        reference = self.table(t)
        q_ref, qd_ref, tau_ff = reference[..., :n], reference[..., n:2 * n], reference[..., 2 * n:]
        return tau_ff + self.kp * (q_ref - x[..., :n]) + self.kd * (qd_ref - x[..., n:])

    def __call__(self, t: float, x: NDArray) -> NDArray:
        """The applied (saturated) torque (n_s, n) at time t of states x (n_s, 2n)."""
        return np.clip(self.commanded(t, x), self.low, self.high)

    def tabulated(self) -> TabulatedLaw:
        """The law as the compiled reference integrator takes it (the same table)."""
        return TabulatedLaw(self.table.breaks, self.table.coefficients, self.kp, self.kd,
                            self.low, self.high)


def open_loop_law(torque: BSpline) -> TabulatedLaw:
    """An open-loop torque spline (n,) [N m] as a `TabulatedLaw`: on each knot interval a
    polynomial of the spline's degree, held by a Chebyshev series of that degree (exact up
    to rounding), no feedback, no saturation."""
    n = np.asarray(torque.c).shape[-1]
    zeros = np.zeros(n)

    def reference(t: NDArray) -> NDArray:
        tau = np.asarray(torque(t))
        return np.concatenate([np.zeros_like(tau), np.zeros_like(tau), tau], axis=-1)

    table = PiecewiseChebyshev(np.unique(torque.t), reference, degree=int(torque.k))
    return TabulatedLaw(table.breaks, table.coefficients, zeros, zeros,
                        np.full(n, -np.inf), np.full(n, np.inf))


def closed_loop_states(built: Built, systems: Systems, law: TrackingLaw, grid: NDArray) -> NDArray:
    """Relative states (n_t, n_s, 2n) on the grid [s] of the systems under the PD law, by the
    reference `numerics.reference` chooses (scipy when the model has no compiled one)."""
    states = None
    if built.reference == "compiled":
        states = compiled_reference(systems, law.tabulated(), grid)
    if states is None:
        states = reference_closed_loop(systems, law, law.breakpoints, systems.x0, grid)
    return states


def open_loop_states(built: Built, systems: Systems, torque: BSpline, grid: NDArray) -> NDArray:
    """Relative states (n_t, n_s, 2n) on the grid [s] of the systems under the torque spline,
    by the reference `numerics.reference` chooses (as `closed_loop_states`)."""
    states = None
    if built.reference == "compiled":
        states = compiled_reference(systems, open_loop_law(torque), grid)
    if states is None:
        states = reference_trajectory(systems, torque, systems.x0, grid)
    return states


def tracking_law(built: Built, control_points: NDArray) -> TrackingLaw:
    """The PD law of a closed-loop plan (joint-path control points (n_ctrl, n) [rad])."""
    feedback = built.feedback
    low, high = built.torque_limits
    return TrackingLaw(built.spline.spline(control_points), built.model.nominal(),
                       feedback.kp, feedback.kd, low, high)


@dataclass(frozen=True)
class TrueStates:
    """The integrated part of `TrueMotion`, before the geometry is placed: states [q, qd]
    (n_r, n_t, 2n) of the robots `robots` (a batch of n_r), `robot` (n_s,) the row of
    every system (None: row s is system s, n_r = n_s) and the torques the n_s systems ask
    for, (n_s, n_t, n) [N m] (open loop: (1, n_t, n), the plan)."""

    states: NDArray
    robots: Systems
    robot: NDArray | None
    torque: NDArray


def true_states(
    built: Built, control_points: NDArray, theta: NDArray, grid: NDArray
) -> TrueStates:
    """The true dynamics of the plan for parameter samples theta (n_s, n_p) on `grid` [s]
    (module docstring), only the distinct robots integrated (an uncertain environment:
    motionuq.models.world)."""
    systems = built.model.systems(theta) if theta.shape[1] else built.model.nominal()
    distinct, index = distinct_of(systems)
    spline = built.spline.spline(control_points)
    n = built.model.n_joints
    n_s = systems.n_samples
    if built.is_closed_loop:
        law = tracking_law(built, control_points)
        states = np.moveaxis(closed_loop_states(built, distinct, law, grid), 1, 0)  # (n_d, n_t, 2n)
        torque = law.commanded(grid, states)
        if index is not None:
            torque = take_rows(torque, index)
        return TrueStates(states, distinct, index, torque)
    if built.is_inverse:
        q, qd, qdd = (np.asarray(spline.derivative(k)(grid) if k else spline(grid))
                      for k in range(3))
        states = np.broadcast_to(np.concatenate([q, qd], axis=-1), (n_s, len(grid), 2 * n))
        tau = systems.inverse_dynamics(*(np.broadcast_to(v[:, None], (len(grid), n_s, n))
                                         for v in (q, qd, qdd)))
        return TrueStates(states, systems, None, np.moveaxis(tau, 1, 0))
    states = np.moveaxis(open_loop_states(built, distinct, spline, grid), 1, 0)
    return TrueStates(states, distinct, index, spline(grid)[None])


def shares_one_geometry(built: Built) -> bool:
    """Whether every system follows one path with one geometry (position control, no
    uncertain geometry): its points are placed once and shared."""
    return built.is_inverse and not built.is_closed_loop and not built.model.geometry_is_uncertain


def true_trajectories(
    built: Built, control_points: NDArray, theta: NDArray, grid: NDArray
) -> TrueMotion:
    """The true dynamics of the plan for parameter samples theta (n_s, n_p) on `grid` [s]
    (module docstring)."""
    return placed(built, true_states(built, control_points, theta, grid))


def placed(built: Built, true: TrueStates) -> TrueMotion:
    """The motion of `true_states` with its geometry placed, per system."""
    n = built.model.n_joints
    n_s = true.states.shape[0] if true.robot is None else len(true.robot)
    if shares_one_geometry(built):
        # One path, one geometry: placed once (for the nominal arm) and shared.
        nominal = built.model.nominal()
        q = np.ascontiguousarray(true.states[:1, :, :n])
        points, tip = nominal.points(q), nominal.tip(q)
        points = np.broadcast_to(points, (n_s, *points.shape[1:]))
        tip = np.broadcast_to(tip, (n_s, *tip.shape[1:]))
        return TrueMotion(np.asarray(true.states), points, tip, true.torque)
    # Integrated per distinct robot: its geometry placed there, handed to its systems.
    q = np.ascontiguousarray(true.states[..., :n])
    points, tip = true.robots.points(q), true.robots.tip(q)
    if true.robot is None:
        return TrueMotion(np.asarray(true.states), points, tip, true.torque)
    return TrueMotion(take_rows(true.states, true.robot), take_rows(points, true.robot),
                      take_rows(tip, true.robot), true.torque)
