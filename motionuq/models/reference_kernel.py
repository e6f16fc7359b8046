"""Compiled adaptive DOP853 of a batch of systems: the reference ("true dynamics")
integrator of certify and Monte Carlo, one call per chunk of systems.

Every system is integrated on its own, with its own step sequence, error estimate and
step control: Hairer's DOP853 (the 8(5,3) embedded pair and its 7th-order dense output,
coefficients as scipy ships them in `scipy.integrate._ivp.dop853_coefficients`), the
step-size rule and the starting step of Hairer, Norsett & Wanner, Solving ODEs I, II.4
and II.10, as scipy's `solve_ivp(method="DOP853")` applies them (safety 0.9, factors in
[0.2, 10], error exponent -1/8, the mixed 5th/3rd-order error norm). The integration
restarts at every breakpoint of the input (the knots of its splines), so that no step
straddles a jump in its derivatives, and the dense output fills the grid times of each
accepted step.

It is not the planner's fixed-step integration (no tangents, no fixed steps), and the
dynamics it calls are each model's own reference right-hand side, held to scipy's
`solve_ivp` on the model's `state_derivative` in tests/test_reference_batch.py.

The input is a tracking law on relative states x = [q, qd] (n_x = 2n):
tau(t, x) = clip(tau_ff(t) + kp (q_ref(t) - q) + kd (qd_ref(t) - qd), low, high), its
reference r(t) = [q_ref, qd_ref, tau_ff] (3n,) a Chebyshev series on every interval
between breakpoints (coefficients (n_int, k, 3n); open loop: kp = kd = 0, q_ref = qd_ref
= 0, low = -inf, high = inf, so tau = tau_ff exactly).

The model: `integrate_reference` takes the model's arrays record (a NamedTuple of arrays,
one row per system where the systems differ, and its work arrays), takes each system's
record from it once (`system_of(model, s)`: the rows as views), and `_rhs` calls
`dynamics(system, x, scratch, out, row)`: two stubs each model overloads for its own record
types (`numba.extending.overload`, resolved when the kernel is compiled for that type):
`motionuq.models.planar.reference_dynamics` (`PlanarArrays`: the arm's equations in
absolute angles) and `motionuq.models.urdf.reference_dynamics` (`UrdfArrays`:
Featherstone's articulated-body algorithm). numba's cache does not see edits to those
modules (it keys on this file): after changing one, clear `__pycache__` (a fresh install
compiles anew).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray
from scipy.integrate._ivp import dop853_coefficients as _dop853

from motionuq.errors import SimulationError
from motionuq.models.reference import TabulatedLaw

N_STAGES = int(_dop853.N_STAGES)  # 12 stages of the step; row 12 is f(t + h, y_new)
A = np.ascontiguousarray(_dop853.A, dtype=float)  # (16, 16): the stages; row 12 the weights B
C = np.ascontiguousarray(_dop853.C, dtype=float)  # (16,)
E3 = np.ascontiguousarray(_dop853.E3, dtype=float)  # (13,)
E5 = np.ascontiguousarray(_dop853.E5, dtype=float)  # (13,)
D = np.ascontiguousarray(_dop853.D, dtype=float)  # (4, 16): dense-output weights
# The nonzero entries of every row of A, so that no zero coefficient is multiplied (the
# sums keep their order: the same bits). A_COLUMNS[st, :A_COUNT[st]] index row st.
A_COUNT = np.array([np.count_nonzero(A[st, :st]) for st in range(A.shape[0])], dtype=np.int64)
A_COLUMNS = np.zeros(A.shape, dtype=np.int64)
for _st in range(A.shape[0]):
    A_COLUMNS[_st, : A_COUNT[_st]] = np.flatnonzero(A[_st, :_st])
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0  # -1 / (error estimator order 7 + 1)

FAILED_STEP = 1  # status of a system whose step fell below 10 ulp of t (or not finite)


def system_of(model, s):  # pragma: no cover - a compile-time stub
    """The record of system s of the model's arrays record: its rows (views, made once a
    system, not once a right-hand side) and the work arrays; overloaded by every model
    (module docstring). Compiled code only."""
    raise NotImplementedError("system_of is compiled by numba for a model's arrays record")


def dynamics(system, x, scratch, out, row):  # pragma: no cover - a compile-time stub
    """out[row, n:] (n,) <- the accelerations qdd of the system (`system_of`) at relative
    state x (n_x,) under the saturated torques scratch[TORQUE, :n] [N m], and out[row, :n]
    <- the rates qd: overloaded by every model for its system record type
    (`numba.extending.overload`; module docstring). Compiled code only."""
    raise NotImplementedError("dynamics is compiled by numba for a model's system record")


TORQUE = 5
"""The row of `_rhs`'s scratch (6, max(k, 3n)) that holds the saturated torques [N m] when
`dynamics` is called; rows 0 and 1 hold the Chebyshev polynomials and the reference, rows
2-5 are the dynamics' own (which may overwrite TORQUE)."""


