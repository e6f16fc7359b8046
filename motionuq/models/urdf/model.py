"""A spatial robot from a URDF behind the model interface (`motionuq.models.base`).

`UrdfModel` wraps the family of robots (`RobotFamily`: the reduced Pinocchio model of the
planned chain, its nominal parameters and uncertain paths); `systems(theta)` realises one
robot per sample as a `UrdfSystems` (`motionuq.models.urdf.dynamics`). The workspace is
3-D (z up); the geometry points are the collision-sphere centres, the tip is the
end-effector point (a frame plus an offset).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from motionuq.models.base import JointLimits
from motionuq.models.urdf.dynamics import UrdfSystems
from motionuq.models.urdf.robot import Robot, RobotFamily, RobotSpec, build_robot
from motionuq.uq.distributions import make_distribution


@dataclass(frozen=True, eq=False)
class UrdfModel:
    """The family of spatial robots behind the `ArmModel` interface."""

    family: RobotFamily

    @classmethod
    def from_spec(
        cls,
        spec: RobotSpec,
        q0: ArrayLike,
        qd0: ArrayLike | None = None,
        uncertain_paths: tuple[str, ...] = (),
    ) -> UrdfModel:
        """Build the robot of a spec with its nominal initial state q0, qd0 (n,) [rad,
        rad/s] (qd0 None: at rest) and uncertain paths (ValueError for a bad input)."""
        robot = build_robot(spec)
        qd0 = np.zeros(robot.n_joints) if qd0 is None else qd0
        return cls(RobotFamily(robot, np.asarray(q0), np.asarray(qd0), tuple(uncertain_paths)))

    @property
    def robot(self) -> Robot:
        return self.family.robot

    @property
    def n_joints(self) -> int:
        return self.family.n_joints

    @property
    def n_dim(self) -> int:
        return 3

    @property
    def uncertain_paths(self) -> tuple[str, ...]:
        return self.family.uncertain_paths

    @property
    def q0(self) -> NDArray:
        """Nominal initial joint angles (n,) [rad]."""
        return self.family.nominal_x0[: self.n_joints]

    @property
    def qd0(self) -> NDArray:
        """Nominal initial joint rates (n,) [rad/s]."""
        return self.family.nominal_x0[self.n_joints :]

    @cached_property
    def reach(self) -> float:
        """The chain's length [m]: the distances from each planned joint to the next and
        from the last to the end-effector point (configuration-independent: each is fixed
        in the frame of the joint before it)."""
        chain = self.robot.chain
        between = float(np.sum(np.linalg.norm(chain.translation[1:], axis=1)))
        tip_joint = int(chain.carrier[-1])
        beyond = float(np.linalg.norm(chain.local[-1])) if tip_joint > 0 else 0.0
        return between + beyond

    @property
    def geometry_is_uncertain(self) -> bool:
        """No uncertain path moves the geometry at given joint angles (masses, the payload,
        damping and the start state only; link lengths are the URDF's)."""
        return False

    @property
    def radii(self) -> NDArray:
        """Collision-sphere radii (n_pts,) [m], in the order of the geometry points."""
        return self.robot.radii

    @cached_property
    def _limits(self) -> dict[str, NDArray]:
        return self.robot.joint_limits()

    @property
    def lower_position_limits(self) -> NDArray:
        """The URDF's lower position limits of the planned joints (n,) [rad]."""
        return self._limits["lower"]

    @property
    def upper_position_limits(self) -> NDArray:
        """The URDF's upper position limits of the planned joints (n,) [rad]."""
        return self._limits["upper"]

    @property
    def velocity_limits(self) -> NDArray:
        """The URDF's velocity limits of the planned joints (n,) [rad/s]."""
        return self._limits["velocity"]

    @property
    def effort_limits(self) -> NDArray:
        """The URDF's effort (torque) limits of the planned joints (n,) [N m]."""
        return self._limits["effort"]

    @cached_property
    def joint_limits(self) -> JointLimits:
        """The URDF's position and velocity limits of the planned joints (n,) [rad, rad/s]:
        a limit that is not finite, or a velocity limit <= 0 (URDF: not given), is none
        (+-inf)."""
        lower = np.asarray(self.lower_position_limits, dtype=float)
        upper = np.asarray(self.upper_position_limits, dtype=float)
        velocity = np.asarray(self.velocity_limits, dtype=float)
        huge = 1e300  # Pinocchio's "no limit" may be the largest double
        return JointLimits(
            lower=np.where(np.isfinite(lower) & (lower > -huge), lower, -np.inf),
            upper=np.where(np.isfinite(upper) & (upper < huge), upper, np.inf),
            velocity=np.where(np.isfinite(velocity) & (velocity > 0) & (velocity < huge),
                              velocity, np.inf),
        )

    def joint_origins(self, q: NDArray) -> NDArray:
        """The origins of the planned joints, base to tip, then the end-effector point,
        (..., n + 1, 3) [m], of the robot at joint angles q (..., n) [rad] (the chain's
        forward kinematics; the kinematics is the same for every sample)."""
        chain = self.robot.chain
        n = self.n_joints
        origins = replace(
            chain,
            carrier=np.concatenate([np.arange(1, n + 1), chain.carrier[-1:]]),
            local=np.concatenate([np.zeros((n, 3)), chain.local[-1:]]),
        )
        located, _ = origins.locate(np.asarray(q, dtype=float))
        return located

    def tip_at(self, q: NDArray) -> NDArray:
        """The nominal robot's end-effector point (..., 3) [m] at joint angles q (..., n)."""
        located, _ = self.robot.chain.locate(np.asarray(q, dtype=float))
        return located[..., -1, :]

    def systems(self, theta: NDArray) -> UrdfSystems:
        return UrdfSystems(self.robot, self.family.batch(theta))

    def nominal(self) -> UrdfSystems:
        return UrdfSystems(self.robot, self.family.nominal())


def robot_spec(system: Any) -> RobotSpec:
    """The `RobotSpec` of a problem's ``kind: urdf`` system (read by attribute: a
    `motionuq.spec.schema.UrdfSystem`)."""
    payload = system.payload
    return RobotSpec(
        urdf=system.urdf,
        joints=tuple(system.joints),
        end_effector_frame=system.end_effector.frame,
        end_effector_offset=np.asarray(system.end_effector.offset, dtype=float),
        locked=dict(system.locked),
        gravity=np.asarray(system.gravity, dtype=float),
        payload_mass=float(payload.mass),
        payload_com=np.asarray(payload.com, dtype=float),
        payload_frame=payload.frame or system.end_effector.frame,
        payload_inertia=None if payload.inertia is None else np.asarray(payload.inertia, float),
        joint_damping=np.asarray(system.joint_damping, dtype=float),
        collision=tuple(
            (sphere.frame, np.asarray(sphere.center, dtype=float), float(sphere.radius))
            for sphere in system.collision
        ),
    )


def urdf_model(problem: Any) -> UrdfModel:
    """The robot family of a ``kind: urdf`` problem (its `system`, `task` and
    `uncertainty`); the nominal robot has every uncertain parameter at its distribution's
    mean, as the planar kind's."""
    task = problem.task
    robot = build_robot(robot_spec(problem.system))
    if not problem.is_uncertain:
        return UrdfModel(RobotFamily(robot, np.asarray(task.q0), np.asarray(task.qd0)))
    parameters = problem.uncertainty.parameters
    means = np.array([make_distribution(p.distribution, p.params).mean for p in parameters])
    family = RobotFamily(
        robot,
        np.asarray(task.q0),
        np.asarray(task.qd0),
        tuple(problem.uncertainty.paths),
        nominal_theta=means,
    )
    return UrdfModel(family)
