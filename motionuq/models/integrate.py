"""Fixed-step explicit Runge-Kutta integration of a batch of ODEs on a prescribed grid.

Why fixed steps: the planner differentiates the whole propagation with respect to the
torque control points (complex step). An adaptive integrator makes the computed
trajectory a non-smooth function of the controls (its step sequence changes), so its
derivatives are noisy; a fixed step sequence makes the discrete solution an analytic
function of the controls, and the complex step then gives its exact derivative.

The step sequence is the task grid merged with the torque spline's knots (the torque is
a polynomial between knots, so no step straddles a kink in its higher derivatives), each
interval split evenly so that no step exceeds `max_step`. The accuracy of the result is
checked against scipy's adaptive DOP853 in the tests and can be measured for any plan
with `motionuq.nlp.forward` (the "true dynamics" reference).

Butcher tableaus are scipy's own (RK45: Dormand-Prince 5(4), DOP853: order 8); "rk4"
is the classical fourth-order method.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import DOP853, RK45

from motionuq.errors import SimulationError


@dataclass(frozen=True)
class ButcherTableau:
    """Explicit Runge-Kutta coefficients: stage matrix a (s, s), weights b (s,), nodes c (s,)."""

    a: NDArray
    b: NDArray
    c: NDArray
    order: int

    @property
    def n_stages(self) -> int:
        return len(self.b)


def _from_scipy(method: type) -> ButcherTableau:
    s = method.n_stages
    a = np.zeros((s, s))
    a[:, : method.A.shape[1]] = method.A[:s, :]
    return ButcherTableau(
        a=a[:s, :s], b=np.array(method.B[:s]), c=np.array(method.C[:s]), order=method.order
    )


TABLEAUS: dict[str, ButcherTableau] = {
    "rk4": ButcherTableau(
        a=np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]], dtype=float),
        b=np.array([1, 2, 2, 1], dtype=float) / 6,
        c=np.array([0, 0.5, 0.5, 1], dtype=float),
        order=4,
    ),
    "rk45": _from_scipy(RK45),
    "dop853": _from_scipy(DOP853),
}


def stability_function(tableau: ButcherTableau, z: complex) -> complex:
    """R(z) = 1 + z b^T (I - z A)^-1 1: one step of the method on y' = lambda y, z = h lambda."""
    s = tableau.n_stages
    stages = np.linalg.solve(np.eye(s) - z * tableau.a, np.ones(s, dtype=complex))
    return complex(1.0 + z * (tableau.b @ stages))


def stability_polynomial(tableau: ButcherTableau) -> NDArray:
    """Coefficients (s + 1,), highest power first (`numpy.polyval`), of the explicit
    method's R(z) = 1 + sum_k z^k b^T A^(k-1) 1 (A strictly lower triangular, so the
    series of (I - z A)^-1 ends at A^(s-1)): `stability_function` as a polynomial."""
    terms = [1.0]
    power = np.ones(tableau.n_stages)
    for _ in range(tableau.n_stages):
        terms.append(float(tableau.b @ power))
        power = tableau.a @ power
    return np.array(terms[::-1])


def stable_step(tableau: ButcherTableau, rates: NDArray, safety: float = 0.8) -> float:
    """The largest step h [s] with |R(h lambda)| <= 1 for every rate lambda (complex, [1/s],
    Re <= 0: a linearised system's eigenvalues), times `safety`: scanned outward along each
    lambda's ray in steps of 1 % of |z| up to |z| = 10, then bisected (inf when no rate).
    All rays at once, on `stability_polynomial` (R has real coefficients, so a rate and
    its conjugate share their limit: one of each pair is scanned)."""
    rates = np.asarray(rates, dtype=complex).ravel()
    rates = rates[np.abs(rates) > 0.0]
    if not len(rates):
        return np.inf
    rates = np.unique(rates.real + 1j * np.abs(rates.imag))
    coefficients = stability_polynomial(tableau)
    sizes = np.abs(rates)
    directions = rates / sizes

    def unstable(x: NDArray) -> NDArray:  # x (m, k) along directions (m,): |R| > 1
        return np.abs(np.polyval(coefficients, x * directions[:, None])) > 1.0 + 1e-12

    scan = np.linspace(0.01, 10.0, 1000)
    beyond = unstable(np.broadcast_to(scan, (len(rates), len(scan))))
    found = beyond.any(axis=1)
    first = np.argmax(beyond, axis=1)
    high = np.where(found, scan[first], 10.0)
    low = np.where(found, high - 0.01, 10.0)
    for _ in range(30):
        middle = 0.5 * (low + high)
        bad = unstable(middle[:, None])[:, 0]
        high = np.where(bad, middle, high)
        low = np.where(bad, low, middle)
    return float(np.min(safety * low / sizes))


