"""Compiled (numba) fixed-step Runge-Kutta integration of the arm and its sensitivities.

The same equations as `PlanarArm.absolute_state_derivative` and
`PlanarArm.absolute_state_derivative_with_tangents` (see `motionuq.models.planar.dynamics` for the
derivation), written as loops over samples, stages and joints so that no numpy call
overhead is paid per right-hand side: the numpy versions stay the readable reference and
the tests hold the two to rounding error of each other. The mass matrix H = D o cos(dphi)
is symmetric positive definite; it is factored by Cholesky once per stage and reused for
the accelerations and all their tangents.

The right-hand side and the solves are inlined into the stage loop (numba
`inline="always"`): the call with its thirteen array arguments, once per stage, was a third
of the kernel's time. `integrate_arm` integrates a batch either one sample after another
(`_integrate_one_by_one`, the samples innermost in the stage loop) or, from a few samples
on (SIDE_BY_SIDE_*), side by side (`_integrate_side_by_side`): the values held samples
last, every operation on them a loop over the samples, innermost (`_value_slopes`): one sample's
right-hand side is a chain of dependent libm calls, square roots and divisions whose
latency, sample after sample, was three quarters of the value's time; side by side the
samples fill the vector registers and the pipelines. The tangents stay per sample with the
directions innermost (`_tangent_slopes`: contiguous, vectorised; samples innermost there
measured slower). One propagation of the paper problem (18 samples, 208 DOP853 steps),
the captured kernel inputs, best of 30, alternating: value 10.7 -> 2.8 ms, value and 24
tangents 19.2 -> 16.6 ms; the states bit for bit the same (each sample's arithmetic is
`_derivative`'s, in its order, with libm's cos and sin; numba with Intel's SVML, not in the
locked environment, would vectorise them with its own last bits).

Layout of the arguments and results: y[s, i, c] is the absolute state i (phi then phidot)
of sample s, column c = 0 its value and c >= 1 its derivative along direction c - 1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SIDE_BY_SIDE_VALUES = 2
SIDE_BY_SIDE_TANGENTS = 6
"""The fewest samples `integrate_arm` integrates side by side, values only and with
tangents: below, one by one is faster (the side-by-side loops' fixed cost a stage). The
paper problem's inputs cut to n_s samples, best of 20 [ms], one by one / side by side:
values n_s = 1: 0.63 / 0.84, 2: 1.21 / 0.97, 18: 10.4 / 2.6; 24 tangents n_s = 1: 1.02 /
1.53, 4: 4.32 / 4.44, 6: 6.44 / 6.07, 18: 19.6 / 17.3. Both give the same bits."""


@njit(cache=True, fastmath=False, inline="always")
def _derivative(
    n, n_col, d_mat, gravity, damping, has_damping, stiffness, has_stiffness, y, force, out,
    chol, trig, work,
):  # fmt: skip
    """out[i, c] = d/dt y[i, c] for one sample (value column 0 and tangent columns).

    trig (2, n, n) and chol (n, n), work (n, n_col) are scratch arrays.
    """
    cos_d = trig[0]
    sin_d = trig[1]
    # Value: H = D cos(delta), rhs = Q - (D sin(delta)) phid^2 - g G cos(phi) - C phid.
    # cos is even and sin odd: one evaluation of each per pair k < m, the diagonal exact.
    for k in range(n):
        cos_d[k, k] = d_mat[k, k]
        sin_d[k, k] = 0.0
        for m in range(k + 1, n):
            delta = y[k, 0] - y[m, 0]
            cos_delta = math.cos(delta)
            sin_delta = math.sin(delta)
            cos_d[k, m] = d_mat[k, m] * cos_delta
            sin_d[k, m] = d_mat[k, m] * sin_delta
            cos_d[m, k] = d_mat[m, k] * cos_delta
            sin_d[m, k] = d_mat[m, k] * -sin_delta
    for k in range(n):
        acc = force[k, 0] - gravity[k] * math.cos(y[k, 0])
        for m in range(n):
            acc -= sin_d[k, m] * y[n + m, 0] * y[n + m, 0]
            if has_damping:
                acc -= damping[k, m] * y[n + m, 0]
            if has_stiffness:
                acc -= stiffness[k, m] * y[m, 0]
            chol[k, m] = cos_d[k, m]
        work[k, 0] = acc
    _cholesky_factor(n, chol)  # H = L L^T
    _cholesky_solve(n, chol, work, 0)
    # Tangents: d_rhs - dH phidd (dH_km = -D_km sin(delta_km) d_delta_km), same factor.
    # The direction index c runs innermost over contiguous memory, so the loop vectorises;
    # the (k, m) coefficients are scalars hoisted out of it (docs/scaling.md, finding 2).
    if n_col > 1:
        for k in range(n):
            gravity_sin = gravity[k] * math.sin(y[k, 0])
            for c in range(1, n_col):
                work[k, c] = force[k, c] + gravity_sin * y[k, c]
            for m in range(n):
                phid_m = y[n + m, 0]
                along_delta = sin_d[k, m] * work[m, 0] - cos_d[k, m] * phid_m * phid_m
                along_rate = -2.0 * sin_d[k, m] * phid_m
                if has_damping:
                    along_rate -= damping[k, m]
                for c in range(1, n_col):
                    work[k, c] += along_delta * (y[k, c] - y[m, c]) + along_rate * y[n + m, c]
                if has_stiffness:
                    stiff = stiffness[k, m]
                    for c in range(1, n_col):
                        work[k, c] -= stiff * y[m, c]
        _cholesky_solve_tangents(n, n_col, chol, work)
    for k in range(n):
        for c in range(n_col):
            out[k, c] = y[n + k, c]
            out[n + k, c] = work[k, c]


@njit(cache=True, fastmath=False, inline="always")
def _cholesky_factor(n, chol):
    """chol (n, n) <- its Cholesky factor L (lower triangle, in place) of the symmetric
    positive definite matrix it holds (its lower triangle read)."""
    for j in range(n):
        total = chol[j, j]
        for p in range(j):
            total -= chol[j, p] * chol[j, p]
        chol[j, j] = math.sqrt(total)
        for i in range(j + 1, n):
            total = chol[i, j]
            for p in range(j):
                total -= chol[i, p] * chol[j, p]
            chol[i, j] = total / chol[j, j]


@njit(cache=True, fastmath=False, inline="always")
def _cholesky_solve_tangents(n, n_col, chol, work):
    """work[:, 1:] <- H^-1 work[:, 1:]: every tangent column at once, c innermost."""
    for i in range(n):
        for p in range(i):
            factor = chol[i, p]
            for c in range(1, n_col):
                work[i, c] -= factor * work[p, c]
        diagonal = chol[i, i]
        for c in range(1, n_col):
            work[i, c] /= diagonal
    for i in range(n - 1, -1, -1):
        for p in range(i + 1, n):
            factor = chol[p, i]
            for c in range(1, n_col):
                work[i, c] -= factor * work[p, c]
        diagonal = chol[i, i]
        for c in range(1, n_col):
            work[i, c] /= diagonal


@njit(cache=True, fastmath=False, inline="always")
def _cholesky_solve(n, chol, work, c):
    """work[:, c] <- H^-1 work[:, c] with H = L L^T (L in the lower triangle of chol)."""
    for i in range(n):
        total = work[i, c]
        for p in range(i):
            total -= chol[i, p] * work[p, c]
        work[i, c] = total / chol[i, i]
    for i in range(n - 1, -1, -1):
        total = work[i, c]
        for p in range(i + 1, n):
            total -= chol[p, i] * work[p, c]
        work[i, c] = total / chol[i, i]


@njit(cache=True, fastmath=False, inline="always")
def _value_slopes(n, n_s, d, g, c_mat, has_damping, k_mat, has_stiffness, y, force, out, cos_d,
                  sin_d, chol, acc, total):  # fmt: skip
    """out (2n, n_s) <- d/dt y (2n, n_s), the values of every sample: `_derivative`'s value
    equations in its order of operations, each operation a loop over the samples
    (innermost). force (n,) is every sample's; d, c_mat, k_mat (n, n, n_s) and g (n, n_s)
    the arms. Left for the tangents: cos_d, sin_d (D o cos(delta), D o sin(delta)), chol
    (the Cholesky factor of H) (n, n, n_s) and acc (n, n_s) the accelerations phidd; total
    (n_s,) scratch."""
    for k in range(n):
        for s in range(n_s):
            cos_d[k, k, s] = d[k, k, s]
            sin_d[k, k, s] = 0.0
        for m in range(k + 1, n):
            for s in range(n_s):
                delta = y[k, s] - y[m, s]
                cos_delta = math.cos(delta)
                sin_delta = math.sin(delta)
                cos_d[k, m, s] = d[k, m, s] * cos_delta
                sin_d[k, m, s] = d[k, m, s] * sin_delta
                cos_d[m, k, s] = d[m, k, s] * cos_delta
                sin_d[m, k, s] = d[m, k, s] * -sin_delta
    for k in range(n):
        force_k = force[k]
        for s in range(n_s):
            total[s] = force_k - g[k, s] * math.cos(y[k, s])
        for m in range(n):
            for s in range(n_s):
                total[s] -= sin_d[k, m, s] * y[n + m, s] * y[n + m, s]
            if has_damping:
                for s in range(n_s):
                    total[s] -= c_mat[k, m, s] * y[n + m, s]
            if has_stiffness:
                for s in range(n_s):
                    total[s] -= k_mat[k, m, s] * y[m, s]
            for s in range(n_s):
                chol[k, m, s] = cos_d[k, m, s]
        for s in range(n_s):
            acc[k, s] = total[s]
    for j in range(n):  # H = L L^T, L in the lower triangle (`_cholesky_factor`)
        for s in range(n_s):
            total[s] = chol[j, j, s]
        for p in range(j):
            for s in range(n_s):
                total[s] -= chol[j, p, s] * chol[j, p, s]
        for s in range(n_s):
            chol[j, j, s] = math.sqrt(total[s])
        for i in range(j + 1, n):
            for s in range(n_s):
                total[s] = chol[i, j, s]
            for p in range(j):
                for s in range(n_s):
                    total[s] -= chol[i, p, s] * chol[j, p, s]
            for s in range(n_s):
                chol[i, j, s] = total[s] / chol[j, j, s]
    for i in range(n):  # phidd = H^-1 rhs (`_cholesky_solve`)
        for s in range(n_s):
            total[s] = acc[i, s]
        for p in range(i):
            for s in range(n_s):
                total[s] -= chol[i, p, s] * acc[p, s]
        for s in range(n_s):
            acc[i, s] = total[s] / chol[i, i, s]
    for i in range(n - 1, -1, -1):
        for s in range(n_s):
            total[s] = acc[i, s]
        for p in range(i + 1, n):
            for s in range(n_s):
                total[s] -= chol[p, i, s] * acc[p, s]
        for s in range(n_s):
            acc[i, s] = total[s] / chol[i, i, s]
    for k in range(n):
        for s in range(n_s):
            out[k, s] = y[n + k, s]
            out[n + k, s] = acc[k, s]


@njit(cache=True, fastmath=False, inline="always")
def _tangent_slopes(n, n_t, s, g, c_mat, has_damping, k_mat, has_stiffness, y, tangents, force,
                    out, cos_d, sin_d, chol, acc, work):  # fmt: skip
    """out (2n, n_t) <- the tangents of d/dt y of sample s: d_rhs - dH phidd solved with
    the value's Cholesky factor, `_derivative`'s tangent equations in its order, the
    directions innermost (contiguous: the loops vectorise). tangents (2n, n_t) the stage
    state's; force (n, 1 + n_t) the forces (column 0 the value's); y (2n, n_s) and cos_d,
    sin_d, chol, acc the value's (`_value_slopes`); work (n, n_t) scratch."""
    for k in range(n):
        gravity_sin = g[k, s] * math.sin(y[k, s])
        for c in range(n_t):
            work[k, c] = force[k, 1 + c] + gravity_sin * tangents[k, c]
        for m in range(n):
            phid_m = y[n + m, s]
            along_delta = sin_d[k, m, s] * acc[m, s] - cos_d[k, m, s] * phid_m * phid_m
            along_rate = -2.0 * sin_d[k, m, s] * phid_m
            if has_damping:
                along_rate -= c_mat[k, m, s]
            for c in range(n_t):
                work[k, c] += (along_delta * (tangents[k, c] - tangents[m, c])
                               + along_rate * tangents[n + m, c])  # fmt: skip
            if has_stiffness:
                stiff = k_mat[k, m, s]
                for c in range(n_t):
                    work[k, c] -= stiff * tangents[m, c]
    for i in range(n):  # every direction at once (`_cholesky_solve_tangents`)
        for p in range(i):
            factor = chol[i, p, s]
            for c in range(n_t):
                work[i, c] -= factor * work[p, c]
        diagonal = chol[i, i, s]
        for c in range(n_t):
            work[i, c] /= diagonal
    for i in range(n - 1, -1, -1):
        for p in range(i + 1, n):
            factor = chol[p, i, s]
            for c in range(n_t):
                work[i, c] -= factor * work[p, c]
        diagonal = chol[i, i, s]
        for c in range(n_t):
            work[i, c] /= diagonal
    for k in range(n):
        for c in range(n_t):
            out[k, c] = tangents[n + k, c]
            out[n + k, c] = work[k, c]


