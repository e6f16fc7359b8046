"""``task.target``: a Cartesian target resolved to the final joint angles ``task.qf``.

Run by load.py once the system, the task and the environment are read: the kind's inverse
kinematics (``solve_target`` of its row in motionuq.models.MODEL_KINDS; for a URDF robot
`motionuq.models.urdf.ik`) searches the joint angles that reach the target within
TARGET_POSITION_TOLERANCE [m] and TARGET_ORIENTATION_TOLERANCE [rad], inside the joint
limits and with every collision sphere clear, nearest to q0. A ``target.qf`` given in the
file (the resolved dump writes it, so that a problem reloads to the same qf without a
search) is checked against the target instead. Errors at ``task.target``: no start
reaches it (with the best residual), or every joint solution that reaches it collides
(naming the obstacle or half-space); at ``task.target.frame``: no such frame; at
``task.target.qf``: the given angles miss the target. The target pose's limits and
clearances are then checked as a given qf's are (`crosschecks.check_pose`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

from motionuq import models
from motionuq.spec.readers import Reader, fmt
from motionuq.spec.schema import (
    TARGET_ORIENTATION_TOLERANCE,
    TARGET_POSITION_TOLERANCE,
    Environment,
    TargetResolution,
    Task,
    UrdfSystem,
)
from motionuq.spec.yaml_source import KeyPath

TARGET: KeyPath = ("task", "target")


def target_pose_path(task: Task) -> KeyPath:
    """The key path the target pose's checks report at: ``task.qf``, or for a target its
    ``qf`` when the file gives it, else the target."""
    if task.target is None:
        return ("task", "qf")
    return (*TARGET, "qf") if task.resolution is not None and task.resolution.seed is None \
        else TARGET


def _residuals(fit: Any) -> str:
    """A fit's residuals in a message (the kind's record, read by attribute)."""
    text = f"{fmt(fit.position_residual)} m"
    orientation = fit.orientation_residual
    return text if orientation is None else f"{text} and {fmt(orientation)} rad"


def _tolerances(orientation: bool) -> str:
    text = f"{fmt(TARGET_POSITION_TOLERANCE)} m"
    return f"{text} and {fmt(TARGET_ORIENTATION_TOLERANCE)} rad" if orientation else text


def resolve_target(r: Reader, task: Task, system: UrdfSystem, environment: Environment,
                   covered: Sequence[tuple[str, Environment]] = ()) -> Task:
    """``task`` with ``qf`` resolved from its target (frame filled in) and its
    ``resolution``; raises the located SpecError when there is none. ``covered``: the
    environments of an uncertain world's covered box with their samples written out
    (`crosschecks.covered_environments`), which the solution clears too."""
    target = task.target
    assert target is not None
    kind = models.kind(system.kind)
    if kind.solve_target is None:  # pragma: no cover - read_task refuses a planar target
        raise r.error(TARGET, f"system.kind {system.kind} has no inverse kinematics")
    target = dataclasses.replace(target, frame=target.frame or system.end_effector.frame)
    given = task.qf
    outcome = kind.solve_target(
        system, environment, target, task.q0,
        position_tolerance=TARGET_POSITION_TOLERANCE,
        orientation_tolerance=TARGET_ORIENTATION_TOLERANCE, given=given,
        environments=tuple(moved for _, moved in covered),
    )
    if outcome.frame_issue is not None:
        raise r.error((*TARGET, "frame"), outcome.frame_issue)
    wanted = _tolerances(target.orientation is not None)
    fit = outcome.solution
    if given is not None and fit is None:
        raise r.error((*TARGET, "qf"), f"these joint angles miss the target by "
                                       f"{_residuals(outcome.best)} (at most {wanted}); "
                                       "leave target.qf out to search for them")
    if fit is None and outcome.collision is not None:
        hit = outcome.collision
        where = (f"inside obstacle {hit.index} (a {hit.shape}; {fmt(hit.depth)} m of overlap)"
                 if hit.what == "obstacle"
                 else f"outside half-space {hit.index} ({fmt(hit.depth)} m beyond its plane)")
        if hit.world:
            where += (f", with {covered[hit.world - 1][0]}, inside the box the constraints "
                      "cover")
        raise r.error(TARGET, f"the target is reached only in collision: each of the "
                              f"{outcome.reached} joint solutions found (of {outcome.seeds} "
                              f"starts) has a collision sphere in the environment; the "
                              f"nearest to q0 has collision sphere {hit.sphere} (frame "
                              f"{hit.frame}) {where}")
    if fit is None:
        best = outcome.best
        raise r.error(TARGET, f"no joint angles within the URDF limits reach the target: the "
                              f"best of {outcome.seeds} starts of the inverse kinematics (seed "
                              f"{best.seed}) ends {_residuals(best)} from it (at most "
                              f"{wanted})")
    resolution = TargetResolution(
        position_residual=float(fit.position_residual),
        orientation_residual=None if fit.orientation_residual is None
        else float(fit.orientation_residual),
        seed=fit.seed, seeds=int(outcome.seeds),
    )
    qf = tuple(float(value) for value in fit.q)
    return dataclasses.replace(task, qf=qf, target=target, resolution=resolution)
