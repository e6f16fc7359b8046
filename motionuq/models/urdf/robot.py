"""The planned chain of a URDF robot as a reduced Pinocchio model, and its uncertain family.

`RobotSpec` is what a problem says about the robot (plain data); `build_robot` turns it
into a `Robot`: the reduced `pin.Model` that keeps only the planned joints (every other
joint locked at its given value, `pin.buildReducedModel`), with the payload attached,
the problem's gravity set and Pinocchio's own joint damping and friction zeroed (motionuq
applies the problem's damping itself); and the fixed kinematics of the chain (`Chain`)
that places the collision-sphere centres and the end-effector point in numpy, vectorised
over any batch of poses.

Inertias as dynamic parameters. A rigid body's inertia about a joint's origin is linear in
its 10 dynamic parameters pi = (m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) (Pinocchio's
`toDynamicParameters`, rotational inertia about the joint origin), and the inertia a
joint carries is the sum of those of the links welded to it. So every URDF link's own
contribution pi_L (its <inertial>, moved into the frame of the planned joint it rides
on) is kept, and a sample sets joint j's body to

    pi_j = pi_j(URDF) + sum_{L on j} (k_L - 1) pi_L + pi_payload      (k_L = m_L / m_L,nominal)

(`links.NAME.mass` scales the link's mass and rotational inertia together, its centre of
mass unchanged); the payload is a point mass (plus an optional 3x3 inertia about its
centre of mass, in the payload frame's axes, held fixed when the mass varies) at `com` in
its frame.

Uncertain parameter paths (`parse_path`): ``payload.mass``, ``payload.com.I`` (I = 0, 1,
2, the payload frame's axes), ``links.NAME.mass`` (NAME a URDF link moving with the
planned joints), ``joint_damping.I``, ``q0.I``, ``qd0.I`` (I a planned joint, 0 at the
base). Units: kg, m, N m s/rad, rad, rad/s.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numba import njit
from numpy.typing import ArrayLike, NDArray

REVOLUTE_JOINTS = frozenset(
    {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
)
"""Pinocchio joint models a planned joint may be (revolute, one coordinate, nq = nv = 1)."""


# ---------------------------------------------------------------------------- the problem's data


def _vector(value: ArrayLike, size: int, what: str) -> NDArray:
    array = np.array(value, dtype=float)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be {size} finite numbers, got {value!r}")
    return array


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """What a problem says about a spatial robot (SI units, frames by URDF name).

    urdf: the URDF file; joints: the planned joints, base to tip (n,); locked: {joint:
    value} for the others (omitted ones at 0); end_effector_frame + end_effector_offset
    (3,): the tip point, in that frame; gravity (3,) [m/s^2] in the world; payload_mass
    [kg] at payload_com (3,) in payload_frame (None: no payload), with payload_inertia
    (3, 3) [kg m^2] about its centre of mass or None (a point mass); joint_damping (n,)
    [N m s/rad] (None: 0); collision: spheres (frame, centre (3,) in the frame, radius).
    """

    urdf: str | Path
    joints: tuple[str, ...]
    end_effector_frame: str
    end_effector_offset: NDArray = field(default_factory=lambda: np.zeros(3))
    locked: Mapping[str, float] = field(default_factory=dict)
    gravity: NDArray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    payload_mass: float = 0.0
    payload_com: NDArray = field(default_factory=lambda: np.zeros(3))
    payload_frame: str | None = None
    payload_inertia: NDArray | None = None
    joint_damping: NDArray | None = None
    collision: tuple[tuple[str, NDArray, float], ...] = ()

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        if not joints:
            raise ValueError("at least one planned joint is needed")
        if len(set(joints)) != len(joints):
            raise ValueError(f"a planned joint is named twice: {list(joints)}")
        set_ = object.__setattr__
        set_(self, "joints", joints)
        set_(self, "locked", {str(k): float(v) for k, v in dict(self.locked).items()})
        set_(self, "end_effector_offset", _vector(self.end_effector_offset, 3, "offset"))
        set_(self, "gravity", _vector(self.gravity, 3, "gravity"))
        set_(self, "payload_com", _vector(self.payload_com, 3, "payload com"))
        if not np.isfinite(self.payload_mass) or self.payload_mass < 0:
            raise ValueError(f"payload mass must be >= 0, got {self.payload_mass!r}")
        set_(self, "payload_mass", float(self.payload_mass))
        if self.payload_inertia is not None:
            inertia = np.array(self.payload_inertia, dtype=float)
            if inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, atol=0):
                raise ValueError("payload inertia must be a symmetric 3x3 matrix")
            set_(self, "payload_inertia", inertia)
        n = len(joints)
        damping = np.zeros(n) if self.joint_damping is None else self.joint_damping
        set_(self, "joint_damping", _vector(damping, n, "joint damping"))
        spheres = []
        for frame, centre, radius in self.collision:
            if not radius >= 0:
                raise ValueError(f"a collision sphere radius must be >= 0, got {radius!r}")
            spheres.append((str(frame), _vector(centre, 3, "sphere centre"), float(radius)))
        set_(self, "collision", tuple(spheres))

    @property
    def n_joints(self) -> int:
        return len(self.joints)


# ---------------------------------------------------------------------------- uncertain paths

_VALID_PATHS = (
    "valid paths: payload.mass, payload.com.I (I = 0, 1, 2), links.NAME.mass, "
    "joint_damping.I, q0.I, qd0.I"
)
_JOINT_KEYS = ("joint_damping", "q0", "qd0")


@dataclass(frozen=True)
class UrdfPath:
    """A parsed path. key: ``payload_mass``, ``payload_com``, ``link_mass``,
    ``joint_damping``, ``q0`` or ``qd0``; index: the payload com axis or the planned joint
    (None otherwise); link: the URDF link of ``links.NAME.mass`` (None otherwise)."""

    key: str
    index: int | None = None
    link: str | None = None


def _index(text: str, path: str) -> int:
    if not text.isdecimal() or not text.isascii():
        raise ValueError(f"not a parameter path: {path!r}; {_VALID_PATHS}")
    if str(int(text)) != text:
        raise ValueError(f"write the index of {path!r} without leading zeros")
    return int(text)


def parse_path(path: str) -> UrdfPath:
    """``payload.mass`` -> UrdfPath("payload_mass"); ``payload.com.2`` -> ("payload_com",
    2); ``links.panda_link7.mass`` -> ("link_mass", link="panda_link7"); ``q0.3`` -> ("q0",
    3). ValueError naming the valid forms otherwise. Joint index ranges and link names are
    checked against the robot by `RobotFamily`."""
    parts = path.split(".")
    head = parts[0]
    if head == "payload":
        if parts[1:] == ["mass"]:
            return UrdfPath("payload_mass")
        if len(parts) == 3 and parts[1] == "com":
            axis = _index(parts[2], path)
            if axis > 2:
                raise ValueError(f"{path!r}: the payload com has axes 0, 1, 2; {_VALID_PATHS}")
            return UrdfPath("payload_com", axis)
    elif head == "links":
        # A link name may itself contain dots: NAME is everything between.
        if len(parts) >= 3 and parts[-1] == "mass" and all(parts[1:-1]):
            return UrdfPath("link_mass", link=".".join(parts[1:-1]))
        if len(parts) >= 3 and all(parts[1:-1]):
            raise ValueError(f"links have only the parameter 'mass' ({path!r}); {_VALID_PATHS}")
    elif head in _JOINT_KEYS and len(parts) == 2:
        return UrdfPath(head, _index(parts[1], path))
    raise ValueError(f"not a parameter path: {path!r}; {_VALID_PATHS}")


# ---------------------------------------------------------------------------- kinematics


@dataclass(frozen=True, eq=False)
class Chain:
    """Forward kinematics of a serial chain of revolute joints, vectorised over poses.

    Joint i (ids 1..n from the base; 0 is the world, R_0 = I, o_0 = 0) sits at placement
    (rotation P_i (3, 3), translation p_i (3,)) in the frame of joint i - 1 and turns
    about the unit axis a_i (3,) of its own frame: its world pose is
    R_i = R_(i-1) P_i Rot(a_i, q_i), o_i = o_(i-1) + R_(i-1) p_i. Points fixed to joints:
    `carrier` (k,) the joint id carrying each (0: fixed in the world) and `local` (k, 3)
    the point in that joint's frame, x = o_j + R_j local. The Jacobian of a point carried
    by joint j is dx/dq_i = (R_i a_i) x (x - o_i) for i = 1..j, 0 beyond.
    """

    rotation: NDArray  # (n, 3, 3)
    translation: NDArray  # (n, 3)
    axis: NDArray  # (n, 3), unit
    carrier: NDArray  # (k,) int
    local: NDArray  # (k, 3)

    @property
    def n_joints(self) -> int:
        return self.axis.shape[0]

    def _poses(self, q: NDArray) -> tuple[NDArray, NDArray]:
        """World rotations (N, n + 1, 3, 3) and origins (N, n + 1, 3) of the world frame
        and every joint at the poses q (N, n)."""
        n_poses, n = q.shape
        rotations = np.empty((n_poses, n + 1, 3, 3))
        origins = np.empty((n_poses, n + 1, 3))
        rotations[:, 0] = np.eye(3)
        origins[:, 0] = 0.0
        sin, cos = np.sin(q), np.cos(q)
        for i in range(n):
            parent = rotations[:, i]
            a = self.axis[i]
            k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
            # Rodrigues: Rot = I + sin K + (1 - cos) K^2; each product one (N*3, 3) gemm.
            placed = (parent.reshape(-1, 3) @ self.rotation[i]).reshape(n_poses, 3, 3)
            flat = placed.reshape(-1, 3)
            turned = placed + sin[:, i, None, None] * (flat @ k).reshape(n_poses, 3, 3)
            turned += (1.0 - cos[:, i, None, None]) * (flat @ (k @ k)).reshape(n_poses, 3, 3)
            rotations[:, i + 1] = turned
            origins[:, i + 1] = origins[:, i] + parent @ self.translation[i]
        return rotations, origins

    def locate(self, q: NDArray, jacobian: bool = False) -> tuple[NDArray, NDArray | None]:
        """The points (..., k, 3) [m] at joint angles q (..., n), and with jacobian their
        Jacobians (..., k, 3, n) [m/rad] (else None)."""
        q = np.asarray(q, dtype=float)
        lead = q.shape[:-1]
        rotations, origins = self._poses(q.reshape(-1, self.n_joints))
        points = self._points(rotations, origins)
        if not jacobian:
            return points.reshape(*lead, -1, 3), None
        # World axes w_i = R_i a_i (N, n, 3) and lever arms x - o_i (N, k, n, 3).
        axes = np.einsum("pnij,nj->pni", rotations[:, 1:], self.axis)
        lever = points[:, :, None, :] - origins[:, None, 1:, :]
        columns = np.cross(axes[:, None, :, :], lever)  # (N, k, n, 3)
        moves = np.arange(1, self.n_joints + 1)[None, :] <= self.carrier[:, None]  # (k, n)
        columns *= moves[None, :, :, None]
        jac = np.swapaxes(columns, -1, -2)
        return points.reshape(*lead, -1, 3), jac.reshape(*lead, -1, 3, self.n_joints)


    def locate_dual(self, q: NDArray, dq: NDArray) -> tuple[NDArray, NDArray]:
        """The points (..., k, 3) [m] at joint angles q (..., n) and their tangents (..., k,
        3, n_dir) along the joint-angle tangents dq (..., n, n_dir): the points exactly as
        `locate` places them, the tangents as the Jacobian times dq, summed by joints
        (`_point_tangents`) instead of forming the Jacobian."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        lead, n = q.shape[:-1], self.n_joints
        n_dir = dq.shape[-1]
        rotations, origins = self._poses(q.reshape(-1, n))
        points = self._points(rotations, origins)
        tangent = np.empty((*points.shape, n_dir))
        _point_tangents(rotations, origins, self.axis, self.carrier, points,
                        dq.reshape(-1, n, n_dir), tangent)  # fmt: skip
        return points.reshape(*lead, -1, 3), tangent.reshape(*lead, -1, 3, n_dir)

    def _points(self, rotations: NDArray, origins: NDArray) -> NDArray:
        """The points (N, k, 3) of world rotations and origins (`_poses`)."""
        frames_r = rotations[:, self.carrier]  # (N, k, 3, 3)
        return origins[:, self.carrier] + np.einsum("pkij,kj->pki", frames_r, self.local)