@njit(cache=True, fastmath=False, inline="always")
def _n_outputs(record):
    """The number of output slots record (n_steps + 1,) asks for: its largest slot + 1."""
    n_out = 0
    for r in record:
        if r + 1 > n_out:
            n_out = r + 1
    return n_out


@njit(cache=True, fastmath=False)
def _integrate_one_by_one(
    d_mat, gravity, damping, has_damping, stiffness, has_stiffness, y0, forces, a, b, steps,
    record,
):  # fmt: skip
    """Fixed-step explicit RK of every sample, one right-hand side (`_derivative`) after
    another; returns states at the recorded steps.

    d_mat (n_s, n, n); gravity (n_s, n) the moments g G; damping (n_s, n, n) absolute-rate
    damping matrices; stiffness (n_s, n, n) absolute-angle stiffness (joint PD feedback:
    Q -= stiffness phi); y0 (n_s, 2n, n_col); forces (n_steps, n_stages, n, n_col) the
    generalised force and its tangents at every stage; a (n_stages, n_stages), b
    (n_stages,) the tableau; steps (n_steps,) [s]; record (n_steps + 1,) output slot of
    the state after each step (-1: not an output; slot 0 is the initial state).
    Returns (n_out, n_s, 2n, n_col); non-finite values propagate (checked by the caller).
    """
    n_s, n_x, n_col = y0.shape
    n = n_x // 2
    n_steps, n_stages = forces.shape[0], forces.shape[1]
    out = np.empty((_n_outputs(record), n_s, n_x, n_col))
    # Samples innermost in the stage loop, each sample's right-hand side whole. With many
    # samples the processor overlapped their dependency chains less than hoped (the module
    # docstring), hence `_integrate_side_by_side`; below a few samples this loop is faster.
    # Each sample's arithmetic is the same, in the same order, as one sample alone.
    n_flat = n_x * n_col
    y = np.empty((n_s, n_x, n_col))
    k = np.empty((n_stages, n_s, n_x, n_col))
    stage = np.empty((n_s, n_x, n_col))
    y_flat = y.reshape((n_s, n_flat))
    k_flat = k.reshape((n_stages, n_s, n_flat))
    stage_flat = stage.reshape((n_s, n_flat))
    chol = np.empty((n_s, n, n))
    trig = np.empty((n_s, 2, n, n))
    work = np.empty((n_s, n, n_col))
    coefficients = np.empty(n_stages)
    y[:, :, :] = y0
    if record[0] >= 0:
        out[record[0]] = y
    for step in range(n_steps):
        h = steps[step]
        for st in range(n_stages):
            for p in range(st):
                coefficients[p] = h * a[st, p]
            for s in range(n_s):
                for j in range(n_flat):
                    stage_flat[s, j] = y_flat[s, j]
                for p in range(st):
                    coefficient = coefficients[p]
                    if coefficient != 0.0:
                        for j in range(n_flat):
                            stage_flat[s, j] += coefficient * k_flat[p, s, j]
                _derivative(
                    n, n_col, d_mat[s], gravity[s], damping[s], has_damping,
                    stiffness[s], has_stiffness, stage[s], forces[step, st], k[st, s],
                    chol[s], trig[s], work[s],
                )  # fmt: skip
        for st in range(n_stages):
            coefficient = h * b[st]
            if coefficient != 0.0:
                for s in range(n_s):
                    for j in range(n_flat):
                        y_flat[s, j] += coefficient * k_flat[st, s, j]
        slot = record[step + 1]
        if slot >= 0:
            out[slot] = y
    return out


