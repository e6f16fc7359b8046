"""Checks that span sections, run when the sections they need are valid.

``check_pose``: the start and target poses (task.q0, task.qf with the nominal link
lengths) must clear every obstacle and keep the base, every joint and the tip inside the
wall's half-plane, up to POSE_TOLERANCE [m]; the distances are the model's own
(`pose_clearances` of the kind in
motionuq.models.MODEL_KINDS). For a URDF robot (`check_urdf_pose`) the pose must lie inside
the URDF's joint limits, and every collision sphere must clear the obstacles and stay in
every half-space (skipped when the kind cannot compute the distances, pose_clearances
returning None); its start and target rates (task.qd0, task.qdf) must lie within the
URDF's velocity limits (`check_urdf_rates`); for a planned joint path (formulation:
inverse) the control points the end conditions fix next to the ends, P_1 = q0 + qd0 h/p
and P_{n-2} = qf - qdf h/p, must lie inside the position limits too (`check_path_ends`:
the path's hull rows hold them, and no plan can move them). With uncertain environment
parameters (`check_pose_support`) the poses must clear the environment over the box the
constraints cover (`constraints.coverage`: the support of a bounded input, the central
interval of an unbounded one), checked on a grid of SUPPORT_POSE_POINTS points in all
(corners and the nominal included). ``check_size``: the propagation must fit
in MAX_PROPAGATION_ELEMENTS floats; for a URDF robot it first checks the uncertain
parameters against the robot (`check_urdf_parameters`: a link the planned joints move,
with a mass), the one cross check that load.py runs with the system and the uncertainty
both read.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from motionuq import models
from motionuq.errors import SpecError
from motionuq.spec.readers import Reader, fmt
from motionuq.spec.schema import (
    MAX_PROPAGATION_ELEMENTS,
    Controls,
    Environment,
    System,
    Task,
    Uncertainty,
    UrdfSystem,
    collocation_size,
    environment_with_value,
    propagation_elements,
    total_degree_basis_size,
)
from motionuq.spec.yaml_source import KeyPath
from motionuq.uq.distributions import make_distribution

SUPPORT_POSE_POINTS = 81
"""Environment samples the poses are checked at over the covered box (at least 2 a side)."""
POSE_TOLERANCE = 1e-9
"""Slack [m] of the start/target pose checks (a joint exactly on the wall is inside)."""
LIMIT_TOLERANCE = 1e-12
"""Slack [rad] of the joint-limit checks of q0 and qf (a value on its limit is inside)."""


def check_pose(r: Reader, path: KeyPath, q: tuple[float, ...], system: System | UrdfSystem,
               environment: Environment) -> None:
    """A start or target pose (nominal lengths) must clear the obstacles and the wall."""
    if isinstance(system, UrdfSystem):
        check_urdf_pose(r, path, q, system, environment)
        return
    which = "start" if path[-1] == "q0" else "target"
    clearances = models.kind(system.kind).pose_clearances(system, environment, q)
    clearance = clearances.obstacles.value  # (n, n_obs): distance - radius
    for k, circle in enumerate(environment.obstacles):
        for i in range(system.n_joints):
            if clearance[i, k] < -POSE_TOLERANCE:
                distance = float(clearance[i, k]) + circle.radius
                raise r.error(
                    path,
                    f"the {which} pose has link {i} inside obstacle {k} (distance "
                    f"{fmt(distance)} m from the center < radius {fmt(circle.radius)} m)",
                )
    if environment.wall is not None:
        signed = clearances.wall.value  # (n + 1,): the base, the joints, the tip
        for i, distance in enumerate(signed):
            if distance < -POSE_TOLERANCE:
                joint = ("the tip" if i == system.n_joints
                         else "joint 0 (the base)" if i == 0 else f"joint {i}")
                raise r.error(
                    path,
                    f"the {which} pose has {joint} outside the wall's half-plane "
                    f"({fmt(-distance)} m behind the wall)",
                )


def covered_environments(environment: Environment, uncertainty: Uncertainty | None,
                         coverage: float) -> list[tuple[str, Environment]]:
    """The environments of the box the constraints cover (module docstring), each with its
    sample written out (``path = value, ...``): a grid of about SUPPORT_POSE_POINTS points
    over the environment parameters, their means included; [] when none is uncertain."""
    if uncertainty is None:
        return []
    parameters = [p for p in uncertainty.parameters if models.is_environment_path(p.path)]
    if not parameters:
        return []
    marginals = [make_distribution(p.distribution, p.params) for p in uncertainty.parameters]
    unbounded = sum(not d.is_bounded for d in marginals)
    each = coverage ** (1.0 / unbounded) if unbounded else coverage
    side = max(2, round(SUPPORT_POSE_POINTS ** (1.0 / len(parameters))))
    axes = []
    for parameter in parameters:
        d = make_distribution(parameter.distribution, parameter.params)
        low, high = d.to_physical(np.array(d.standard_box(each)))
        axes.append(sorted({*np.linspace(low, high, side).tolist(), float(d.mean)}))
    covered = []
    for values in itertools.product(*axes):
        moved = environment
        for parameter, value in zip(parameters, values, strict=True):
            moved = environment_with_value(moved, parameter.path, value)
        sample = ", ".join(f"{p.path} = {fmt(v)}" for p, v in zip(parameters, values,
                                                                    strict=True))
        covered.append((sample, moved))
    return covered


def check_pose_support(r: Reader, path: KeyPath, q: tuple[float, ...],
                       system: System | UrdfSystem, environment: Environment,
                       uncertainty: Uncertainty, coverage: float) -> None:
    """A start or target pose must clear an uncertain environment over the box the
    constraints cover (module docstring): the first environment sample at which
    `check_pose` fails is the error, at the pose's key, naming the sample."""
    for sample, moved in covered_environments(environment, uncertainty, coverage):
        try:
            check_pose(r, path, q, system, moved)
        except SpecError as error:
            raise r.error(path, f"{error.message}, with {sample}, inside the box the "
                                f"constraints cover (coverage {fmt(coverage)}): no plan "
                                "can clear it; move the pose or narrow the distribution"
                          ) from None


