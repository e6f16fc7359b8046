"""Monte Carlo over the true dynamics: the independent check of the gPC statistics.

Parameter samples are drawn from the joint input distribution (seeded generator) and
integrated with the adaptive reference integrator (scipy DOP853, rtol 1e-10, restarted at
every knot), not with the fixed-step integrator the planner uses, in chunks stacked into
one system each. Statistics are accumulated chunk by chunk as power sums of the values
minus the first chunk's mean (so that they stay of the order of the spread).

Standard errors: of the mean, s / sqrt(N); of the std, sqrt(Var(s)) with the large-N
formula Var(s) ~ (m4 - s^4 (N-3)/(N-1)) / (4 s^2 N), m4 the fourth central moment (no
normality assumed).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.errors import SpecError
from motionuq.models.reference import reference_trajectory
from motionuq.nlp.assemble import Built
from motionuq.parallel import Runner
from motionuq.records import PlanRecord

DEFAULT_CHUNK = 2000


@dataclass
class MonteCarloStatistics:
    """Sample mean, std and their standard errors of q (n_t, n) and tip (n_t, 2)."""

    n_samples: int
    seed: int
    q_mean: NDArray
    q_std: NDArray
    tip_mean: NDArray
    tip_std: NDArray
    q_mean_se: NDArray
    q_std_se: NDArray
    tip_mean_se: NDArray
    tip_std_se: NDArray


def sample_parameters(built: Built, n_samples: int, rng: np.random.Generator) -> NDArray:
    """Physical parameter samples theta (n_samples, n_p) from the input distribution."""
    joint = built.joint
    return joint.to_physical(joint.sample_standard(rng, n_samples))


@dataclass(frozen=True)
class TrueMotion:
    """The true dynamics of n_s systems on a grid: states [q, qd] (n_s, n_t, 2n), the
    model's geometry points (n_s, n_t, n_pts, n_dim) and the tip (n_s, n_t, n_dim)."""

    states: NDArray
    points: NDArray
    tip: NDArray


def true_trajectories(
    built: Built, control_points: NDArray, theta: NDArray, grid: NDArray
) -> TrueMotion:
    """The true dynamics of the plan for parameter samples theta (n_s, n_p) on `grid`."""
    systems = built.model.systems(theta) if theta.shape[1] else built.model.nominal()
    spline = built.spline.spline(control_points)
    states = np.moveaxis(reference_trajectory(systems, spline, systems.x0, grid), 1, 0)
    q = states[..., : built.model.n_joints]
    return TrueMotion(states, systems.points(q), systems.tip(q))


def _moments(values: NDArray, shift: NDArray) -> NDArray:
    """Sums of the first four powers of values - shift over the sample axis: (4, ...).

    The shift (the first chunk's mean) keeps the power sums of the order of the spread,
    so the central moments below do not cancel catastrophically when the spread is tiny
    next to the mean (early times, where every sample starts from the same pose).
    """
    centred = values - shift
    return np.stack([np.sum(centred**k, axis=0) for k in range(1, 5)])