@njit(cache=True, fastmath=False)
def _integrate_side_by_side(
    d_mat, gravity, damping, has_damping, stiffness, has_stiffness, y0, forces, a, b, steps,
    record,
):  # fmt: skip
    """`_integrate_one_by_one`'s integration (its arguments and result), the samples side
    by side. The values are held samples last (value (2n, n_s)) and every operation on them is a
    loop over the samples, innermost (`_value_slopes`): the samples' right-hand sides run
    side by side (vector registers, overlapping pipelines) rather than one dependency
    chain (libm cos and sin, square root, divisions) after another. The tangents are held
    per sample, directions last (tangent (n_s, 2n, n_col - 1)), their loops over the
    directions (`_tangent_slopes`). Each sample's arithmetic is `_derivative`'s, in the
    same order: the same bits as one sample alone.
    """
    n_s, n_x, n_col = y0.shape
    n = n_x // 2
    n_t = n_col - 1
    n_steps, n_stages = forces.shape[0], forces.shape[1]
    out = np.empty((_n_outputs(record), n_s, n_x, n_col))
    d = np.empty((n, n, n_s))
    g = np.empty((n, n_s))
    c_mat = np.empty((n, n, n_s))
    k_mat = np.empty((n, n, n_s))
    value = np.empty((n_x, n_s))
    tangent = np.empty((n_s, n_x, n_t))
    for s in range(n_s):
        for i in range(n):
            g[i, s] = gravity[s, i]
            for m in range(n):
                d[i, m, s] = d_mat[s, i, m]
                c_mat[i, m, s] = damping[s, i, m]
                k_mat[i, m, s] = stiffness[s, i, m]
        for i in range(n_x):
            value[i, s] = y0[s, i, 0]
            for c in range(n_t):
                tangent[s, i, c] = y0[s, i, 1 + c]
    value_slopes = np.empty((n_stages, n_x, n_s))
    tangent_slopes = np.empty((n_stages, n_s, n_x, n_t))
    value_stage = np.empty((n_x, n_s))
    tangent_stage = np.empty((n_s, n_x, n_t))
    n_flat = n_x * n_t
    tangent_flat = tangent.reshape((n_s, n_flat))
    slopes_flat = tangent_slopes.reshape((n_stages, n_s, n_flat))
    stage_flat = tangent_stage.reshape((n_s, n_flat))
    cos_d = np.empty((n, n, n_s))
    sin_d = np.empty((n, n, n_s))
    chol = np.empty((n, n, n_s))
    acc = np.empty((n, n_s))
    total = np.empty(n_s)
    work = np.empty((n, n_t))
    coefficients = np.empty(n_stages)
    if record[0] >= 0:
        _store(out, record[0], value, tangent)
    for step in range(n_steps):
        h = steps[step]
        for st in range(n_stages):
            for p in range(st):
                coefficients[p] = h * a[st, p]
            # The stage state: y + sum_p (h a[st, p]) k_p, every element in the order p.
            for i in range(n_x):
                for s in range(n_s):
                    value_stage[i, s] = value[i, s]
                for p in range(st):
                    coefficient = coefficients[p]
                    if coefficient != 0.0:
                        for s in range(n_s):
                            value_stage[i, s] += coefficient * value_slopes[p, i, s]
            _value_slopes(n, n_s, d, g, c_mat, has_damping, k_mat, has_stiffness, value_stage,
                          forces[step, st, :, 0], value_slopes[st], cos_d, sin_d, chol, acc,
                          total)  # fmt: skip
            if n_t > 0:
                for s in range(n_s):
                    for j in range(n_flat):
                        stage_flat[s, j] = tangent_flat[s, j]
                    for p in range(st):
                        coefficient = coefficients[p]
                        if coefficient != 0.0:
                            for j in range(n_flat):
                                stage_flat[s, j] += coefficient * slopes_flat[p, s, j]
                    _tangent_slopes(
                        n, n_t, s, g, c_mat, has_damping, k_mat, has_stiffness, value_stage,
                        tangent_stage[s], forces[step, st], tangent_slopes[st, s],
                        cos_d, sin_d, chol, acc, work,
                    )  # fmt: skip
        for st in range(n_stages):
            coefficient = h * b[st]
            if coefficient != 0.0:
                for i in range(n_x):
                    for s in range(n_s):
                        value[i, s] += coefficient * value_slopes[st, i, s]
                for s in range(n_s):
                    for j in range(n_flat):
                        tangent_flat[s, j] += coefficient * slopes_flat[st, s, j]
        slot = record[step + 1]
        if slot >= 0:
            _store(out, slot, value, tangent)
    return out