def check_urdf_pose(r: Reader, path: KeyPath, q: tuple[float, ...], system: UrdfSystem,
                    environment: Environment) -> None:
    """A start or target pose of a URDF robot: inside the joint limits (every joint outside
    is recorded), then every collision sphere clear of the obstacles and inside every
    half-space (the first failure raises)."""
    which = "start" if path[-1] == "q0" else "target"
    outside = False
    for i, (value, (lower, upper)) in enumerate(zip(q, system.position_limits, strict=True)):
        if not lower - LIMIT_TOLERANCE <= value <= upper + LIMIT_TOLERANCE:
            r.note((*path, i), f"{fmt(value)} rad is outside the URDF limits of "
                               f"{system.joints[i]} [{fmt(lower)}, {fmt(upper)}]")
            outside = True
    if outside:
        return
    clearances = models.kind(system.kind).pose_clearances(system, environment, q)
    if clearances is None:  # the kind cannot compute distances (yet): nothing to check
        return
    for k, obstacle in enumerate(environment.obstacles):
        for p, sphere in enumerate(system.collision):
            distance = float(clearances.obstacles.value[p, k])
            if distance < -POSE_TOLERANCE:
                shape = "box" if hasattr(obstacle, "size") else "sphere"
                raise r.error(
                    path,
                    f"the {which} pose has collision sphere {p} (frame {sphere.frame}) "
                    f"inside obstacle {k} (a {shape}; {fmt(-distance)} m of overlap)",
                )
    for h in range(len(environment.half_spaces)):
        for p, sphere in enumerate(system.collision):
            distance = float(clearances.wall.value[p, h])
            if distance < -POSE_TOLERANCE:
                raise r.error(
                    path,
                    f"the {which} pose has collision sphere {p} (frame {sphere.frame}) "
                    f"outside half-space {h} ({fmt(-distance)} m beyond its plane)",
                )


def check_urdf_rates(r: Reader, path: KeyPath, qd: tuple[float, ...],
                     system: System | UrdfSystem) -> None:
    """A start or target rate of a URDF robot (task.qd0, task.qdf) [rad/s]: every joint
    within its URDF velocity limit (each joint beyond is recorded); a limit <= 0 or not
    finite is none, as for the planner's rows (`UrdfModel.joint_limits`). Planar arms have
    none."""
    if not isinstance(system, UrdfSystem):
        return
    for i, (value, limit) in enumerate(zip(qd, system.velocity_limits, strict=False)):
        if not (limit > 0.0 and math.isfinite(limit)):
            continue
        if not abs(value) <= limit + LIMIT_TOLERANCE:
            r.note((*path, i), f"{fmt(value)} rad/s is beyond the URDF velocity limit of "
                               f"{system.joints[i]} ({fmt(limit)} rad/s)")


