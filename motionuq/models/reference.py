"""Reference ("true dynamics") integration with scipy's adaptive DOP853, or with a model's
compiled per-system DOP853 (`compiled_reference`).

Independent of the fixed-step integrator the planner differentiates: used by Monte Carlo
checks, `motionuq certify` and the tests as the ground truth. The torques are evaluated at
every right-hand-side call — an open-loop torque spline by scipy's BSpline, or any
feedback law tau(t, x) (`reference_closed_loop`: a PD controller tracking a planned path,
saturated at the torque limits) — and the integration restarts at every knot so that no
adaptive step straddles a jump in the torque's derivatives.

`compiled_reference` integrates a chunk of systems in one compiled call when the model
has one (`reference_states`: `motionuq.models.reference_kernel` on the planar arm's or a
URDF robot's own compiled right-hand side), each system with its own adaptive steps,
under a `TabulatedLaw`; scipy's DOP853 here
stacks the systems of a chunk into one system (one step sequence for all), stepped as
`solve_ivp` steps it, its dense output built only on the steps that hold a grid time.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import DOP853
from scipy.interpolate import BSpline

from motionuq.errors import SimulationError
from motionuq.models.base import Systems

REFERENCE_RTOL = 1e-10
REFERENCE_ATOL = 1e-12


@dataclass(frozen=True, eq=False)
class TabulatedLaw:
    """tau(t, x) = clip(tau_ff(t) + kp (q_ref(t) - q) + kd (qd_ref(t) - qd), low, high) on
    relative states x = [q, qd], the reference r = [q_ref, qd_ref, tau_ff] (3n,) a
    Chebyshev series on each interval between breaks (n_int + 1,) [s]: coefficients
    (n_int, k, 3n) of T_0..T_(k-1) in u = (2 t - left - right) / (right - left); kp
    [N m/rad], kd [N m s/rad], low, high [N m] (n,). An open-loop torque: kp = kd = 0,
    q_ref = qd_ref = 0 and infinite limits. The integration restarts at every break."""

    breaks: NDArray
    coefficients: NDArray
    kp: NDArray
    kd: NDArray
    low: NDArray
    high: NDArray


def compiled_reference(
    systems: Systems,
    law: TabulatedLaw,
    grid: NDArray,
    rtol: float = REFERENCE_RTOL,
    atol: float = REFERENCE_ATOL,
) -> NDArray | None:
    """Relative states [q, qd] (n_t, n_s, 2n) on the grid [s] of every system of the batch
    from its x0 at grid[0] under the law, by the model's compiled reference integrator
    (`reference_states(law, grid, rtol, atol)`); None when the model has none or the grid
    does not start at the law's first break and end inside its last."""
    integrate = getattr(systems, "reference_states", None)
    grid = np.asarray(grid, dtype=float)
    # exact: the grid and the breaks start at the same time (0) by construction
    if integrate is None or grid[0] != law.breaks[0] or grid[-1] > law.breaks[-1]:
        return None
    return integrate(law, grid, rtol, atol)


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
        inside = np.flatnonzero((grid >= left) & (grid <= right))
        values, y = _dop853_interval(rhs, float(left), float(right), y, grid[inside], rtol, atol)
        out[inside] = values.T.reshape(-1, n_s, n_x)
    return out


def _dop853_interval(
    rhs: Callable[[float, NDArray], NDArray],
    left: float,
    right: float,
    y0: NDArray,
    times: NDArray,
    rtol: float,
    atol: float,
) -> tuple[NDArray, NDArray]:
    """scipy's DOP853 from y0 (n_y,) at `left` to `right` [s]: the states (n_y, n_times) at
    the increasing times in [left, right] and the state at `right`. What `solve_ivp(...,
    dense_output=True)` and its `sol(times)` give, the same bits (the same solver, steps
    and interpolants; a time on a step's end is the step's own, as `OdeSolution` takes it),
    but the interpolant is built only for the steps that hold a time: its three extra
    right-hand sides a step are not paid where no time falls."""
    solver = DOP853(rhs, left, y0, right, rtol=rtol, atol=atol)
    values = np.empty((len(y0), len(times)))
    done = 0
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            raise SimulationError(f"reference integration failed: {message}",
                                  time=float(solver.t))  # fmt: skip
        upto = int(np.searchsorted(times, solver.t, side="right"))
        if upto > done:
            values[:, done:upto] = solver.dense_output()(times[done:upto])
            done = upto
    if not np.all(np.isfinite(solver.y)):
        raise SimulationError("reference integration failed: the state is not finite",
                              time=float(solver.t))  # fmt: skip
    return values, solver.y