@njit(cache=True, fastmath=False, inline="always")
def _store(out, slot, value, tangent):
    """out[slot] (n_s, 2n, n_col) <- value (2n, n_s) in column 0, tangent (n_s, 2n, n_col -
    1) in the others."""
    n_x, n_s = value.shape
    n_t = tangent.shape[2]
    for s in range(n_s):
        for i in range(n_x):
            out[slot, s, i, 0] = value[i, s]
            for c in range(n_t):
                out[slot, s, i, 1 + c] = tangent[s, i, c]


@njit(cache=True, fastmath=False)
def integrate_arm(
    d_mat, gravity, damping, has_damping, stiffness, has_stiffness, y0, forces, a, b, steps,
    record,
):  # fmt: skip
    """Fixed-step explicit RK of every sample; returns the states at the recorded steps
    (n_out, n_s, 2n, n_col): `_integrate_side_by_side` from SIDE_BY_SIDE_VALUES samples
    (values only, n_col = 1) or SIDE_BY_SIDE_TANGENTS (with tangents), else
    `_integrate_one_by_one` (the arguments are theirs; the same bits either way)."""
    n_s, _, n_col = y0.shape
    if n_s >= (SIDE_BY_SIDE_VALUES if n_col == 1 else SIDE_BY_SIDE_TANGENTS):
        return _integrate_side_by_side(d_mat, gravity, damping, has_damping, stiffness,
                                       has_stiffness, y0, forces, a, b, steps, record)  # fmt: skip
    return _integrate_one_by_one(d_mat, gravity, damping, has_damping, stiffness, has_stiffness,
                                 y0, forces, a, b, steps, record)  # fmt: skip


