"""Inverse kinematics of a URDF robot: planned joint angles that put a frame at a target.

A target (``task.target``, read by attribute: ``position`` (3,) [m], ``orientation`` (3,)
URDF roll-pitch-yaw [rad] or None, ``frame``) asks that a point p(q) reach p* and, when an
orientation is given, that the frame's rotation R(q) reach R* = Rz(yaw) Ry(pitch) Rx(roll).
The point is the end-effector point (its offset in its frame) when the target's frame is
the end effector's, else the frame's origin. Kinematics: Pinocchio's forward kinematics of
the whole URDF, every locked joint at its value (`from_spec.configuration`).

Residuals: the position residual |p* - p(q)| [m]; the orientation residual, the angle
|log3(R* R(q)^T)| [rad] of the rotation left between the two.

The search (`solve_target`). From each start, damped least squares (Levenberg-Marquardt):
the error e = (p* - p, log3(R* R^T)) and its Jacobian J = (J_p, Jlog3 J_w) in the
planned joints (J_w the frame's angular Jacobian in world axes, J_p = J_v - [R o]x J_w
the point's, o its offset), the step dq minimising |J dq - e|^2 + lambda^2 |dq|^2 (the
damped least-squares step J^T (J J^T + lambda^2 I)^-1 e, solved as a least-squares problem,
stable at any damping), capped at MAX_STEP [rad] per joint, then projected onto the joint
limits (clamped); a joint on a limit that the step pushes beyond is held there and the step
recomputed without it. A step that does not lower |e| is retried with ten times the
damping; an accepted one divides it by ten (down to MIN_DAMPING), so the last steps are
Gauss-Newton steps, converging quadratically where J has full row rank. A start stops
once both residuals are below STOP_RESIDUAL, when the damping exceeds MAX_DAMPING (no step
lowers the error), after STALL_STEPS slow steps in a row (a local minimum or a limit in
the way) or after MAX_ITERATIONS accepted steps.

The starts: q0 first (seed 0), then RANDOM_STARTS points drawn uniformly within the joint
limits (seeds 1, 2, ...) by numpy's default generator seeded with START_SEED, the same
for every problem: the result depends on the problem only. A start's end point reaches
the target when both residuals are within the tolerances given (the problem file's
success criterion); it is a solution when, in addition, every collision sphere clears
every obstacle and half-space (signed distance >= 0, `from_spec.urdf_pose_clearances`).
Of the solutions, the one nearest to q0 (Euclidean norm in joint space) is taken; ties go
to the lower seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from motionuq.models.urdf import description
from motionuq.models.urdf.environment import rotation_from_rpy
from motionuq.models.urdf.from_spec import configuration, urdf_pose_clearances

RANDOM_STARTS = 15
"""Random starts after q0 (16 starts in all)."""
START_SEED = 20240519
"""Seed of the random starts' generator (fixed: the resolved qf depends on the problem only)."""
MAX_ITERATIONS = 100
"""Most accepted steps from one start."""
STALL_STEPS = 10
STALL_RATIO = 0.9
"""A start gives up after STALL_STEPS accepted steps in a row that each leave more than
STALL_RATIO of the squared error (crawling along a limit or into a local minimum)."""
STOP_RESIDUAL = 1e-12
"""A start stops once both residuals are below this [m and rad]: far below the success
tolerances, so that a solution places the frame to the rounding of its kinematics."""
MAX_STEP = 0.5
"""Largest change [rad] of one joint in one step."""
SELF_MOTION_GAIN = 0.5
SELF_MOTION_STEPS = 200
SELF_MOTION_STOP = 1e-10
"""A reached pose moves toward q0 along the target's self-motions (`_Kinematics.toward`):
each step the share SELF_MOTION_GAIN of the null-space projection of q0 - q (capped by
MAX_STEP), then damped least squares back onto the target; at most SELF_MOTION_STEPS
steps, until the projection is below SELF_MOTION_STOP [rad] or a step no longer comes
nearer."""
NEAR_TIE = 1e-9
"""Solutions whose distances to q0 differ by less than this [rad] are one solution (the
same local nearest pose reached from several starts): the lowest seed is reported."""
INITIAL_DAMPING = 1e-2
MIN_DAMPING = 1e-12
MAX_DAMPING = 1e6
"""The damping lambda [m] of the least-squares steps: its start, floor and the value past
which a start gives up."""


