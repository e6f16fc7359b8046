"""The decision spline: clamped B-splines (paper eq. 3) on scipy.interpolate.BSpline.

In the forward formulation the spline is the joint torques,
tau(t) = sum_c B_c(t) P_c with P (n_ctrl, n_joints) the control points. The spline is
clamped (the first and last knots repeated degree+1 times, interior knots uniform), so
tau(0) = P_0 and tau(t_f) = P_(n_ctrl-1). Because B_c(t) >= 0 and sum_c B_c(t) = 1, the
curve lies in the convex hull of its control points: bounds on the control points bound
the torque at every instant, not only on the grid.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BPoly, BSpline


class ClampedSpline:
    """Clamped uniform B-spline basis of given degree and size on [0, duration] [s]."""

    def __init__(self, duration: float, degree: int, n_ctrl: int) -> None:
        if not 1 <= degree < n_ctrl:
            raise ValueError(f"need 1 <= degree < n_ctrl, got degree {degree}, n_ctrl {n_ctrl}")
        self.duration = float(duration)
        self.degree = int(degree)
        self.n_ctrl = int(n_ctrl)
        interior = np.linspace(0.0, self.duration, n_ctrl - degree + 1)
        self.knots = np.concatenate([np.zeros(degree), interior, np.full(degree, self.duration)])

    @property
    def breakpoints(self) -> NDArray:
        """Distinct knots [s] (n_ctrl - degree + 1,): the torque is a polynomial between them."""
        return np.unique(self.knots)

    def design_matrix(self, times: NDArray) -> NDArray:
        """B (..., n_ctrl) with tau(times) = B @ P; times [s] of any shape inside [0, t_f]."""
        times = np.asarray(times, dtype=float)
        flat = np.clip(times.ravel(), 0.0, self.duration)
        dense = BSpline.design_matrix(flat, self.knots, self.degree).toarray()
        return dense.reshape(*times.shape, self.n_ctrl)

    def spline(self, control_points: NDArray) -> BSpline:
        """The torque curve tau(t) [N m] of control points (n_ctrl, n_joints)."""
        return BSpline(self.knots, np.asarray(control_points, dtype=float), self.degree)

    def fit(self, times: NDArray, torques: NDArray) -> NDArray:
        """Least-squares control points (n_ctrl, n_joints) of torques (n_times, n_joints)."""
        design = self.design_matrix(times)
        control_points, *_ = np.linalg.lstsq(design, torques, rcond=None)
        return control_points


def rest_to_rest_path(
    duration: float, q0: NDArray, qd0: NDArray, qf: NDArray, qdf: NDArray
) -> BPoly:
    """Smooth joint path q(t) [rad] with the given end positions and rates, zero end
    accelerations (a quintic per joint, scipy's BPoly.from_derivatives)."""
    q0, qd0, qf, qdf = (np.asarray(v, dtype=float) for v in (q0, qd0, qf, qdf))
    zero = np.zeros_like(q0)
    values = np.stack([np.stack([q0, qd0, zero]), np.stack([qf, qdf, zero])])
    return BPoly.from_derivatives([0.0, duration], values)