@njit(cache=True, fastmath=False)
def state_derivatives(d_mat, gravity, damping, has_damping, y, force):
    """d/dt of absolute states y (n_s, 2n) under generalised forces force (n_s, n), every
    sample by `_derivative` (values only): the reference integrator's right-hand side."""
    n_s, n_x = y.shape
    n = n_x // 2
    out = np.empty((n_s, n_x))
    chol = np.empty((n, n))
    trig = np.empty((2, n, n))
    work = np.empty((n, 1))
    state = np.empty((n_x, 1))
    generalised = np.empty((n, 1))
    slope = np.empty((n_x, 1))
    for s in range(n_s):
        for i in range(n_x):
            state[i, 0] = y[s, i]
        for i in range(n):
            generalised[i, 0] = force[s, i]
        _derivative(
            n, 1, d_mat[s], gravity[s], damping[s], has_damping, damping[s], False,
            state, generalised, slope, chol, trig, work,
        )  # fmt: skip
        for i in range(n_x):
            out[s, i] = slope[i, 0]
    return out


@njit(cache=True, fastmath=False)
def _w_slope(
    n, n_col, d_mat, gravity, damping, stiffness, armature, hg, stage, w, p, force, out,
    chol, trig, work,
):  # fmt: skip
    """The W-method's stage slope (`motionuq.models.implicit`, eq. 1) of one sample in
    absolute angles, value column 0 and tangent columns:

        (H + A) kv = Q - (D o sin(delta)) phid^2 - g G cos(phi) - C w - K p,  kq = w + hg kv,
        (H + A) dkv = dQ + [d of the phi-, phid-terms at the stage] - dH kv - C dw - K dp,

    H = D o cos(delta) at the stage's phi, A = hg C + hg^2 K (armature (n, n)); C damping and
    K stiffness (n, n); w, p (n, n_col) the stage's implicit rates and angles. The same
    Cholesky factor serves the value and every tangent. chol (n, n), trig (2, n, n), work
    (n, n_col) scratch; out (2n, n_col)."""
    cos_d = trig[0]
    sin_d = trig[1]
    for k in range(n):
        acc = force[k, 0] - gravity[k] * math.cos(stage[k, 0])
        for m in range(n):
            delta = stage[k, 0] - stage[m, 0]
            cos_d[k, m] = d_mat[k, m] * math.cos(delta)
            sin_d[k, m] = d_mat[k, m] * math.sin(delta)
            acc -= sin_d[k, m] * stage[n + m, 0] * stage[n + m, 0]
            acc -= damping[k, m] * w[m, 0] + stiffness[k, m] * p[m, 0]
            chol[k, m] = cos_d[k, m] + armature[k, m]
        work[k, 0] = acc
    _cholesky_factor(n, chol)  # H + A = L L^T
    _cholesky_solve(n, chol, work, 0)
    if n_col > 1:
        for k in range(n):
            gravity_sin = gravity[k] * math.sin(stage[k, 0])
            for c in range(1, n_col):
                work[k, c] = force[k, c] + gravity_sin * stage[k, c]
            for m in range(n):
                phid_m = stage[n + m, 0]
                along_delta = sin_d[k, m] * work[m, 0] - cos_d[k, m] * phid_m * phid_m
                along_rate = -2.0 * sin_d[k, m] * phid_m
                damp = damping[k, m]
                stiff = stiffness[k, m]
                for c in range(1, n_col):
                    work[k, c] += (along_delta * (stage[k, c] - stage[m, c])
                                   + along_rate * stage[n + m, c]
                                   - damp * w[m, c] - stiff * p[m, c])  # fmt: skip
        _cholesky_solve_tangents(n, n_col, chol, work)
    for k in range(n):
        for c in range(n_col):
            out[n + k, c] = work[k, c]
            out[k, c] = w[k, c] + hg * work[k, c]