@dataclass(frozen=True)
class TargetFit:
    """One end point of the search: joint angles ``q`` (n,) [rad], ``position_residual``
    [m], ``orientation_residual`` [rad] (None: no orientation asked), ``seed`` (0: q0;
    k >= 1: the k-th random start; None: given, not searched)."""

    q: NDArray
    position_residual: float
    orientation_residual: float | None
    seed: int | None


@dataclass(frozen=True)
class Collision:
    """The deepest collision of a pose: collision sphere ``sphere`` (on ``frame``) is
    ``depth`` [m] > 0 inside obstacle ``index`` (``what`` = "obstacle", in the file's order;
    ``shape`` "sphere" or "box") or beyond half-space ``index`` (``what`` = "half-space"),
    in ``world`` (0: the given environment; k >= 1: the k-th of `solve_target`'s
    ``environments``)."""

    what: str
    index: int
    shape: str
    sphere: int
    frame: str
    depth: float
    world: int = 0


@dataclass(frozen=True)
class TargetOutcome:
    """What the search found. ``frame_issue``: the target's frame is not in the URDF (the
    message; nothing searched). ``solution``: the collision-free fit within the tolerances
    nearest to q0, None if there is none. ``best``: the fit of the smallest residual of any
    start (position first, then orientation: `_rank`). ``collision``: when fits reached the
    target but every one collides, the deepest collision of the one nearest to q0.
    ``seeds``: starts tried; ``reached``: of them, the fits within the tolerances."""

    frame_issue: str | None = None
    solution: TargetFit | None = None
    best: TargetFit | None = None
    collision: Collision | None = None
    seeds: int = 0
    reached: int = 0