@njit(cache=True, fastmath=False, inline="always")
def _rhs(t, x, left, right, coefficients, kp, kd, low, high, system, out, row, scratch):
    """out[row] (n_x,) <- dx/dt of relative state x (n_x,) of the system (`system_of`) at time t
    in [left, right] of the interval whose Chebyshev coefficients are coefficients (k, 3n):
    the law's saturated torque (module docstring), then the model's `dynamics`; scratch
    (6, max(k, 3n)) is a work array."""
    n = x.shape[0] // 2
    k = coefficients.shape[0]
    # Rows of scratch (indexed, not sliced: a view a call costs more than the arithmetic).
    cheb, reference = 0, 1
    u = (2.0 * t - left - right) / (right - left)
    u = min(1.0, max(-1.0, u))
    scratch[cheb, 0] = 1.0
    if k > 1:
        scratch[cheb, 1] = u
    for p in range(2, k):
        scratch[cheb, p] = 2.0 * u * scratch[cheb, p - 1] - scratch[cheb, p - 2]
    # Every component's sum in the order p = 0, 1, ..., k - 1 (the same bits), the
    # components innermost: 3n independent sums a term, not one dependent chain each.
    for m in range(3 * n):
        scratch[reference, m] = 0.0
    for p in range(k):
        weight = scratch[cheb, p]
        for m in range(3 * n):
            scratch[reference, m] += weight * coefficients[p, m]
    for i in range(n):
        tau = scratch[reference, 2 * n + i] + kp[i] * (scratch[reference, i] - x[i]) + kd[i] * (
            scratch[reference, n + i] - x[n + i])  # fmt: skip
        scratch[TORQUE, i] = min(high[i], max(low[i], tau))
    dynamics(system, x, scratch, out, row)


@njit(cache=True, fastmath=False)
def _stages(
    first, last, t, h, x, stages, trial, left, right, coefficients, kp, kd, low, high, system,
    scratch,
):  # fmt: skip
    """stages[st] <- f(t + C[st] h, x + h sum_(p < st) A[st, p] stages[p]) for st in
    [first, last): the only call site of `_rhs` (inlined once, so the compile stays small
    and no call overhead is paid per stage); trial (n_x,) is left holding the last stage's
    state (y_new after stage N_STAGES). first = 0, last = 1 gives stages[0] = f(t, x)."""
    n_x = x.shape[0]
    for st in range(first, last):
        for i in range(n_x):
            total = 0.0
            for c in range(A_COUNT[st]):  # row N_STAGES of A is B: the state y_new
                p = A_COLUMNS[st, c]
                total += A[st, p] * stages[p, i]
            trial[i] = x[i] + h * total
        _rhs(t + C[st] * h, trial, left, right, coefficients, kp, kd, low, high, system,
             stages, st, scratch)  # fmt: skip