@njit(cache=True, fastmath=False)
def integrate_arm_w(
    d_mat, gravity, damping, stiffness, y0, forces, alpha, gamma_off, gamma, b, steps, record,
):  # fmt: skip
    """The linearly implicit W-method (`motionuq.models.implicit`) of every sample; returns
    the states at the recorded steps, as `integrate_arm` (same arguments, the W tableau's
    alpha, gamma_off (n_stages, n_stages), gamma and b in place of a and b; damping and
    stiffness always given, zeros for none; forces the stage drives of eq. 2)."""
    n_s, n_x, n_col = y0.shape
    n = n_x // 2
    n_steps, n_stages = forces.shape[0], forces.shape[1]
    out = np.empty((_n_outputs(record), n_s, n_x, n_col))
    k = np.empty((n_stages, n_x, n_col))
    y = np.empty((n_x, n_col))
    stage = np.empty((n_x, n_col))
    combined = np.empty((n_x, n_col))
    w = np.empty((n, n_col))
    p = np.empty((n, n_col))
    armature = np.empty((n, n))
    chol = np.empty((n, n))
    trig = np.empty((2, n, n))
    work = np.empty((n, n_col))
    for s in range(n_s):
        for i in range(n_x):
            for c in range(n_col):
                y[i, c] = y0[s, i, c]
        if record[0] >= 0:
            out[record[0], s] = y
        for step in range(n_steps):
            h = steps[step]
            hg = h * gamma
            for i in range(n):
                for m in range(n):
                    armature[i, m] = hg * damping[s, i, m] + hg * hg * stiffness[s, i, m]
            for st in range(n_stages):
                stage[:, :] = y
                combined[:, :] = 0.0
                for q in range(st):
                    coefficient = h * alpha[st, q]
                    weight = gamma_off[st, q]
                    for i in range(n_x):
                        for c in range(n_col):
                            stage[i, c] += coefficient * k[q, i, c]
                            combined[i, c] += weight * k[q, i, c]
                for i in range(n):
                    for c in range(n_col):
                        w[i, c] = stage[n + i, c] + h * combined[n + i, c]
                        p[i, c] = stage[i, c] + h * combined[i, c] + hg * w[i, c]
                _w_slope(
                    n, n_col, d_mat[s], gravity[s], damping[s], stiffness[s], armature, hg,
                    stage, w, p, forces[step, st], k[st], chol, trig, work,
                )  # fmt: skip
            for st in range(n_stages):
                coefficient = h * b[st]
                if coefficient != 0.0:
                    for i in range(n_x):
                        for c in range(n_col):
                            y[i, c] += coefficient * k[st, i, c]
            slot = record[step + 1]
            if slot >= 0:
                out[slot, s] = y
    return out
