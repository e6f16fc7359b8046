"""The URDF model and environment of a problem file's `system`, `task` and `environment`.

The problem is read by attribute only (the records of `motionuq.spec`): the model layer
never imports the spec. The dynamics (`motionuq.models.urdf.model`) and the 3-D distances
(`motionuq.models.urdf.environment`) are imported inside the functions, so that reading and
checking a problem file needs neither of them to be importable; ``urdf_pose_clearances``
returns None when the distances are not (the spec then skips the start and target pose
checks).

The pose checks place the collision spheres with Pinocchio's forward kinematics of the
whole URDF: the planned joints at q, every locked joint at its value (a continuous joint
as (cos, sin) of its angle); a sphere's centre is its frame's placement applied to its
``center``.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.models.base import ArmModel, Clearances, Environment
from motionuq.models.urdf import description


def urdf_model(problem: Any) -> ArmModel:
    """The robot of a ``kind: urdf`` problem (`motionuq.models.urdf.model`)."""
    from motionuq.models.urdf.model import urdf_model as build  # the dynamics, written apart

    return build(problem)


def urdf_solve_target(system: Any, environment: Any, target: Any, q0: Any, **options: Any) -> Any:
    """The inverse kinematics of a ``task.target`` (`motionuq.models.urdf.ik.solve_target`,
    its keyword options and its `TargetOutcome`)."""
    from motionuq.models.urdf.ik import solve_target  # Pinocchio's kinematics, written apart

    return solve_target(system, environment, target, q0, **options)


def urdf_environment(problem: Any) -> Environment:
    """The half-spaces, spheres and boxes of the problem's `environment` section around the
    robot's collision spheres (`SpatialEnvironment`)."""
    return _environment(problem.system, problem.environment)


def _environment(system: Any, environment: Any) -> Any:
    from motionuq.models.urdf.environment import SpatialEnvironment

    balls = [o for o in environment.obstacles if not hasattr(o, "size")]
    boxes = [o for o in environment.obstacles if hasattr(o, "size")]
    counts = {"ball": 0, "box": 0}
    order = []
    for obstacle in environment.obstacles:  # file index -> ("ball" | "box", k)
        shape = "box" if hasattr(obstacle, "size") else "ball"
        order.append((shape, counts[shape]))
        counts[shape] += 1
    return replace(SpatialEnvironment.create(
        [sphere.radius for sphere in system.collision],
        plane_points=[h.point for h in environment.half_spaces],
        plane_normals=[h.normal for h in environment.half_spaces],
        ball_centers=[b.center for b in balls],
        ball_radii=[b.radius for b in balls],
        box_centers=[b.center for b in boxes],
        box_sizes=[b.size for b in boxes],
        box_rpy=[b.rpy for b in boxes] or None,
    ), file_order=tuple(order))


def configuration(model: Any, system: Any, q: Any) -> NDArray:
    """Pinocchio's configuration vector (model.nq,) of planned joint angles q (n,) [rad] with
    every locked joint at its value."""
    import pinocchio as pin

    values = dict(system.locked)
    values.update(zip(system.joints, np.asarray(q, dtype=float), strict=True))
    config = np.array(pin.neutral(model), dtype=float)
    for name, value in values.items():
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 1:
            config[joint.idx_q] = value
        elif joint.nq == 2:  # continuous: (cos, sin) of the angle
            config[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
    return config


def sphere_centers(system: Any, q: Any) -> NDArray:
    """Centres (n_pts, 3) [m] of the collision spheres of the nominal robot at planned joint
    angles q (n,) [rad]."""
    import pinocchio as pin

    model = description.pinocchio_model(system.urdf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, configuration(model, system, q))
    centers = [
        data.oMf[model.getFrameId(sphere.frame)].act(np.asarray(sphere.center, dtype=float))
        for sphere in system.collision
    ]
    return np.array(centers, dtype=float).reshape(-1, 3)


def urdf_pose_clearances(system: Any, environment: Any, q: Any) -> Clearances | None:
    """Signed distances [m] of one pose q (n,) of the nominal robot's collision spheres:
    wall (n_pts, n_h) to every half-space, obstacles (n_pts, n_obs) to every obstacle in
    the order of the file. None when the 3-D distances are not importable."""
    try:
        geometry = _environment(system, environment)
    except ImportError:
        return None
    wall, obstacles = geometry.point_distances(sphere_centers(system, q))
    n_pts, n_h = len(system.collision), len(environment.half_spaces)
    # SpatialEnvironment puts the balls first, then the boxes: back to the file's order.
    is_box = [hasattr(o, "size") for o in environment.obstacles]
    order = sorted(range(len(is_box)), key=lambda i: is_box[i])  # stable: balls, then boxes
    in_file_order = np.empty_like(obstacles)
    in_file_order[:, order] = obstacles
    return Clearances(Dual(wall.reshape(n_pts, n_h)), Dual(in_file_order))