class _Kinematics:
    """The error and its Jacobian of one target on one robot."""

    def __init__(self, system: Any, target: Any) -> None:
        self.system = system
        self.model = description.pinocchio_model(system.urdf)
        self.data = self.model.createData()
        self.frame = self.model.getFrameId(target.frame)
        offset = (system.end_effector.offset if target.frame == system.end_effector.frame
                  else (0.0, 0.0, 0.0))
        self.offset = np.asarray(offset, dtype=float)
        self.position = np.asarray(target.position, dtype=float)
        self.rotation = (None if target.orientation is None
                         else rotation_from_rpy(*np.asarray(target.orientation, dtype=float)))
        joints = [self.model.joints[self.model.getJointId(name)] for name in system.joints]
        self.columns = [joint.idx_v for joint in joints]  # planned joints: revolute, nq = 1
        self.rows = [joint.idx_q for joint in joints]
        self.neutral = configuration(self.model, system, np.zeros(len(joints)))
        self.lower, self.upper = np.asarray(system.position_limits, dtype=float).T

    def error(self, q: NDArray, jacobian: bool = False) -> tuple[NDArray, NDArray | None]:
        """The error e (3,) or (6,) [m, rad] at q (n,) and, with ``jacobian``, J (3 or 6, n)
        [m/rad, 1]: the step dq that solves J dq = e removes the error to first order
        (J = -de/dq; None without ``jacobian``)."""
        config = self.neutral.copy()  # the locked joints at their values
        config[self.rows] = q
        pin.framesForwardKinematics(self.model, self.data, config)
        placement = self.data.oMf[self.frame]
        arm = placement.rotation @ self.offset
        errors = [self.position - (placement.translation + arm)]
        left = None
        if self.rotation is not None:
            left = self.rotation @ placement.rotation.T
            errors.append(pin.log3(left))
        e = np.concatenate(errors)
        if not jacobian:
            return e, None
        full = pin.computeFrameJacobian(self.model, self.data, config, self.frame,
                                        pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        linear, angular = full[:3, self.columns], full[3:, self.columns]
        skew = np.array([[0.0, -arm[2], arm[1]], [arm[2], 0.0, -arm[0]],
                         [-arm[1], arm[0], 0.0]])
        rows = [linear - skew @ angular]  # v_point = v + w x arm
        if left is not None:
            # log3(R* R^T exp(-[w]))  ~ log3(R* R^T) - Jlog3(R* R^T) w for a world rotation w.
            rows.append(pin.Jlog3(left) @ angular)
        return e, np.vstack(rows)

    def fit(self, q: NDArray, seed: int | None) -> TargetFit:
        """The residuals of q (n,) [rad]."""
        e, _ = self.error(q)
        return TargetFit(
            q=q, position_residual=float(np.linalg.norm(e[:3])),
            orientation_residual=None if self.rotation is None else float(np.linalg.norm(e[3:])),
            seed=seed,
        )

    def descend(self, start: NDArray) -> NDArray:
        """The end point of damped least squares from ``start`` (n,), inside the limits."""
        q = np.clip(start, self.lower, self.upper)
        e, jac = self.error(q, jacobian=True)
        cost = float(e @ e)
        damping = INITIAL_DAMPING
        slow = 0
        for _ in range(MAX_ITERATIONS):
            if np.max(np.abs(e)) < STOP_RESIDUAL or slow >= STALL_STEPS:
                break
            assert jac is not None
            while damping <= MAX_DAMPING:
                trial = self._step(q, e, jac, damping)
                e_trial, _ = self.error(trial)
                cost_trial = float(e_trial @ e_trial)
                if cost_trial < cost:
                    slow = slow + 1 if cost_trial > STALL_RATIO * cost else 0
                    q, e, cost = trial, e_trial, cost_trial
                    _, jac = self.error(q, jacobian=True)
                    damping = max(damping / 10.0, MIN_DAMPING)
                    break
                damping *= 10.0
            else:
                break  # no step lowers the error
        return q

    def toward(self, q: NDArray, goal: NDArray, position_tolerance: float,
               orientation_tolerance: float) -> NDArray:
        """From q (n,) [rad] on the target, the pose nearest to goal (n,) that the target's
        self-motions reach from it (a redundant arm: the null space of J): a local
        minimum of |q - goal| on the target, inside the limits, which every start near it
        ends at, so that which starts reached the target does not choose among its
        nearby poses. An arm with no self-motion (J of full column rank) keeps q."""
        distance = float(np.linalg.norm(q - goal))
        for _ in range(SELF_MOTION_STEPS):
            _, jac = self.error(q, jacobian=True)
            assert jac is not None
            move = (goal - q) - np.linalg.pinv(jac) @ (jac @ (goal - q))
            if float(np.max(np.abs(move))) < SELF_MOTION_STOP:
                break
            move *= SELF_MOTION_GAIN
            largest = float(np.max(np.abs(move)))
            if largest > MAX_STEP:
                move *= MAX_STEP / largest
            trial = self.descend(q + move)
            trial_distance = float(np.linalg.norm(trial - goal))
            if not (_within(self.fit(trial, None), position_tolerance, orientation_tolerance)
                    and trial_distance < distance):
                break
            q, distance = trial, trial_distance
        return q

    def _step(self, q: NDArray, e: NDArray, jac: NDArray, damping: float) -> NDArray:
        """q plus the damped least-squares step, capped and clamped to the limits; a joint
        on a limit that the step would push beyond is held there and the step recomputed
        without it (once)."""
        free = np.ones(len(q), dtype=bool)
        for _ in range(2):
            # min |J dq - e|^2 + lambda^2 |dq|^2 as a least-squares problem (stable for any
            # lambda, and the minimum-norm step on the free joints when some are held)
            held = np.vstack([jac * free, damping * np.diag(free.astype(float))])
            rhs = np.concatenate([e, np.zeros(len(q))])
            step = np.linalg.lstsq(held, rhs, rcond=None)[0]
            blocked = ((q <= self.lower) & (step < 0.0)) | ((q >= self.upper) & (step > 0.0))
            if not np.any(blocked & free):
                break
            free &= ~blocked
        largest = float(np.max(np.abs(step)))
        if largest > MAX_STEP:
            step *= MAX_STEP / largest
        return np.clip(q + step, self.lower, self.upper)


def _nearest_first(fits: list[TargetFit], q0: NDArray) -> list[TargetFit]:
    """The fits by distance to q0 (n,) [rad], nearest first; distances within NEAR_TIE of
    the nearest of a run count as equal, the lower seed first."""
    ordered = sorted(fits, key=lambda fit: float(np.linalg.norm(fit.q - q0)))
    out: list[TargetFit] = []
    while ordered:
        nearest = float(np.linalg.norm(ordered[0].q - q0))
        tied = [fit for fit in ordered if float(np.linalg.norm(fit.q - q0)) - nearest < NEAR_TIE]
        out += sorted(tied, key=lambda fit: fit.seed)
        ordered = ordered[len(tied):]  # sorted by distance: the tied ones lead
    return out


def _rank(fit: TargetFit) -> tuple[float, float]:
    return fit.position_residual, fit.orientation_residual or 0.0


def _within(fit: TargetFit, position_tolerance: float, orientation_tolerance: float) -> bool:
    return fit.position_residual <= position_tolerance and (
        fit.orientation_residual is None or fit.orientation_residual <= orientation_tolerance
    )


def deepest_collision(system: Any, environment: Any, q: NDArray) -> Collision | None:
    """The deepest collision of pose q (n,) [rad] with the environment, None when every
    collision sphere is clear (signed distances >= 0)."""
    clearances = urdf_pose_clearances(system, environment, q)
    if clearances is None:  # pragma: no cover - the 3-D distances are part of this package
        return None
    candidates: list[Collision] = []
    obstacles = np.asarray(clearances.obstacles.value)  # (n_pts, n_obs)
    walls = np.asarray(clearances.wall.value)  # (n_pts, n_h)
    for what, values in (("obstacle", obstacles), ("half-space", walls)):
        if values.size and float(np.min(values)) < 0.0:
            sphere, index = np.unravel_index(int(np.argmin(values)), values.shape)
            shape = "plane"
            if what == "obstacle":
                shape = "box" if hasattr(environment.obstacles[index], "size") else "sphere"
            candidates.append(Collision(
                what=what, index=int(index), shape=shape, sphere=int(sphere),
                frame=system.collision[sphere].frame, depth=-float(values[sphere, index]),
            ))
    return max(candidates, key=lambda c: c.depth) if candidates else None


def frame_issue(system: Any, frame: str) -> str | None:
    """Why the URDF cannot place ``frame`` (it has no such frame), or None."""
    frames = description.describe(system.urdf).frames
    if frame in frames:
        return None
    links = [link.name for link in description.describe(system.urdf).links]
    return f"the URDF has no frame {frame!r}; its links: {', '.join(links)}"


def solve_target(
    system: Any,
    environment: Any,
    target: Any,
    q0: Any,
    *,
    position_tolerance: float,
    orientation_tolerance: float,
    given: Any = None,
    environments: Sequence[Any] = (),
) -> TargetOutcome:
    """The planned joint angles that reach ``target`` (module docstring), nearest to q0 (n,)
    [rad], within the tolerances [m, rad], inside the joint limits and clear of the
    environment. ``given`` (n,) [rad]: no search, the outcome of that one pose (its
    residuals; its limits and collisions are the caller's pose checks). ``environments``:
    more environments every solution must clear as well (an uncertain world's covered box:
    the nearest solution clear of all of them is taken)."""
    issue = frame_issue(system, target.frame)
    if issue is not None:
        return TargetOutcome(frame_issue=issue)
    kinematics = _Kinematics(system, target)
    if given is not None:
        fit = kinematics.fit(np.asarray(given, dtype=float), None)
        inside = _within(fit, position_tolerance, orientation_tolerance)
        return TargetOutcome(solution=fit if inside else None, best=fit, seeds=0,
                             reached=int(inside))
    q0 = np.asarray(q0, dtype=float)
    rng = np.random.default_rng(START_SEED)
    starts = [q0, *(rng.uniform(kinematics.lower, kinematics.upper)
                    for _ in range(RANDOM_STARTS))]
    fits = [kinematics.fit(kinematics.descend(start), seed) for seed, start in enumerate(starts)]
    best = min(fits, key=_rank)
    reached = [kinematics.fit(kinematics.toward(fit.q, q0, position_tolerance,
                                                orientation_tolerance), fit.seed)
               for fit in fits if _within(fit, position_tolerance, orientation_tolerance)]
    reached = _nearest_first(reached, q0)
    collision = None
    for fit in reached:
        found = None
        for world, placed in enumerate((environment, *environments)):
            found = deepest_collision(system, placed, fit.q)
            if found is not None:
                found = dataclasses.replace(found, world=world)
                break
        if found is None:
            return TargetOutcome(solution=fit, best=best, seeds=len(starts),
                                 reached=len(reached))
        collision = collision or found  # the nearest to q0's
    return TargetOutcome(best=best, collision=collision, seeds=len(starts),
                         reached=len(reached))