def step_nodes(
    grid: NDArray, breakpoints: NDArray, max_step: float | None
) -> tuple[NDArray, NDArray]:
    """Step boundaries [s] (n_steps+1,) and the index of each grid time among them (n_t,).

    The boundaries are the grid merged with the breakpoints inside it (points closer than
    1e-9 of the span to a grid time are dropped), each interval split evenly so that no
    step is longer than max_step (None: no further split).
    """
    grid = np.asarray(grid, dtype=float)
    span = grid[-1] - grid[0]
    inside = [
        t
        for t in np.asarray(breakpoints, dtype=float)
        if grid[0] < t < grid[-1] and np.min(np.abs(grid - t)) > 1e-9 * span
    ]
    merged = np.unique(np.concatenate([grid, inside]))
    nodes = [merged[:1]]
    for left, right in itertools.pairwise(merged):
        n_sub = 1 if max_step is None else max(1, int(np.ceil((right - left) / max_step - 1e-9)))
        nodes.append(np.linspace(left, right, n_sub + 1)[1:])
    all_nodes = np.concatenate(nodes)
    grid_index = np.searchsorted(all_nodes, grid)
    grid_index = np.clip(grid_index, 0, len(all_nodes) - 1)
    return all_nodes, grid_index


class FixedStepIntegrator:
    """Integrates x' = f(x, u(t)) on fixed steps, returning the states at the grid times.

    The input u (e.g. torques) is supplied at every stage time, precomputed by the caller,
    so the right-hand side never evaluates a spline.
    """

    def __init__(
        self,
        grid: NDArray,
        breakpoints: NDArray | None = None,
        method: str = "rk4",
        max_step: float | None = None,
    ) -> None:
        if method not in TABLEAUS:
            raise ValueError(f"unknown integration method {method!r}; valid: {sorted(TABLEAUS)}")
        self.tableau = TABLEAUS[method]
        self.method = method
        self.grid = np.asarray(grid, dtype=float)
        self.nodes, self.grid_index = step_nodes(
            self.grid, np.empty(0) if breakpoints is None else breakpoints, max_step
        )
        self.steps = np.diff(self.nodes)
        # stage_times (n_steps, n_stages): where the caller must supply the input.
        self.stage_times = self.nodes[:-1, None] + self.steps[:, None] * self.tableau.c[None, :]

    @property
    def n_steps(self) -> int:
        return len(self.steps)

    def integrate(
        self,
        rhs: Callable[[NDArray, NDArray], NDArray],
        x0: NDArray,
        inputs: NDArray,
    ) -> NDArray:
        """States at the grid times, shape (n_t, *x0.shape).

        rhs(x, u) -> dx/dt with x of x0's shape; inputs: (n_steps, n_stages, ...) the input
        at each stage time, broadcastable against x inside rhs. Raises SimulationError
        (with the time and the first bad sample along the second-to-last axis) when the
        state stops being finite or the dynamics cannot be evaluated.
        """
        tab = self.tableau
        x = np.array(x0, dtype=np.result_type(x0, inputs))
        shape = x.shape
        out = np.empty((len(self.grid), *shape), dtype=x.dtype)
        out[0] = x
        next_out = 1
        grid_index = self.grid_index
        # Stage slopes as rows of one 2-D buffer, so every stage increment is one small
        # matrix product (much cheaper than tensordot for these tiny arrays).
        slopes = np.empty((tab.n_stages, x.size), dtype=x.dtype)
        rows = [tab.a[s, :s] for s in range(tab.n_stages)]
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for step, h in enumerate(self.steps):
                u = inputs[step]
                flat = x.reshape(-1)
                for s in range(tab.n_stages):
                    if s == 0:
                        stage_x = x
                    else:
                        stage_x = (flat + h * (rows[s] @ slopes[:s])).reshape(shape)
                    try:
                        slopes[s] = rhs(stage_x, u[s]).reshape(-1)
                    except np.linalg.LinAlgError as err:
                        raise SimulationError(
                            f"the dynamics could not be evaluated ({err})",
                            time=float(self.stage_times[step, s]),
                        ) from None
                x = (flat + h * (tab.b @ slopes)).reshape(shape)
                while next_out < len(grid_index) and grid_index[next_out] == step + 1:
                    out[next_out] = x
                    next_out += 1
        if not np.all(np.isfinite(out[-1])):
            self.raise_non_finite(out)
        return out

    def raise_non_finite(self, out: NDArray) -> None:
        """Raise SimulationError at the first grid time and sample where out (n_t, n_s, k),
        the states (and their tangents) on the grid, is not finite."""
        bad_time = np.flatnonzero(~np.all(np.isfinite(out.reshape(len(out), -1)), axis=1))[0]
        frame = out[bad_time]
        sample = None
        if frame.ndim >= 2:
            per_sample = ~np.all(np.isfinite(frame), axis=-1)
            sample = int(np.flatnonzero(per_sample.reshape(-1, per_sample.shape[-1]).any(0))[0])
        raise SimulationError(
            "the state became non-finite: the motion is too fast for the integration step "
            "(reduce numerics.max_step or the torque limits)",
            sample=sample,
            time=float(self.grid[bad_time]),
        )