@njit(cache=True, fastmath=False)
def _rms(v, scale_rtol, y, atol):
    """RMS of v / (atol + |y| rtol) over the components."""
    total = 0.0
    for i in range(v.shape[0]):
        total += (v[i] / (atol + abs(y[i]) * scale_rtol)) ** 2
    return math.sqrt(total / v.shape[0])


@njit(cache=True, fastmath=False)
def integrate_reference(model, x0, breaks, coefficients, kp, kd, low, high, grid, rtol, atol):
    """Relative states (n_s, n_t, n_x), system-major (each system writes its own contiguous
    block: time-major, a system's every store missed the cache), on grid (n_t,) [s] (inside
    [breaks[0], breaks[-1]]) of the n_s systems of the model's arrays record (`dynamics`)
    from x0 (n_s, n_x), under the law (module docstring: breaks (n_int + 1,), coefficients
    (n_int, k, 3n), kp, kd, low, high (n,)); returns (states, status (n_s,) 0 or
    FAILED_STEP, time (n_s,) [s] of the failure, accepted steps (n_s,)). A failed system's
    states after its failure are NaN."""
    n_s, n_x = x0.shape
    n = n_x // 2
    n_t = grid.shape[0]
    k = coefficients.shape[1]
    out = np.full((n_s, n_t, n_x), np.nan)  # system-major: each system writes its own block
    status = np.zeros(n_s, dtype=np.int64)
    fail_time = np.zeros(n_s)
    n_steps = np.zeros(n_s, dtype=np.int64)
    scratch = np.empty((6, max(k, 3 * n)))
    stages = np.empty((A.shape[0], n_x))
    x = np.empty(n_x)
    y_new = np.empty(n_x)
    trial = np.empty(n_x)
    f0 = np.empty(n_x)
    f1 = np.empty(n_x)
    probe = np.empty((1, n_x))
    interpolant = np.empty((7, n_x))
    for s in range(n_s):
        system = system_of(model, s)
        for i in range(n_x):
            x[i] = x0[s, i]
        g = 0
        failed = False
        for j in range(breaks.shape[0] - 1):
            left, right = breaks[j], breaks[j + 1]
            if g >= n_t:
                break  # every grid time filled
            if not right > left:
                continue
            coef = coefficients[j]
            _stages(0, 1, left, 0.0, x, stages, trial, left, right, coef, kp, kd, low, high,
                    system, scratch)  # fmt: skip
            for i in range(n_x):
                f0[i] = stages[0, i]
            # The starting step (Hairer, Norsett & Wanner II.4), as scipy selects it.
            length = right - left
            d0 = _rms(x, rtol, x, atol)
            d1 = _rms(f0, rtol, x, atol)
            h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
            h0 = min(h0, length)
            for i in range(n_x):
                y_new[i] = x[i] + h0 * f0[i]
            _stages(0, 1, left + h0, 0.0, y_new, probe, trial, left, right, coef, kp, kd, low,
                    high, system, scratch)  # fmt: skip
            for i in range(n_x):
                f1[i] = probe[0, i]
            for i in range(n_x):
                f1[i] -= f0[i]
            d2 = _rms(f1, rtol, x, atol) / h0
            if d1 <= 1e-15 and d2 <= 1e-15:
                h1 = max(1e-6, h0 * 1e-3)
            else:
                h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
            h_abs = min(100.0 * h0, h1, length)
            t = left
            while t < right:
                min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
                h_abs = max(h_abs, min_step)
                rejected = False
                while True:
                    if not h_abs >= min_step:
                        failed = True
                        break
                    t_new = min(t + h_abs, right)
                    h = t_new - t
                    h_abs = h
                    for i in range(n_x):
                        stages[0, i] = f0[i]
                    _stages(1, N_STAGES + 1, t, h, x, stages, trial, left, right, coef, kp, kd,
                            low, high, system, scratch)  # fmt: skip
                    for i in range(n_x):
                        y_new[i] = trial[i]
                    err5 = 0.0
                    err3 = 0.0
                    for i in range(n_x):
                        scale = atol + max(abs(x[i]), abs(y_new[i])) * rtol
                        e5 = 0.0
                        e3 = 0.0
                        for p in range(N_STAGES + 1):
                            e5 += E5[p] * stages[p, i]
                            e3 += E3[p] * stages[p, i]
                        err5 += (e5 / scale) ** 2
                        err3 += (e3 / scale) ** 2
                    if err5 == 0.0 and err3 == 0.0:
                        error = 0.0
                    else:
                        error = h * err5 / math.sqrt((err5 + 0.01 * err3) * n_x)
                    if error < 1.0:
                        factor = MAX_FACTOR
                        if error > 0.0:
                            factor = min(MAX_FACTOR, SAFETY * error**ERROR_EXPONENT)
                        if rejected:
                            factor = min(1.0, factor)
                        h_abs *= factor
                        break
                    shrink = SAFETY * error**ERROR_EXPONENT
                    h_abs *= shrink if shrink > MIN_FACTOR else MIN_FACTOR  # NaN: MIN_FACTOR
                    rejected = True
                if failed:
                    break
                n_steps[s] += 1
                if g < n_t and grid[g] <= t_new:
                    # Dense output: three more stages, then the 7th-degree interpolant.
                    _stages(N_STAGES + 1, A.shape[0], t, h, x, stages, trial, left, right,
                            coef, kp, kd, low, high, system, scratch)  # fmt: skip
                    for i in range(n_x):
                        delta = y_new[i] - x[i]
                        interpolant[0, i] = delta
                        interpolant[1, i] = h * stages[0, i] - delta
                        interpolant[2, i] = 2.0 * delta - h * (stages[N_STAGES, i] + stages[0, i])
                        for r in range(D.shape[0]):
                            total = 0.0
                            for p in range(A.shape[0]):
                                total += D[r, p] * stages[p, i]
                            interpolant[3 + r, i] = h * total
                    while g < n_t and grid[g] <= t_new:
                        theta = (grid[g] - t) / h
                        for i in range(n_x):
                            value = 0.0
                            for r in range(6, -1, -1):
                                value += interpolant[r, i]
                                value *= theta if (6 - r) % 2 == 0 else 1.0 - theta
                            out[s, g, i] = x[i] + value
                        g += 1
                for i in range(n_x):
                    x[i] = y_new[i]
                    f0[i] = stages[N_STAGES, i]
                t = t_new
            if failed:
                status[s] = FAILED_STEP
                fail_time[s] = t
                break
        if not failed:
            for i in range(n_x):
                if not math.isfinite(x[i]):
                    status[s] = FAILED_STEP
                    fail_time[s] = breaks[-1]
    return out, status, fail_time, n_steps


def integrate(
    model, x0: NDArray, law: TabulatedLaw, grid: NDArray, rtol: float, atol: float
) -> tuple[NDArray, NDArray]:
    """`integrate_reference` of the systems of a model's arrays record from x0 (n_s, n_x)
    under the law on grid (n_t,) [s]: the states (n_t, n_s, n_x) and every system's
    accepted steps (n_s,). Raises SimulationError at the first system whose step failed."""
    by_system, status, time, steps = integrate_reference(
        model,
        np.ascontiguousarray(x0, dtype=float),
        *(np.ascontiguousarray(v, dtype=float) for v in (
            law.breaks, law.coefficients, law.kp, law.kd, law.low, law.high, grid)),
        float(rtol), float(atol),
    )  # fmt: skip
    failed = np.flatnonzero(status)
    if failed.size:
        raise SimulationError(
            "reference integration failed: the step fell below 10 ulp of t",
            sample=int(failed[0]), time=float(time[failed[0]]),
        )
    return np.moveaxis(by_system, 0, 1), steps  # (n_t, n_s, n_x): a view, no copy