def _finish(sums: NDArray, n: int, shift: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    offset = sums[0] / n  # mean of values - shift
    raw2, raw3, raw4 = sums[1] / n, sums[2] / n, sums[3] / n
    mean = shift + offset
    variance_biased = np.maximum(raw2 - offset**2, 0.0)
    m4 = raw4 - 4 * offset * raw3 + 6 * offset**2 * raw2 - 3 * offset**4
    variance = variance_biased * n / (n - 1)
    std = np.sqrt(variance)
    mean_se = std / np.sqrt(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        var_s = (m4 - variance**2 * (n - 3) / (n - 1)) / (4 * variance * n)
    std_se = np.sqrt(np.where(variance > 0, np.maximum(var_s, 0.0), 0.0))
    return mean, std, mean_se, std_se


@dataclass(frozen=True, eq=False)
class MomentsChunk:
    """One chunk of samples (a picklable task): the plan's control points (n_ctrl, n)
    [N m], the physical parameters theta (m, n_p), the grid (n_t,) [s] and the shifts of
    the power sums, q_shift (n_t, n) and tip_shift (n_t, 2) (the first chunk's means)."""

    built: Built
    control_points: NDArray
    theta: NDArray
    grid: NDArray
    q_shift: NDArray
    tip_shift: NDArray


def _chunk_moments(task: MomentsChunk) -> tuple[NDArray, NDArray]:
    """Shifted power sums of q and tip over one chunk of samples."""
    motion = true_trajectories(task.built, task.control_points, task.theta, task.grid)
    n = task.built.model.n_joints
    return _moments(motion.states[..., :n], task.q_shift), _moments(motion.tip, task.tip_shift)


def monte_carlo(
    built: Built,
    control_points: NDArray,
    n_samples: int,
    seed: int = 0,
    chunk: int = DEFAULT_CHUNK,
    progress: Callable[[int, int], None] | None = None,
    runner: Runner | None = None,
) -> MonteCarloStatistics:
    """Mean/std (with standard errors) of q and tip over n_samples true-dynamics samples."""
    if built.is_inverse:
        raise SpecError(
            "certify and Monte Carlo check torque plans: not available for the inverse "
            "formulation yet",
            key_path="formulation",
        )
    if n_samples < 2:
        raise ValueError("Monte Carlo needs at least 2 samples")
    rng = np.random.default_rng(seed)
    theta = sample_parameters(built, n_samples, rng)
    grid = built.grid
    n = built.model.n_joints
    chunks = [theta[start : start + chunk] for start in range(0, n_samples, chunk)]
    # The first chunk fixes the shift of the power sums; the others may run on workers.
    # Chunks are cut before dispatch and summed in order: the result does not depend on
    # the number of workers.
    first = true_trajectories(built, control_points, chunks[0], grid)
    states = first.states
    q_shift = states[..., :n].mean(axis=0)
    tip_shift = first.tip.mean(axis=0)
    q_sums = _moments(states[..., :n], q_shift)
    tip_sums = _moments(first.tip, tip_shift)
    done = len(chunks[0])
    if progress is not None:
        progress(done, n_samples)
    runner = runner or Runner(1)
    tasks = [MomentsChunk(built, control_points, c, grid, q_shift, tip_shift) for c in chunks[1:]]
    for (q_part, tip_part), c in zip(runner.imap(_chunk_moments, tasks), chunks[1:], strict=True):
        q_sums += q_part
        tip_sums += tip_part
        done += len(c)
        if progress is not None:
            progress(done, n_samples)
    q_mean, q_std, q_mean_se, q_std_se = _finish(q_sums, n_samples, q_shift)
    tip_mean, tip_std, tip_mean_se, tip_std_se = _finish(tip_sums, n_samples, tip_shift)
    return MonteCarloStatistics(
        n_samples,
        seed,
        q_mean,
        q_std,
        tip_mean,
        tip_std,
        q_mean_se,
        q_std_se,
        tip_mean_se,
        tip_std_se,
    )


@dataclass(frozen=True)
class MonteCarloComparison:
    """The plan's gPC tip statistics against a Monte Carlo of the true dynamics, as the
    largest values over the grid times and both tip coordinates. In field order:

    n_samples, seed : int
        Monte Carlo samples and the seed of their draw.
    tip_mean_max_error, tip_std_max_error : float
        max |gPC - MC| of the tip's mean and std [m].
    tip_mean_max_se, tip_std_max_se : float
        Largest MC standard error of the tip's mean and std [m].
    tip_mean_max_error_in_se, tip_std_max_error_in_se : float
        max |gPC - MC| / SE [-], taken where SE > 0 (0 if nowhere).

    `as_section()` is the flat dict stored in a result file's `monte_carlo` group (the
    field names, in this order, as keys).
    """

    n_samples: int
    seed: int
    tip_mean_max_error: float
    tip_std_max_error: float
    tip_mean_max_se: float
    tip_std_max_se: float
    tip_mean_max_error_in_se: float
    tip_std_max_error_in_se: float

    def as_section(self) -> dict:
        """The comparison as a result file's `monte_carlo` group: field name -> value."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def compare(record: PlanRecord, mc: MonteCarloStatistics) -> MonteCarloComparison:
    """Largest gPC-vs-MC errors of the tip's mean and std, and in units of the MC standard
    error (|gPC - MC| / SE, taken where SE > 0)."""

    def ratio(error: NDArray, se: NDArray) -> float:
        mask = se > 0
        return float(np.max(error[mask] / se[mask])) if np.any(mask) else 0.0

    mean_error = np.abs(record.tip_mean - mc.tip_mean)
    std_error = np.abs(record.tip_std - mc.tip_std)
    return MonteCarloComparison(
        n_samples=mc.n_samples,
        seed=mc.seed,
        tip_mean_max_error=float(np.max(mean_error)),
        tip_std_max_error=float(np.max(std_error)),
        tip_mean_max_se=float(np.max(mc.tip_mean_se)),
        tip_std_max_se=float(np.max(mc.tip_std_se)),
        tip_mean_max_error_in_se=ratio(mean_error, mc.tip_mean_se),
        tip_std_max_error_in_se=ratio(std_error, mc.tip_std_se),
    )
