"""The implicit closed loop's step, chosen by accuracy along a plan and then held fixed.

Why: the linearly implicit W-method (`motionuq.models.implicit`) is stable at any step, so
nothing but accuracy sets it, and the knot rule (`implicit.accurate_step`: the shortest
knot interval over STEPS_PER_KNOT) knows the path, not the arm: on the upright three-link
closed loop it leaves the rates 1.7e-4 rad/s off, beyond the replay rule.

The rule. Along a plan P (the solve phase's start: the deterministic optimum that the
uncertain phase starts from, or the plan a record is made of), the formulation's own
systems (the collocation arms, under the nominal feedforward and the PD feedback) are
integrated at the regular step h and at h / 2, and the global error of the coarse run is
estimated by step doubling (Richardson, order ESTIMATE_ORDER):

    e(h) = max |x_h - x_{h/2}| / (1 - 2^-ESTIMATE_ORDER)      [rad or rad/s]

over the systems, grid times and states: the norm of the replay rule, which checks the
same systems against the reference integrator (`motionuq.planning.record`). ESTIMATE_ORDER
is 2, not the scheme's 3: the W-method keeps at least second order on stiff problems
(tests/test_implicit.py), and with order 2 the estimate is the larger. The step is the
largest tried with

    e(h) <= STEP_TOLERANCE = REPLAY_TOLERANCE / STEP_SAFETY,

searched from the knot rule's step h_knot, each next step predicted from the last
estimate by the scheme's order (`choose_step`: shrinking while e > STEP_TOLERANCE, growing,
at most to the problem's max_step, while the prediction is 10 % above a step that passed;
at most MAX_TRIALS steps); each costs two value-only integrations of the batch. The graded
start (`implicit.GRADED_START`) scales with h. STEP_SAFETY leaves room for the plan to
move during the optimisation (the step is chosen at its start, the replay checks its end)
and for the estimate's own error (measured 0.95 of the true error on the upright loop).

The step is then FIXED: the optimiser sees one smooth discrete map, whose gradient is exact
(`Built.implicit_step`); the planner chooses it once per solve (`motionuq.planning.planner`),
and the record of that plan is made with the same step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.models.implicit import accurate_step
from motionuq.nlp.assemble import Built, formulation, max_step

REPLAY_TOLERANCE = 1e-4
"""[rad, rad/s] The replay rule's tolerance on the planner's states against the reference
integrator's (`motionuq.planning.record`, which takes it from here)."""
STEP_SAFETY = 4.0
"""The step rule's tolerance is the replay rule's over this (module docstring)."""
STEP_TOLERANCE = REPLAY_TOLERANCE / STEP_SAFETY
"""[rad, rad/s] The step-doubling estimate of the implicit closed loop's error that its
step must meet (module docstring)."""
ESTIMATE_ORDER = 2
"""The order the step-doubling estimate assumes (module docstring)."""
SCHEME_ORDER = 3
"""ROS34PW2's order: the next step tried is the last times STEP_FACTOR
(STEP_TOLERANCE / e)^(1 / SCHEME_ORDER), clipped to [MIN_FACTOR, MAX_FACTOR] and at most
max_step (module docstring)."""
STEP_FACTOR, MIN_FACTOR, MAX_FACTOR = 0.8, 0.2, 2.0
MIN_GROWTH = 0.1
"""A step that passes is kept unless the next proposal is this much larger."""
MAX_TRIALS = 6
"""Steps the search tries before it stops (when none passed, the smallest is kept, and the
replay rule judges the plan)."""


@dataclass(frozen=True)
class StepChoice:
    """The chosen regular step [s], its step-doubling error estimate [rad or rad/s], the
    knot rule's step it started from [s] and the steps tried (estimates by step)."""

    step: float
    estimate: float
    knot_step: float
    tried: dict[float, float]

    @property
    def met(self) -> bool:
        return self.estimate <= STEP_TOLERANCE


def needs_step(built: Built) -> bool:
    """Whether the problem integrates an implicit closed loop (an uncertain closed loop with
    `numerics.closed_loop_integrator: implicit`) whose step is not fixed yet."""
    return (built.is_closed_loop and built.gpc is not None
            and built.problem.numerics.closed_loop_integrator == "implicit"
            and built.implicit_step is None)  # fmt: skip


def choose_step(built: Built, control_points: NDArray,
                tolerance: float = STEP_TOLERANCE) -> StepChoice:  # fmt: skip
    """The step rule (module docstring) along the joint path P (n_ctrl, n) [rad]."""
    duration = float(built.grid[-1] - built.grid[0])
    largest = max_step(built.problem)
    knot = accurate_step(built.spline.breakpoints - built.grid[0], duration, largest)
    states: dict[float, NDArray] = {}

    def at(step: float) -> NDArray:
        if step not in states:
            trial = formulation(dataclasses.replace(built, implicit_step=step))
            states[step] = np.asarray(trial.outputs(control_points).states)
        return states[step]

    def estimate(step: float) -> float:
        difference = np.max(np.abs(at(step) - at(step / 2)))
        return float(difference / (1.0 - 2.0**-ESTIMATE_ORDER))

    tried: dict[float, float] = {}
    step, best, failed = knot, None, np.inf
    for _ in range(MAX_TRIALS):
        error = tried[step] = estimate(step)
        if error <= tolerance:
            best = step if best is None else max(best, step)
        else:
            failed = min(failed, step)
        factor = STEP_FACTOR * (tolerance / max(error, 1e-300)) ** (1.0 / SCHEME_ORDER)
        proposal = min(largest, step * float(np.clip(factor, MIN_FACTOR, MAX_FACTOR)))
        if best is not None and (proposal <= best * (1.0 + MIN_GROWTH) or proposal >= failed):
            break  # a step that passes and none worth trying above it
        step = proposal
    if best is None:  # none passed: the smallest tried (the replay rule judges the plan)
        best = min(tried)
    return StepChoice(best, tried[best], knot, tried)


def with_step(built: Built, control_points: NDArray) -> Built:
    """built with its implicit closed loop's step fixed along P (n_ctrl, n) by the step rule;
    built itself when it has no such loop or its step is already fixed."""
    if not needs_step(built):
        return built
    return dataclasses.replace(built, implicit_step=choose_step(built, control_points).step)


__all__ = ["STEP_TOLERANCE", "StepChoice", "choose_step", "needs_step", "with_step"]
