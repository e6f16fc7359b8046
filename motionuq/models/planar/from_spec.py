"""The planar model and environment of a problem file's `system`, `task` and `environment`.

The problem is read by attribute only (the records of `motionuq.spec`): the model layer
never imports the spec. The nominal arm has every uncertain parameter at its
distribution's mean.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motionuq.dual import Dual
from motionuq.models.base import Clearances
from motionuq.models.planar.environment import Environment
from motionuq.models.planar.family import ArmFamily
from motionuq.models.planar.kinematics import joint_positions
from motionuq.models.planar.model import PlanarModel
from motionuq.uq.distributions import make_distribution


def planar_model(problem: Any) -> PlanarModel:
    """Nominal parameters (each uncertain one at its distribution's mean), uncertain paths."""
    system, task = problem.system, problem.task
    family = ArmFamily(
        lengths=np.array([link.length for link in system.links]),
        masses=np.array([link.mass for link in system.links]),
        com=np.array([link.com for link in system.links]),
        inertia=np.array([link.inertia for link in system.links]),
        payload=float(system.payload_mass),
        gravity=float(system.gravity),
        damping=np.array(system.joint_damping, dtype=float),
        q0=np.array(task.q0, dtype=float),
        qd0=np.array(task.qd0, dtype=float),
        uncertain_paths=problem.uncertainty.paths if problem.is_uncertain else (),
    )
    if not problem.is_uncertain:
        return PlanarModel(family)
    # The nominal arm: every uncertain parameter at its mean.
    means = np.array(
        [
            [
                make_distribution(p.distribution, p.params).mean
                for p in problem.uncertainty.parameters
            ]
        ]
    )
    params, x0 = family.batch(means)
    n = family.n_joints
    return PlanarModel(
        ArmFamily(
            lengths=params.lengths[0],
            masses=params.masses[0],
            com=params.com[0],
            inertia=params.inertia[0],
            payload=float(params.payload[0]),
            gravity=float(params.gravity[0]),
            damping=params.damping[0],
            q0=x0[0, :n],
            qd0=x0[0, n:],
            uncertain_paths=family.uncertain_paths,
        )
    )


def planar_environment(problem: Any) -> Environment:
    """The wall (or none) and the circles of the problem's `environment` section."""
    return _environment(problem.environment)


def planar_pose_clearances(system: Any, environment: Any, q: Any) -> Clearances:
    """Signed distances [m] of one pose q (n,) of the nominal arm (the `system` and
    `environment` sections): wall (n+1,) of the base, the joints and the tip (the base
    too: a pose check wants every point inside), obstacles (n, n_obs) of every link."""
    positions = joint_positions(np.asarray(q, dtype=float), np.asarray(system.lengths))
    geometry = _environment(environment)
    obstacles = geometry.obstacle_distances(positions)
    # wall_distances leaves out the first point (the base, which does not move): give it
    # twice so that the base is checked too.
    wall = geometry.wall_distances(np.concatenate([positions[:1], positions]))
    return Clearances(Dual(wall), Dual(obstacles))


def _environment(env: Any) -> Environment:
    centers = np.array([c.center for c in env.obstacles], dtype=float).reshape(-1, 2)
    radii = np.array([c.radius for c in env.obstacles], dtype=float)
    if env.wall is None:
        return Environment(None, None, centers, radii)
    return Environment(
        np.array(env.wall.point, float), np.array(env.wall.normal, float), centers, radii
    )
