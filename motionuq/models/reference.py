"""Reference ("true dynamics") integration with scipy's adaptive DOP853.

Independent of the fixed-step integrator the planner differentiates: used by Monte Carlo
checks, `motionuq certify` and the tests as the ground truth. The torque spline is
evaluated by scipy's BSpline at every right-hand-side call, and the integration restarts
at every knot so that no adaptive step straddles a jump in the torque's derivatives.
"""

from __future__ import annotations

import itertools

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
    (any model: its `state_derivative`).

    x0: (n_s, 2n) initial relative states. All samples are integrated together as one
    stacked system (the step size is set by the most demanding sample).
    """
    grid = np.asarray(grid, dtype=float)
    n_s, n_x = x0.shape
    breaks = np.unique(np.concatenate([[grid[0]], torque.t, [grid[-1]]]))
    breaks = breaks[(breaks >= grid[0]) & (breaks <= grid[-1])]

    def rhs(t: float, y: NDArray) -> NDArray:
        return systems.state_derivative(y.reshape(n_s, n_x), torque(t)).ravel()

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