def check_path_ends(r: Reader, task: Task, controls: Controls, system: System | UrdfSystem
                    ) -> None:
    """A planned joint path (formulation: inverse) of a URDF robot: the control points
    P_1 = q0 + qd0 h/p and P_{n-2} = qf - qdf h/p that the end conditions fix (h = duration /
    (control_points - degree), the clamped spline's knot spacing; `motionuq.nlp.joint_path`)
    inside the URDF's position limits, each joint beyond recorded at task.qd0.I or
    task.qdf.I: the path's convex-hull rows keep them and no plan can move them, so the
    program would be infeasible (an outward rate near a limit). Planar arms have no limits."""
    if not isinstance(system, UrdfSystem):
        return
    lever = task.duration / (controls.control_points - controls.degree) / controls.degree
    ends = (("qd0", "second", task.q0, task.qd0, 1.0), ("qdf", "last but one", task.qf,
                                                        task.qdf, -1.0))  # fmt: skip
    for key, which, q, qd, sign in ends:
        for i, (value, rate, (lower, upper)) in enumerate(
            zip(q, qd, system.position_limits, strict=True)
        ):
            point = value + sign * rate * lever
            if not lower - LIMIT_TOLERANCE <= point <= upper + LIMIT_TOLERANCE:
                end = "q0 + qd0" if sign > 0 else "qf - qdf"
                r.note(("task", key, i),
                       f"the joint path's {which} control point, {end} x {fmt(lever)} s = "
                       f"{fmt(point)} rad, is outside the URDF limits of {system.joints[i]} "
                       f"[{fmt(lower)}, {fmt(upper)}]: the end conditions fix it, so no plan "
                       f"keeps the path inside them; give a slower {key}.{i} or one away from "
                       "the limit, or more control points")


def check_urdf_parameters(r: Reader, system: UrdfSystem, uncertainty: Uncertainty) -> bool:
    """Record every uncertain ``links.NAME.mass`` whose link the planned joints do not move
    or that has no mass in the URDF (the paths' form and joint indices are checked when the
    parameters are read). True when all are fine."""
    parse = models.kind(system.kind).parse_path
    moved = dict(system.link_masses)
    fine = True
    for parameter in uncertainty.parameters:
        if models.is_environment_path(parameter.path):
            continue
        parsed = parse(parameter.path)
        if not parsed.is_link:
            continue
        at = ("uncertainty", "parameters", parameter.path)
        if parsed.link not in moved:
            r.note(at, f"{parsed.link!r} is not a link the planned joints move; valid: "
                       f"{', '.join(moved) or 'none'}")
            fine = False
        elif not moved[parsed.link] > 0.0:
            r.note(at, f"link {parsed.link!r} has no mass in the URDF: there is nothing to "
                       "scale")
            fine = False
    return fine


def check_size(r: Reader, system: System | UrdfSystem, task: Task,
               uncertainty: Uncertainty | None) -> None:
    """Refuse problems whose propagation would exceed MAX_PROPAGATION_ELEMENTS (and, for a
    URDF robot, uncertain link masses it lacks: `check_urdf_parameters`)."""
    if (isinstance(system, UrdfSystem) and uncertainty is not None
            and not check_urdf_parameters(r, system, uncertainty)):
        return
    per_sample = task.time_points * 2 * system.n_joints
    if uncertainty is None:
        if per_sample > MAX_PROPAGATION_ELEMENTS:
            raise r.error(("task", "time_points"), "too many time points: "
                          f"{per_sample:.3g} state values > {MAX_PROPAGATION_ELEMENTS:.3g}")
        return
    n_p = uncertainty.n_parameters
    factor = uncertainty.collocation.factor

    def elements(order: int) -> int:
        return propagation_elements(n_p, order, factor, task.time_points, system.n_joints)

    if elements(uncertainty.order) <= MAX_PROPAGATION_ELEMENTS:
        return
    n_b = total_degree_basis_size(n_p, uncertainty.order)
    # elements() grows with the order: bisect for the highest order that fits.
    low, high = -1, uncertainty.order  # elements(high) is too large
    while high - low > 1:
        middle = (low + high) // 2
        if elements(middle) <= MAX_PROPAGATION_ELEMENTS:
            low = middle
        else:
            high = middle
    hint = (f"lower uncertainty.order to {low} or less" if low >= 0
            else "use fewer uncertain parameters, time points or a smaller factor")
    raise r.error(
        ("uncertainty", "order"),
        f"basis too large: n_b = {n_b:.4g} terms x n_cp = "
        f"{collocation_size(n_b, factor):.4g} points x {task.time_points} time "
        f"points x {2 * system.n_joints} states = {elements(uncertainty.order):.3g} values "
        f"> {MAX_PROPAGATION_ELEMENTS:.3g}; {hint}",
    )
