"""A batch of systems whose motion is integrated in parts, one part per core.

Every sample's integration is independent of the others' (its own states, its own
dynamics, the same drive), so the batch's motion is the concatenation, in sample order, of
the motions of contiguous parts of it; the values and tangents are bit for bit those of
the whole batch (tests/test_split.py). `SplitSystems` runs the parts in resident worker
processes (`motionuq.resident.Resident`: each builds its part once from the model and its
samples' parameters) and the last, smallest part in this process, then joins them
(`JoinedMotion`). A call ships the integrator, the drive (the same for every sample) and
the feedback gains, and returns the part's raw motion; its geometry is derived here on
first access.

Splitting pays only where a motion is expensive (a URDF robot's closed loop: ~0.5 s for
15 Panda robots with 42 directions) and costs a process start (~1 s) and two copies of the
drive per call. So the batch integrates whole, here, until SLOW_MOTIONS motions have taken
longer than SPLIT_MIN_SECONDS; from then on it splits. The numbers do not depend on it.
Only a batch that integrates sample by sample (`models.base.integrates_per_sample`: the
planar kernel, the URDF robots) is split; another integrates whole.

Everything but `motion` (inverse dynamics, geometry, x0, ...) is the whole batch's.
"""

from __future__ import annotations

import itertools
import time
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.errors import SimulationError
from motionuq.models.base import ArmModel, JointFeedback, Motion, Systems
from motionuq.models.integrate import FixedStepIntegrator
from motionuq.resident import Resident

__all__ = ["SLOW_MOTIONS", "SPLIT_MIN_SECONDS", "JoinedMotion", "SplitSystems"]

SPLIT_MIN_SECONDS = 0.15
"""A whole motion this long [s] is slow; SLOW_MOTIONS of them and the batch splits."""
SLOW_MOTIONS = 2
"""Slow whole motions before the batch splits (two: one slow first call, a cache load or
a busy moment, does not decide)."""


def _join(parts: list[Dual]) -> Dual:
    """Duals (n_s_k, ...) joined along the sample axis."""
    value = np.concatenate([part.value for part in parts])
    if parts[0].tangent is None:
        return Dual(value)
    return Dual(value, np.concatenate([part.tangent for part in parts]))


class JoinedMotion:
    """The motions of consecutive parts of a batch as the batch's (`Motion`)."""

    def __init__(self, parts: list[Motion]) -> None:
        self._parts = parts

    @cached_property
    def states(self) -> Dual:
        return _join([part.states for part in self._parts])

    @cached_property
    def points(self) -> Dual:
        return _join([part.points for part in self._parts])

    @cached_property
    def tip(self) -> Dual:
        return _join([part.tip for part in self._parts])


def _part_systems(model: ArmModel, theta: NDArray) -> Systems:
    """The systems of one part (run in its resident worker)."""
    return model.systems(theta)


class SplitSystems:
    """The model's batch for the samples theta (n_s, n_p) (`whole`, when already made), its
    motion split into min(workers, n_s) contiguous parts once it is expensive (module
    docstring). Only for a batch that `integrates_per_sample` (`sample_systems` checks)."""

    def __init__(
        self, model: ArmModel, theta: NDArray, workers: int, whole: Systems | None = None
    ) -> None:
        if workers < 2:
            raise ValueError(f"a split needs at least 2 workers, got {workers}")
        self._model = model
        self._theta = np.asarray(theta, dtype=float)
        self._whole = whole if whole is not None else model.systems(self._theta)
        self._slow = 0
        n_s = len(self._theta)
        bounds = np.cumsum([0] + [len(p) for p in np.array_split(np.arange(n_s), workers)])
        # Parts (begin, end) in sample order, empty ones dropped; the last is the smallest
        # (array_split puts the extra samples first), integrated here.
        self.parts = [(int(b), int(e)) for b, e in itertools.pairwise(bounds) if e > b]
        self._residents: list[Resident] | None = None
        self._local: Systems | None = None

    @property
    def splitting(self) -> bool:
        """Whether motions are integrated in parts (after one took SPLIT_MIN_SECONDS)."""
        return self._residents is not None

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "_whole":
            raise AttributeError(name)
        return getattr(self._whole, name)

    def __getstate__(self) -> dict:
        """Pickled without its workers (a copy starts its own when it needs them)."""
        state = self.__dict__.copy()
        state["_residents"] = None
        state["_local"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    def start(self) -> None:
        """Start the resident workers of every part but the last (idempotent)."""
        if self._residents is not None or len(self.parts) < 2:
            return
        *remote, (begin, end) = self.parts
        self._residents = [
            Resident(_part_systems, self._model, self._theta[b:e]) for b, e in remote
        ]
        self._local = self._model.systems(self._theta[begin:end])

    def close(self) -> None:
        """Stop the workers (a later expensive motion starts them again)."""
        for resident in self._residents or ():
            resident.close()
        self._residents = None
        self._local = None

    def motion(
        self,
        integrator: FixedStepIntegrator,
        torque: NDArray,
        feedback: JointFeedback | None = None,
    ) -> Motion:
        """The whole batch's motion (`Systems.motion`), integrated in parts once splitting."""
        if self._residents is None:
            started = time.perf_counter()
            motion = self._whole.motion(integrator, torque, feedback)
            if time.perf_counter() - started >= SPLIT_MIN_SECONDS:
                self._slow += 1
                if self._slow >= SLOW_MOTIONS:
                    self.start()
            return motion
        torque = np.ascontiguousarray(torque, dtype=float)
        *remote, (local_begin, _) = self.parts
        parts: list[Motion] = []
        errors: list[tuple[SimulationError, int]] = []
        local: Motion | None = None
        try:
            for resident in self._residents:
                resident.submit("motion", integrator, torque, feedback)
            try:
                local = self._local.motion(integrator, torque, feedback)  # type: ignore[union-attr]
            except SimulationError as error:
                errors.append((error, local_begin))
            for resident, (begin, _) in zip(self._residents, remote, strict=True):
                try:
                    parts.append(resident.result())
                except SimulationError as error:
                    errors.append((error, begin))
        except BaseException:
            # An interrupt, a dead worker, any other failure: a worker's answers may be out
            # of step with its requests. Stop them; an expensive motion restarts them.
            self.close()
            raise
        if errors:
            raise _first(errors)
        return JoinedMotion([*parts, local])  # type: ignore[list-item]


def _first(errors: list[tuple[SimulationError, int]]) -> SimulationError:
    """The error the whole batch would raise: the earliest time, then the lowest sample,
    its sample index counted in the whole batch (offset by its part's first sample)."""

    def key(item: tuple[SimulationError, int]) -> tuple[float, int]:
        error, begin = item
        return (np.inf if error.time is None else error.time,
                begin + (error.sample or 0))  # fmt: skip

    error, begin = min(errors, key=key)
    if error.sample is None:
        return error
    message = str(error).split("; ")[0]
    return SimulationError(message, sample=begin + error.sample, time=error.time,
                           parameters=error.parameters)  # fmt: skip