@njit(cache=True)
def _point_tangents(rotations, origins, axis, carrier, points, dq, out):
    """out (N, k, 3, n_dir): the tangents of the points (N, k, 3) along dq (N, n, n_dir).

    With the world axes w_i = R_i a_i and origins o_i of the joints (rotations (N, n + 1,
    3, 3), origins (N, n + 1, 3) from `Chain._poses`), a point x carried by joint j moves
    by dx = sum_{i <= j} w_i x (x - o_i) dq_i = W_j x x - T_j, W_j = sum_{i <= j} w_i dq_i,
    T_j = sum_{i <= j} (w_i x o_i) dq_i (3, n_dir) accumulated once per pose for all the
    points (carrier 0, the world: W_0 = T_0 = 0)."""
    n_poses, k = points.shape[0], points.shape[1]
    n = axis.shape[0]
    n_dir = dq.shape[2]
    turn = np.zeros((n + 1, 3, n_dir))
    shift = np.zeros((n + 1, 3, n_dir))
    w = np.empty(3)
    m = np.empty(3)
    for p in range(n_poses):
        for i in range(1, n + 1):
            rotation = rotations[p, i]
            o = origins[p, i]
            a = axis[i - 1]
            for c in range(3):
                w[c] = rotation[c, 0] * a[0] + rotation[c, 1] * a[1] + rotation[c, 2] * a[2]
            m[0] = w[1] * o[2] - w[2] * o[1]
            m[1] = w[2] * o[0] - w[0] * o[2]
            m[2] = w[0] * o[1] - w[1] * o[0]
            rate = dq[p, i - 1]
            for c in range(3):
                for d in range(n_dir):
                    turn[i, c, d] = turn[i - 1, c, d] + w[c] * rate[d]
                    shift[i, c, d] = shift[i - 1, c, d] + m[c] * rate[d]
        for j in range(k):
            joint = carrier[j]
            x = points[p, j]
            wj, tj = turn[joint], shift[joint]
            target = out[p, j]
            for d in range(n_dir):
                target[0, d] = wj[1, d] * x[2] - wj[2, d] * x[1] - tj[0, d]
                target[1, d] = wj[2, d] * x[0] - wj[0, d] * x[2] - tj[1, d]
                target[2, d] = wj[0, d] * x[1] - wj[1, d] * x[0] - tj[2, d]


