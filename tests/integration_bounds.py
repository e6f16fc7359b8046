"""Error bounds of an integration, computed in the test that asserts on it (not a test
module). tests/README.md: an integration's tolerance is the method's error bound (or the
error estimate of a tighter reference run) plus u × the step count × the size of the state.

- `halved_knots(nodes)`: step boundaries that split every step of a fixed-step run in two
  exactly (pass them as the breakpoints of a `FixedStepIntegrator` with max_step None:
  the grid and the old nodes stay step ends, each step gains its midpoint).
- `richardson_error(coarse, fine, order)`: step doubling. A method of order p has global
  error C h^p + O(h^(p+1)); the run at h/2 has C (h/2)^p, so the coarse run's error is
  (coarse - fine) 2^p / (2^p - 1) to leading order. The estimate is exact to
  O(h^(p+1)); RICHARDSON_SAFETY = 2 covers a next-order term as large as the leading one,
  i.e. any step in the asymptotic range. A method of lower order than its tableau claims
  (a wrong coefficient) has an error the halving barely changes, so the estimate misses
  it and the comparison with an independent reference fails.
- `tighter_run_error(looser, tighter)`: an adaptive reference's own error. Assumption,
  stated once here: a run at a 10x (or more) tighter tolerance has at most 1/1.5 of the
  looser run's error (tolerance proportionality predicts a factor 10^(7/8) ~ 7.5 for
  DOP853; 1.5 leaves room for its breakdown near the rounding floor). Then
  E(tight) <= E(loose) / 1.5 and E(loose) <= |loose - tight| + E(tight), so
  E(tight) <= 2 |loose - tight|. The same holds for a Gauss rule of twice the points.
- `stepping_rounding(scale, n_steps, n_stages)`: u × the step count × the state's size:
  every step rounds its s stage sums and the update (s + 2 operations on operands up to
  the state's size) -> rounding_tolerance(scale, n_steps (s + 2)).
- `propagated_rounding(...)`: two runs of the same steps that round differently (another
  formulation, another kernel) drift apart by their per-step rounding carried by the
  flow: a worst-case sum over the steps of |Phi(t, u)| x the per-step bound.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from tests_support import rounding_tolerance

RICHARDSON_SAFETY = 2.0
TIGHTER_RUN_FACTOR = 2.0  # E(tight) <= 2 |loose - tight|, see the module docstring


def halved_knots(nodes: NDArray) -> NDArray:
    """The nodes and their midpoints: with max_step None every step is split in two."""
    return np.concatenate([nodes, 0.5 * (nodes[:-1] + nodes[1:])])


def richardson_error(coarse: NDArray, fine: NDArray, order: int) -> float:
    """Leading-order max-norm error of the coarse run (step h) from the run at h / 2."""
    return float(np.max(np.abs(coarse - fine))) * 2.0**order / (2.0**order - 1.0)


def tighter_run_error(looser: NDArray, tighter: NDArray) -> float:
    """Max-norm error bound of the tighter adaptive run (tolerance >= 10x tighter)."""
    return TIGHTER_RUN_FACTOR * float(np.max(np.abs(looser - tighter)))


def stepping_rounding(scale: float, n_steps: int, n_stages: int) -> float:
    """Rounding of n_steps explicit Runge-Kutta steps on a state of size `scale`."""
    return rounding_tolerance(scale, n_steps * (n_stages + 2))


def propagated_rounding(
    propagator: NDArray, per_step: NDArray, n_steps: int, coupling: NDArray | None = None
) -> NDArray:
    """Worst-case bound (m, n_col) on the error at the grid times of the state (column 0)
    and of its tangents (columns 1..) from rounding errors of at most per_step (m, n_col)
    [state and tangent units] made at every one of n_steps steps.

    propagator: Phi(t_g) (n_t, n_s, m, m), d state(t_g) / d state(t_0). An error made at
    time u reaches t as Phi(t, u) = Phi(t) Phi(u)^-1, so the sum over the steps is at most
    n_steps x max over grid pairs t >= u (and samples) of |Phi(t, u)| per_step. (An error
    made between two grid times is carried to the next one by the flow over less than one
    grid interval, treated as the identity.)

    A tangent column (the derivative of the state along a direction) obeys the same Phi
    and is also driven by the values' error, through the off-diagonal block of the joint
    propagator of (state, tangent): Psi(t) Phi(u)^-1 - Phi(t, u) Psi(u) Phi(u)^-1, with
    coupling Psi(t_g) (n_t, n_s, n_col - 1, m, m) = d tangent(t_g) / d state(t_0).
    """
    n_t = propagator.shape[0]
    inverse = np.linalg.inv(propagator)
    later = np.tril(np.ones((n_t, n_t), dtype=bool))[:, :, None, None]  # t >= u
    transfer = propagator[:, None] @ inverse[None, :]  # (t, u, n_s, m, m)
    magnitude = np.abs(transfer)

    def worst(total: NDArray) -> NDArray:
        return n_steps * np.max(np.where(later, total, 0.0), axis=(0, 1, 2))

    bound = np.empty(per_step.shape)
    bound[:, 0] = worst(magnitude @ per_step[:, 0])
    for c in range(1, per_step.shape[1]):
        assert coupling is not None
        psi = coupling[:, :, c - 1]
        off = psi[:, None] @ inverse[None, :] - transfer @ (psi @ inverse)[None, :]
        bound[:, c] = worst(magnitude @ per_step[:, c] + np.abs(off) @ per_step[:, 0])
    return bound
