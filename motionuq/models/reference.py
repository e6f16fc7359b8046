"""Reference ("true dynamics") integration with scipy's adaptive DOP853.

Independent of the fixed-step integrator the planner differentiates: used by Monte Carlo
checks, `motionuq certify` and the tests as the ground truth. The torques are evaluated at
every right-hand-side call — an open-loop torque spline by scipy's BSpline, or any
feedback law tau(t, x) (`reference_closed_loop`: a PD controller tracking a planned path,
saturated at the torque limits) — and the integration restarts at every knot so that no
adaptive step straddles a jump in the torque's derivatives.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import BSpline

from motionuq.errors import SimulationError
from motionuq.models.base import Systems

REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-12


def reference_trajectory(
    systems: Systems,
    torque: BSpline,
    x0: NDArray,
    grid: NDArray,
    rtol: float = REFERENCE_RTOL,
    atol: float = REFERENCE_ATOL,
) -> NDArray:
    """Relative states [q, qd] on the grid, shape (n_t, n_s, 2n), of every arm of the batch
    (any model: its `state_derivative`) under the open-loop torque spline.

    x0: (n_s, 2n) initial relative states. All samples are integrated together as one
    stacked system (the step size is set by the most demanding sample).
    """
    return reference_closed_loop(
        systems, lambda t, x: torque(t), torque.t, x0, grid, rtol=rtol, atol=atol
    )


def reference_closed_loop(
    systems: Systems,
    law: Callable[[float, NDArray], NDArray],
    breakpoints: NDArray,
    x0: NDArray,
    grid: NDArray,
    rtol: float = REFERENCE_RTOL,
    atol: float = REFERENCE_ATOL,
) -> NDArray:
    """Relative states [q, qd] (n_t, n_s, 2n) on the grid under the torque law
    tau = law(t, x) (x (n_s, 2n) -> tau broadcastable to (n_s, n) [N m]); the integration
    restarts at every breakpoint [s] (the knots of the law's splines)."""
    grid = np.asarray(grid, dtype=float)
    n_s, n_x = x0.shape
    breaks = np.unique(np.concatenate([[grid[0]], np.asarray(breakpoints, float), [grid[-1]]]))
    breaks = breaks[(breaks >= grid[0]) & (breaks <= grid[-1])]

    def rhs(t: float, y: NDArray) -> NDArray:
        x = y.reshape(n_s, n_x)
        return systems.state_derivative(x, law(t, x)).ravel()

    out = np.empty((len(grid), n_s, n_x))
    y = np.asarray(x0, dtype=float).ravel()
    for left, right in itertools.pairwise(breaks):
        inside = (grid >= left) & (grid <= right)
        solution = solve_ivp(
            rhs, (left, right), y, method="DOP853", rtol=rtol, atol=atol, dense_output=True
        )
        if solution.status != 0 or not np.all(np.isfinite(solution.y[:, -1])):
            raise SimulationError(
                f"reference integration failed: {solution.message}", time=float(solution.t[-1])
            )
        if np.any(inside):
            out[inside] = solution.sol(grid[inside]).T.reshape(-1, n_s, n_x)
        y = solution.y[:, -1]
    return out