# ---------------------------------------------------------------------------- the robot


def _urdf_link_inertias(urdf: Path) -> dict[str, pin.Inertia]:
    """Every URDF link's own inertia in its link frame (a link without <inertial>: none)."""
    root = ET.parse(urdf).getroot()
    out = {}
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        origin = inertial.find("origin")
        xyz = np.zeros(3)
        rpy = np.zeros(3)
        if origin is not None:
            xyz = np.array(origin.get("xyz", "0 0 0").split(), dtype=float)
            rpy = np.array(origin.get("rpy", "0 0 0").split(), dtype=float)
        mass_tag = inertial.find("mass")
        mass = float(mass_tag.get("value", "0")) if mass_tag is not None else 0.0
        tensor = inertial.find("inertia")
        values = {k: 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        if tensor is not None:
            values.update({k: float(tensor.get(k, "0")) for k in values})
        inertia = np.array(
            [
                [values["ixx"], values["ixy"], values["ixz"]],
                [values["ixy"], values["iyy"], values["iyz"]],
                [values["ixz"], values["iyz"], values["izz"]],
            ]
        )
        turn = pin.rpy.rpyToMatrix(*rpy)
        out[link.get("name")] = pin.Inertia(mass, xyz, turn @ inertia @ turn.T)
    return out


def _reference_configuration(full: pin.Model, locked: Mapping[str, float]) -> NDArray:
    """The full model's configuration with every locked joint at its value (others 0)."""
    q_ref = pin.neutral(full)
    for name, value in locked.items():
        if not full.existJointName(name):
            raise ValueError(f"no joint {name!r} to lock in the URDF")
        joint = full.joints[full.getJointId(name)]
        if joint.nq == 1:
            q_ref[joint.idx_q] = value
        elif joint.nq == 2 and joint.nv == 1:  # a continuous joint: (cos, sin)
            q_ref[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            raise ValueError(f"joint {name!r} ({joint.shortname()}) cannot be locked at a value")
    return q_ref


@dataclass(frozen=True, eq=False)
class Robot:
    """The planned chain: the reduced model (nominal payload attached), the pieces its
    sample models are assembled from, and its kinematics.

    model: the reduced `pin.Model` (n planned joints, ids 1..n); body_parameters (n, 10):
    each planned joint's body from the URDF, payload excluded; link_parameters: {link:
    (joint id 1..n, (10,) in that joint's frame)} of every link moving with the chain;
    link_masses: {link: nominal mass [kg]}; payload_joint: the joint id carrying the
    payload (None: no payload); payload_placement: the payload frame in that joint's frame;
    chain: kinematics of the collision-sphere centres (first n_pts points) and the tip
    (the last point); radii (n_pts,) [m].
    """

    spec: RobotSpec
    model: pin.Model
    body_parameters: NDArray
    link_parameters: dict[str, tuple[int, NDArray]]
    link_masses: dict[str, float]
    payload_joint: int | None
    payload_placement: pin.SE3
    chain: Chain
    radii: NDArray

    @property
    def n_joints(self) -> int:
        return self.model.nv

    @property
    def n_points(self) -> int:
        """Collision spheres (geometry points)."""
        return len(self.radii)

    def payload_parameters(
        self, mass: float, com: NDArray, inertia: NDArray | None = None
    ) -> NDArray:
        """The payload's dynamic parameters (10,) in its joint's frame: mass [kg] at com (3,)
        in the payload frame, with inertia (3, 3) about its centre of mass (None: a point)."""
        placement = self.payload_placement
        lever = placement.translation + placement.rotation @ np.asarray(com, dtype=float)
        turn = placement.rotation
        rotational = np.zeros((3, 3)) if inertia is None else turn @ inertia @ turn.T
        return pin.Inertia(float(mass), lever, rotational).toDynamicParameters()

    def model_with(
        self,
        payload_mass: float,
        payload_com: NDArray,
        link_scales: Mapping[str, float] | None = None,
    ) -> pin.Model:
        """A copy of the reduced model with this payload and links scaled by mass factors
        {link: m / m_nominal}: each planned joint's body set to pi_j (module docstring)."""
        model = pin.Model(self.model)
        parameters = self.body_parameters.copy()
        for link, scale in (link_scales or {}).items():
            joint, link_pi = self.link_parameters[link]
            parameters[joint - 1] += (scale - 1.0) * link_pi
        if self.payload_joint is not None:
            parameters[self.payload_joint - 1] += self.payload_parameters(
                payload_mass, payload_com, self.spec.payload_inertia
            )
        for joint in range(1, self.n_joints + 1):
            model.inertias[joint] = pin.Inertia.FromDynamicParameters(parameters[joint - 1])
        return model

    def joint_limits(self) -> dict[str, NDArray]:
        """The URDF's limits of the planned joints, each (n,): lower, upper [rad],
        velocity [rad/s], effort [N m]."""
        return {
            "lower": np.array(self.model.lowerPositionLimit, dtype=float),
            "upper": np.array(self.model.upperPositionLimit, dtype=float),
            "velocity": np.array(self.model.velocityLimit, dtype=float),
            "effort": np.array(self.model.effortLimit, dtype=float),
        }


def _frame(model: pin.Model, name: str, what: str) -> pin.Frame:
    if not model.existFrame(name):
        raise ValueError(f"{what}: no frame {name!r} on the planned chain of the URDF")
    return model.frames[model.getFrameId(name)]


def _chain(model: pin.Model, carried: Sequence[tuple[int, NDArray]]) -> Chain:
    """The kinematics of the reduced model, carrying the points (joint id, local point)."""
    n = model.nv
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    axes = np.empty((n, 3))
    for joint in range(1, n + 1):
        # The motion subspace of a revolute joint in its own frame is (0, a).
        local = pin.getJointJacobian(model, data, joint, pin.ReferenceFrame.LOCAL)
        axes[joint - 1] = local[3:, joint - 1]
    placements = [model.jointPlacements[j] for j in range(1, n + 1)]
    return Chain(
        rotation=np.array([p.rotation for p in placements]),
        translation=np.array([p.translation for p in placements]),
        axis=axes / np.linalg.norm(axes, axis=1, keepdims=True),
        carrier=np.array([joint for joint, _ in carried], dtype=int),
        local=np.array([point for _, point in carried], dtype=float).reshape(-1, 3),
    )


def build_robot(spec: RobotSpec) -> Robot:
    """The reduced model of the planned chain with the payload and gravity (ValueError for
    a missing file, joint or frame, a planned joint that is not revolute with one
    coordinate, or planned joints that are not one chain from the base to the tip)."""
    urdf = Path(spec.urdf)
    if not urdf.is_file():
        raise ValueError(f"no URDF file {str(urdf)!r}")
    try:
        full = pin.buildModelFromUrdf(str(urdf))
        link_inertias = _urdf_link_inertias(urdf)
    except (ValueError, RuntimeError, ET.ParseError) as error:
        raise ValueError(f"cannot read the URDF {str(urdf)!r}: {error}") from None
    for name in spec.joints:
        if not full.existJointName(name):
            raise ValueError(f"no joint {name!r} in the URDF")
        joint = full.joints[full.getJointId(name)]
        if joint.shortname() not in REVOLUTE_JOINTS or joint.nq != 1 or joint.nv != 1:
            raise ValueError(
                f"planned joint {name!r} is {joint.shortname()} (nq = {joint.nq}); only "
                "revolute joints with one coordinate can be planned"
            )
    overlap = set(spec.locked) & set(spec.joints)
    if overlap:
        raise ValueError(f"joints both planned and locked: {sorted(overlap)}")
    q_ref = _reference_configuration(full, spec.locked)
    planned = set(spec.joints)
    to_lock = [j for j in range(1, full.njoints) if full.names[j] not in planned]
    model = pin.buildReducedModel(full, to_lock, q_ref) if to_lock else pin.Model(full)
    names = tuple(model.names[1:])
    if names != spec.joints or any(model.parents[j] != j - 1 for j in range(1, model.njoints)):
        raise ValueError(
            f"the planned joints {list(spec.joints)} are not one chain from the base to the "
            f"tip (the URDF orders them {list(names)})"
        )
    model.gravity = pin.Motion(np.asarray(spec.gravity, dtype=float), np.zeros(3))
    model.damping[:] = 0.0  # motionuq applies the problem's joint damping itself
    model.friction[:] = 0.0

    # Each moving link's own inertia, in the frame of the joint it rides on.
    link_parameters: dict[str, tuple[int, NDArray]] = {}
    link_masses: dict[str, float] = {}
    for link, inertia in link_inertias.items():
        if not model.existFrame(link, pin.FrameType.BODY):
            continue
        frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        if frame.parentJoint == 0:
            continue  # fixed in the world: no part in the dynamics
        moved = frame.placement.act(inertia)
        link_parameters[link] = (int(frame.parentJoint), moved.toDynamicParameters())
        link_masses[link] = float(inertia.mass)
    body_parameters = np.array(
        [model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)]
    )

    payload_joint = None
    payload_placement = pin.SE3.Identity()
    if spec.payload_frame is not None:
        frame = _frame(model, spec.payload_frame, "payload")
        if frame.parentJoint == 0:
            raise ValueError(f"payload frame {spec.payload_frame!r} does not move with the chain")
        payload_joint = int(frame.parentJoint)
        payload_placement = pin.SE3(frame.placement)

    carried = []
    for frame_name, centre, _ in spec.collision:
        frame = _frame(model, frame_name, "collision sphere")
        carried.append((int(frame.parentJoint), frame.placement.act(centre)))
    tip = _frame(model, spec.end_effector_frame, "end effector")
    carried.append((int(tip.parentJoint), tip.placement.act(spec.end_effector_offset)))

    robot = Robot(
        spec=spec,
        model=model,
        body_parameters=body_parameters,
        link_parameters=link_parameters,
        link_masses=link_masses,
        payload_joint=payload_joint,
        payload_placement=payload_placement,
        chain=_chain(model, carried),
        radii=np.array([radius for _, _, radius in spec.collision], dtype=float),
    )
    nominal = robot.model_with(spec.payload_mass, spec.payload_com)
    return replace(robot, model=nominal)


# ---------------------------------------------------------------------------- the family


@dataclass(frozen=True)
class RobotBatch:
    """Realised robots, one per sample: models (n_s,) `pin.Model`s, damping (n_s, n)
    [N m s/rad], initial states x0 = [q0, qd0] (n_s, 2n), and the sampled parameters by
    path {path: (n_s,)} (for messages)."""

    models: tuple[pin.Model, ...]
    damping: NDArray
    x0: NDArray
    parameters: dict[str, NDArray]

    @property
    def n_samples(self) -> int:
        return len(self.models)


@dataclass(frozen=True, eq=False)
class RobotFamily:
    """The nominal robot and initial state, and which of their values are uncertain.

    q0, qd0: (n,) initial state [rad, rad/s] of the spec; uncertain_paths: (n_p,) paths
    (module docstring), checked against the robot here (ValueError); nominal_theta: (n_p,)
    the values of the nominal robot at those paths (e.g. the distributions' means; None:
    the spec's own values)."""

    robot: Robot
    q0: NDArray
    qd0: NDArray
    uncertain_paths: tuple[str, ...] = ()
    nominal_theta: NDArray | None = None
    _parsed: tuple[UrdfPath, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.robot.n_joints
        object.__setattr__(self, "q0", _vector(self.q0, n, "q0"))
        object.__setattr__(self, "qd0", _vector(self.qd0, n, "qd0"))
        object.__setattr__(self, "uncertain_paths", tuple(self.uncertain_paths))
        if len(set(self.uncertain_paths)) != len(self.uncertain_paths):
            raise ValueError(f"an uncertain path is given twice: {list(self.uncertain_paths)}")
        parsed = tuple(parse_path(path) for path in self.uncertain_paths)
        for path, item in zip(self.uncertain_paths, parsed, strict=True):
            self._check(path, item)
        object.__setattr__(self, "_parsed", parsed)
        if self.nominal_theta is not None:
            nominal = _vector(self.nominal_theta, self.n_p, "nominal theta")
            object.__setattr__(self, "nominal_theta", nominal)

    def _check(self, path: str, item: UrdfPath) -> None:
        robot = self.robot
        if item.key in _JOINT_KEYS and not item.index < robot.n_joints:
            raise ValueError(f"{path!r}: the robot has planned joints 0..{robot.n_joints - 1}")
        if item.key.startswith("payload") and robot.payload_joint is None:
            raise ValueError(f"{path!r}: the robot has no payload (give payload.frame)")
        if item.key == "link_mass":
            if item.link not in robot.link_parameters:
                moving = ", ".join(sorted(robot.link_parameters))
                raise ValueError(
                    f"{path!r}: no link {item.link!r} moves with the planned joints; "
                    f"links: {moving}"
                )
            if not robot.link_masses[item.link] > 0:
                raise ValueError(f"{path!r}: link {item.link!r} has no mass to scale")

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def n_p(self) -> int:
        return len(self.uncertain_paths)

    def nominal(self) -> RobotBatch:
        """The nominal robot as a batch of one (at nominal_theta when given)."""
        if self.nominal_theta is None:
            return self._realise(np.empty((1, 0)), (), ())
        return self.batch(self.nominal_theta[None])

    @property
    def nominal_x0(self) -> NDArray:
        """The nominal robot's initial state [q0, qd0] (2n,)."""
        if self.nominal_theta is None:
            return np.concatenate([self.q0, self.qd0])
        return self.nominal().x0[0]

    def batch(self, theta: ArrayLike) -> RobotBatch:
        """The robots of parameter samples theta (n_s, n_p) in physical units."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        if theta.shape[1] != self.n_p:
            raise ValueError(f"theta has {theta.shape[1]} columns, the family {self.n_p} paths")
        return self._realise(theta, self.uncertain_paths, self._parsed)

    def _realise(
        self, theta: NDArray, paths: tuple[str, ...], parsed: tuple[UrdfPath, ...]
    ) -> RobotBatch:
        robot, spec = self.robot, self.robot.spec
        n_s = theta.shape[0]
        values: dict[str, Any] = {
            "joint_damping": np.tile(spec.joint_damping, (n_s, 1)),
            "q0": np.tile(self.q0, (n_s, 1)),
            "qd0": np.tile(self.qd0, (n_s, 1)),
            "payload_mass": np.full(n_s, spec.payload_mass),
            "payload_com": np.tile(spec.payload_com, (n_s, 1)),
        }
        scales = [{} for _ in range(n_s)]
        for column, item in enumerate(parsed):
            sample = theta[:, column]
            if item.key == "payload_mass":
                values["payload_mass"] = sample.copy()
            elif item.key == "link_mass":
                for s in range(n_s):
                    scales[s][item.link] = sample[s] / robot.link_masses[item.link]
            else:
                values[item.key][:, item.index] = sample
        if paths and (values["payload_mass"] < 0).any():
            raise ValueError("a sampled payload mass is negative")
        if paths:
            models = tuple(
                robot.model_with(values["payload_mass"][s], values["payload_com"][s], scales[s])
                for s in range(n_s)
            )
        else:
            models = (robot.model,) * n_s
        return RobotBatch(
            models=models,
            damping=values["joint_damping"],
            x0=np.concatenate([values["q0"], values["qd0"]], axis=1),
            parameters={path: theta[:, column] for column, path in enumerate(paths)},
        )
