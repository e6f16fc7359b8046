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

from motionuq.checks.replay import TrueMotion, true_trajectories
from motionuq.nlp.assemble import Built
from motionuq.parallel import Runner
from motionuq.records import PlanRecord

DEFAULT_CHUNK = 2000

__all__ = ["TrueMotion", "monte_carlo", "sample_parameters", "true_trajectories"]


@dataclass
class MonteCarloStatistics:
    """Sample mean, std and their standard errors of q (n_t, n) and tip (n_t, n_dim), and of
    the torques (n_t, n) [N m] when they differ between systems (joint-path plans; else
    None)."""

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
    torque_mean: NDArray | None = None
    torque_std: NDArray | None = None
    torque_mean_se: NDArray | None = None
    torque_std_se: NDArray | None = None


def sample_parameters(built: Built, n_samples: int, rng: np.random.Generator) -> NDArray:
    """Physical parameter samples theta (n_samples, n_p) from the input distribution."""
    joint = built.joint
    return joint.to_physical(joint.sample_standard(rng, n_samples))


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
    """One chunk of samples (a picklable task): the plan's control points (n_ctrl, n), the
    physical parameters theta (m, n_p), the grid (n_t,) [s] and the shifts of the power
    sums of every quantity (`_quantities`; the first chunk's means)."""

    built: Built
    control_points: NDArray
    theta: NDArray
    grid: NDArray
    shifts: tuple[NDArray, ...]


def _quantities(built: Built, motion: TrueMotion) -> tuple[NDArray, ...]:
    """The per-sample quantities whose moments are accumulated: q (m, n_t, n), the tip (m,
    n_t, n_dim) and, for joint-path plans, the torques asked for (m, n_t, n)."""
    q = motion.states[..., : built.model.n_joints]
    return (q, motion.tip, motion.torque) if built.is_inverse else (q, motion.tip)


def _chunk_moments(task: MomentsChunk) -> tuple[NDArray, ...]:
    """Shifted power sums of every quantity over one chunk of samples."""
    motion = true_trajectories(task.built, task.control_points, task.theta, task.grid)
    values = _quantities(task.built, motion)
    return tuple(_moments(v, shift) for v, shift in zip(values, task.shifts, strict=True))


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
    if n_samples < 2:
        raise ValueError("Monte Carlo needs at least 2 samples")
    rng = np.random.default_rng(seed)
    theta = sample_parameters(built, n_samples, rng)
    grid = built.grid
    chunks = [theta[start : start + chunk] for start in range(0, n_samples, chunk)]
    # The first chunk fixes the shift of the power sums; the others may run on workers.
    # Chunks are cut before dispatch and summed in order: the result does not depend on
    # the number of workers.
    first = _quantities(built, true_trajectories(built, control_points, chunks[0], grid))
    shifts = tuple(v.mean(axis=0) for v in first)
    sums = [_moments(v, shift) for v, shift in zip(first, shifts, strict=True)]
    done = len(chunks[0])
    if progress is not None:
        progress(done, n_samples)
    runner = runner or Runner(1)
    tasks = [MomentsChunk(built, control_points, c, grid, shifts) for c in chunks[1:]]
    for parts, c in zip(runner.imap(_chunk_moments, tasks), chunks[1:], strict=True):
        for total, part in zip(sums, parts, strict=True):
            total += part
        done += len(c)
        if progress is not None:
            progress(done, n_samples)
    q, tip, *torque = (_finish(total, n_samples, shift) for total, shift in zip(sums, shifts,
                                                                               strict=True))
    return MonteCarloStatistics(n_samples, seed, q[0], q[1], tip[0], tip[1], q[2], q[3],
                                tip[2], tip[3], *(torque[0] if torque else ()))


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
    torque_mean_max_error_in_se, torque_std_max_error_in_se : float
        The same of the torques when they differ between systems (joint-path plans; NaN
        otherwise).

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
    torque_mean_max_error_in_se: float = float("nan")
    torque_std_max_error_in_se: float = float("nan")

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
    torque = {}
    if mc.torque_mean is not None and record.torque_mean is not None:
        torque = {
            "torque_mean_max_error_in_se": ratio(
                np.abs(record.torque_mean - mc.torque_mean), mc.torque_mean_se
            ),
            "torque_std_max_error_in_se": ratio(
                np.abs(record.torque_std - mc.torque_std), mc.torque_std_se
            ),
        }
    return MonteCarloComparison(
        n_samples=mc.n_samples,
        seed=mc.seed,
        tip_mean_max_error=float(np.max(mean_error)),
        tip_std_max_error=float(np.max(std_error)),
        tip_mean_max_se=float(np.max(mc.tip_mean_se)),
        tip_std_max_se=float(np.max(mc.tip_std_se)),
        tip_mean_max_error_in_se=ratio(mean_error, mc.tip_mean_se),
        tip_std_max_error_in_se=ratio(std_error, mc.tip_std_se),
        **torque,
    )
