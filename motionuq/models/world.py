"""An uncertain world: environment parameters beside the robot's (model-agnostic).

Obstacle centres, radii and sizes and the offsets of half-spaces and of the planar wall
along their normals may be uncertain parameter paths, mixed with the robot's:

    environment.obstacles.I.center.K   coordinate K of obstacle I's centre [m]
    environment.obstacles.I.radius     a circle's or a sphere's radius [m]
    environment.obstacles.I.size.K     edge length K of a box [m]
    environment.half_spaces.I.offset   half-space I's plane moved along its normal [m]
    environment.wall.offset            the planar wall moved along its normal [m]

A sample's value replaces the file's (an offset is 0 in the file: the plane through the
given point). The dynamics do not depend on them, so:

- `WorldModel` is the robot model of the robot's own paths behind the full parameter
  vector: `systems(theta)` realises only the distinct robots among the samples
  (`DistinctSystems`: one robot when only the environment is uncertain) and hands every
  sample its robot's motion, torques and geometry;
- `environment_of(model, environment, theta)` is the environment of the samples: its
  obstacle and plane arrays gain a leading sample axis (the kind's `Environment.sampled`),
  so distances are evaluated per sample while the motion is computed per distinct robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.models.base import ArmModel, Environment, JointFeedback, Systems

if TYPE_CHECKING:
    from motionuq.models.integrate import FixedStepIntegrator

PREFIX = "environment."
_VALID = (
    "valid environment paths: environment.obstacles.I.center.K, environment.obstacles.I."
    "radius, environment.obstacles.I.size.K (a box), environment.half_spaces.I.offset "
    "(urdf), environment.wall.offset (planar-serial)"
)


@dataclass(frozen=True)
class EnvironmentPath:
    """A parsed environment path: group `obstacles`, `half_spaces` or `wall`; index I
    (None for the wall); key `center`, `radius`, `size` or `offset`; component K (center
    and size only, else None)."""

    group: str
    index: int | None
    key: str
    component: int | None = None


def is_environment_path(path: str) -> bool:
    """Whether a parameter path names the environment (`environment.`...)."""
    return path.startswith(PREFIX)


def _index(text: str, path: str) -> int:
    if not (text.isdecimal() and text.isascii()):
        raise ValueError(f"not a parameter path: {path!r}; {_VALID}")
    if str(int(text)) != text:
        raise ValueError(f"write the index of {path!r} without leading zeros")
    return int(text)


def parse_environment_path(path: str) -> EnvironmentPath:
    """`environment.obstacles.0.center.1` -> EnvironmentPath("obstacles", 0, "center", 1);
    ValueError naming the valid forms otherwise (ranges and shapes are the spec's checks)."""
    parts = path.split(".")
    if parts[:1] != ["environment"] or len(parts) < 3:
        raise ValueError(f"not a parameter path: {path!r}; {_VALID}")
    group = parts[1]
    if group == "wall" and parts[2:] == ["offset"]:
        return EnvironmentPath("wall", None, "offset")
    if group == "half_spaces" and len(parts) == 4 and parts[3] == "offset":
        return EnvironmentPath("half_spaces", _index(parts[2], path), "offset")
    if group == "obstacles" and len(parts) >= 4:
        index = _index(parts[2], path)
        if parts[3] == "radius" and len(parts) == 4:
            return EnvironmentPath("obstacles", index, "radius")
        if parts[3] in ("center", "size") and len(parts) == 5:
            return EnvironmentPath("obstacles", index, parts[3], _index(parts[4], path))
    raise ValueError(f"not a parameter path: {path!r}; {_VALID}")


def _take(array: NDArray, index: NDArray, axis: int) -> NDArray:
    """array's entries index (n_s,) along axis: a broadcast view when there is one entry
    (every sample the same robot), else a copy."""
    array = np.asarray(array)
    if array.shape[axis] == 1:
        axis = axis % array.ndim
        shape = (*array.shape[:axis], len(index), *array.shape[axis + 1 :])
        return np.broadcast_to(array, shape)
    return np.take(array, index, axis=axis)


def take_rows(array: NDArray, index: NDArray) -> NDArray:
    """A per-robot array (n_d, ...) handed to the samples: its rows index (n_s,)."""
    return _take(array, index, 0)


def take_samples(v: Dual, index: NDArray) -> Dual:
    """A per-sample pair (n_d, ...) handed to the samples: entries index (n_s,) of axis 0."""
    tangent = None if v.tangent is None else _take(v.tangent, index, 0)
    return Dual(_take(v.value, index, 0), tangent)


def _robot_rows(theta: NDArray, columns: tuple[int, ...]) -> NDArray:
    return np.atleast_2d(np.asarray(theta, dtype=float))[:, list(columns)]


def _shared_along(axis: int, *arrays: NDArray) -> bool:
    """Whether every array repeats one value along `axis` by a zero stride (a broadcast:
    the same input for every sample)."""
    return all(a.shape[axis] == 1 or a.strides[axis] == 0 for a in arrays)


class DistinctMotion:
    """The motion of the distinct robots handed to every sample (index (n_s,))."""

    def __init__(self, motion: Any, index: NDArray) -> None:
        self._motion = motion
        self._index = index

    def _every(self, v: Dual) -> Dual:
        return take_samples(v, self._index)

    @cached_property
    def states(self) -> Dual:
        return self._every(self._motion.states)

    @cached_property
    def points(self) -> Dual:
        return self._every(self._motion.points)

    @cached_property
    def tip(self) -> Dual:
        return self._every(self._motion.tip)


@dataclass(frozen=True, eq=False)
class DistinctSystems:
    """n_s samples realised as the distinct robots among them (`distinct`, n_d arms) and
    `index` (n_s,): sample s is robot index[s]. `expanded` builds one robot per sample
    (lazily, for a call whose inputs differ between samples of one robot)."""

    distinct: Systems
    index: NDArray
    robot: ArmModel
    robot_theta: NDArray
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def n_samples(self) -> int:
        return len(self.index)

    @property
    def integrates_per_sample(self) -> bool:
        return bool(getattr(self.distinct, "integrates_per_sample", False))

    @property
    def x0(self) -> NDArray:
        return self.distinct.x0[self.index]

    @property
    def expanded(self) -> Systems:
        """One robot per sample (n_s arms)."""
        if "expanded" not in self._cache:
            self._cache["expanded"] = self.robot.systems(self.robot_theta)
        return self._cache["expanded"]

    def motion(
        self,
        integrator: FixedStepIntegrator,
        torque: NDArray,
        feedback: JointFeedback | None = None,
    ) -> DistinctMotion:
        """Every distinct robot integrated once, its motion handed to its samples."""
        return DistinctMotion(self.distinct.motion(integrator, torque, feedback), self.index)

    def state_derivative(self, x: NDArray, tau: NDArray) -> NDArray:
        return self.expanded.state_derivative(x, tau)

    def _on_distinct(self, method: str, q: NDArray, qd: NDArray, qdd: NDArray) -> Any:
        """An inverse-dynamics call (..., n_s, n): on the distinct robots when the inputs
        are the same for every sample, else on one robot per sample."""
        arrays = [np.asarray(v) for v in (q, qd, qdd)]
        if not _shared_along(-2, *arrays):
            return getattr(self.expanded, method)(*arrays)
        n_d = self.distinct.n_samples
        rows = [np.broadcast_to(v[..., :1, :], (*v.shape[:-2], n_d, v.shape[-1])) for v in arrays]
        out = getattr(self.distinct, method)(*rows)
        if isinstance(out, tuple):  # tau (..., n_d, n), then Jacobians (..., n_d, n, n)
            return (_take(out[0], self.index, -2),
                    *(_take(o, self.index, -3) for o in out[1:]))
        return _take(out, self.index, -2)

    def inverse_dynamics(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        return self._on_distinct("inverse_dynamics", q, qd, qdd)

    def inverse_dynamics_jacobians(
        self, q: NDArray, qd: NDArray, qdd: NDArray
    ) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        return self._on_distinct("inverse_dynamics_jacobians", q, qd, qdd)

    def geometry_dual(self, q: Dual) -> tuple[Dual, Dual]:
        return self.expanded.geometry_dual(q)

    def points(self, q: NDArray) -> NDArray:
        return self.expanded.points(q)

    def tip(self, q: NDArray) -> NDArray:
        return self.expanded.tip(q)


def distinct_of(systems: Any) -> tuple[Any, NDArray | None]:
    """The distinct robots of a batch and the robot of each sample (n_s,); (systems,
    None) for a batch that is one robot per sample."""
    if isinstance(systems, DistinctSystems):
        return systems.distinct, systems.index
    return systems, None


@dataclass(frozen=True, eq=False)
class WorldModel:
    """A robot model (`robot`, of the robot's own uncertain paths) behind the full
    parameter vector `paths` (robot and environment paths, in the problem's order)."""

    robot: ArmModel
    paths: tuple[str, ...]

    def __getattr__(self, name: str) -> Any:
        # Optional attributes of the robot model (joint_origins, radii, ...).
        if name.startswith("_") or "robot" not in self.__dict__:
            raise AttributeError(name)
        return getattr(self.robot, name)

    @cached_property
    def robot_columns(self) -> tuple[int, ...]:
        return tuple(i for i, p in enumerate(self.paths) if not is_environment_path(p))

    @cached_property
    def environment_columns(self) -> tuple[int, ...]:
        return tuple(i for i, p in enumerate(self.paths) if is_environment_path(p))

    @cached_property
    def environment_paths(self) -> tuple[EnvironmentPath, ...]:
        return tuple(parse_environment_path(self.paths[i]) for i in self.environment_columns)

    @property
    def n_joints(self) -> int:
        return self.robot.n_joints

    @property
    def n_dim(self) -> int:
        return self.robot.n_dim

    @property
    def uncertain_paths(self) -> tuple[str, ...]:
        return self.paths

    @property
    def q0(self) -> NDArray:
        return self.robot.q0

    @property
    def qd0(self) -> NDArray:
        return self.robot.qd0

    @property
    def reach(self) -> float:
        return self.robot.reach

    @property
    def geometry_is_uncertain(self) -> bool:
        return self.robot.geometry_is_uncertain

    @property
    def joint_limits(self) -> Any:
        return getattr(self.robot, "joint_limits", None)

    def tip_at(self, q: NDArray) -> NDArray:
        return self.robot.tip_at(q)

    def systems(self, theta: NDArray) -> DistinctSystems:
        """The distinct robots among the samples theta (n_s, n_p) (rows equal in the robot's
        columns are one robot), each sample pointing at its own."""
        rows = _robot_rows(theta, self.robot_columns)
        if rows.shape[1] == 0:
            distinct = self.robot.nominal()
            index = np.zeros(len(rows), dtype=np.intp)
        else:
            unique, index = np.unique(rows, axis=0, return_inverse=True)
            distinct = self.robot.systems(unique)
            index = np.asarray(index, dtype=np.intp).reshape(-1)
        return DistinctSystems(distinct, index, self.robot, rows)

    def nominal(self) -> Systems:
        return self.robot.nominal()


def environment_of(model: Any, environment: Environment, theta: NDArray) -> Environment:
    """The environment of the samples theta (n_s, n_p): the nominal one when no
    environment input is uncertain (or for the nominal arm, n_p = 0), else the kind's
    `sampled` environment with a leading sample axis of n_s."""
    columns = getattr(model, "environment_columns", ())
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    if not columns or theta.shape[1] == 0:
        return environment
    return environment.sampled(model.environment_paths, theta[:, list(columns)])


def per_sample(array: NDArray, lead: int, shape: tuple[int, ...]) -> NDArray:
    """A sampled environment array (m, *shape) reshaped to broadcast against geometry of
    `lead` leading axes (the sample axis first): (m, 1, ..., 1, *shape)."""
    return array.reshape(array.shape[0], *([1] * (lead - 1)), *shape)
