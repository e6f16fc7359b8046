"""Signed distances of the arm's links to the wall and to circular obstacles [m].

Positive is clear, negative is a collision. The wall is a line through `point` with unit
`normal` pointing into the allowed half-plane; a link segment is inside the half-plane iff
both its end points are, so the wall distances are those of the moving joints and the
tip. A link's distance to a circle is the distance from the circle's centre to the
segment minus the radius (the distance to a convex set is continuously differentiable
outside it, which SLSQP needs).

All arithmetic is complex-step safe: the projection onto a segment is clamped with
comparisons on the real part only, and lengths are sqrt of sums of squares (no abs).

An uncertain environment (`motionuq.models.world`) is the same record with a leading
sample axis: centers (m, n_obs, 2), radii (m, n_obs) and the wall's offsets along its
normal wall_offsets (m,) (`sampled`); its distances take the sample axis of the points
(n_s, n_t, ...) with m = n_s, or either of them 1 (one geometry, many environments).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.models.base import Clearances
from motionuq.models.world import EnvironmentPath, per_sample


@dataclass(frozen=True)
class Environment:
    """A wall (point, unit normal; or None) and circles (centers (n_obs, 2), radii (n_obs,));
    sampled: centers (m, n_obs, 2), radii (m, n_obs), wall_offsets (m,) [m] the wall moved
    along its normal (None: not moved)."""

    wall_point: NDArray | None
    wall_normal: NDArray | None
    centers: NDArray
    radii: NDArray
    wall_offsets: NDArray | None = None

    @property
    def is_sampled(self) -> bool:
        """Whether the geometry has a leading sample axis (`sampled`)."""
        return self.centers.ndim == 3

    def sampled(self, paths: tuple[EnvironmentPath, ...], values: NDArray) -> Environment:
        """The environment of m samples: values (m, k) of the k environment paths replace
        the file's (`motionuq.models.world`); the rest is the same for every sample."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        m = len(values)
        centers = np.array(np.broadcast_to(self.centers, (m, *self.centers.shape[-2:])))
        radii = np.array(np.broadcast_to(self.radii, (m, self.radii.shape[-1])))
        offsets = np.zeros(m) if self.wall_offsets is None else np.array(
            np.broadcast_to(self.wall_offsets, (m,)))
        for column, path in enumerate(paths):
            if path.key == "center":
                centers[:, path.index, path.component] = values[:, column]
            elif path.key == "radius":
                radii[:, path.index] = values[:, column]
            elif path.group == "wall":
                offsets = values[:, column].copy()
            else:
                raise ValueError(f"a planar environment has no parameter {path}")
        return Environment(self.wall_point, self.wall_normal, centers, radii, offsets)

    def _arrays(self, lead: int) -> tuple[NDArray, NDArray, NDArray | float]:
        """centers, radii and wall offsets shaped to broadcast against points with `lead`
        axes before the (n_pts, 2) ones."""
        if not self.is_sampled:
            return self.centers, self.radii, 0.0
        n_obs = self.radii.shape[-1]
        offsets = 0.0 if self.wall_offsets is None else per_sample(self.wall_offsets, lead + 1, ())
        return (per_sample(self.centers, lead + 1, (n_obs, 2)),
                per_sample(self.radii, lead + 1, (n_obs,)), offsets)

    @property
    def n_obstacles(self) -> int:
        return len(self.radii)

    @property
    def has_wall(self) -> bool:
        return self.wall_normal is not None

    def wall_distances(self, joints: NDArray) -> NDArray:
        """Distances (..., n) of joints 1..n (the last is the tip) to the wall line.

        joints: (..., n+1, 2) positions of the base, the joints and the tip [m].
        """
        if self.wall_normal is None:
            return np.zeros((*joints.shape[:-2], 0), dtype=joints.dtype)
        moving = joints[..., 1:, :] - self.wall_point
        distance = moving[..., 0] * self.wall_normal[0] + moving[..., 1] * self.wall_normal[1]
        if not self.is_sampled:
            return distance
        return distance - self._arrays(joints.ndim - 2)[2]

    def obstacle_distances(self, joints: NDArray) -> NDArray:
        """Signed distances (..., n_links, n_obs) of every link segment to every circle."""
        centers, radii, _ = self._arrays(joints.ndim - 2)
        start = joints[..., :-1, None, :]  # (..., n, 1, 2)
        along = joints[..., 1:, None, :] - start
        to_center = centers - start  # (..., n, n_obs, 2)
        length_sq = along[..., 0] ** 2 + along[..., 1] ** 2
        s = (to_center[..., 0] * along[..., 0] + to_center[..., 1] * along[..., 1]) / length_sq
        s = np.where(s.real < 0.0, 0.0, np.where(s.real > 1.0, 1.0, s))
        gap = to_center - s[..., None] * along
        return np.sqrt(gap[..., 0] ** 2 + gap[..., 1] ** 2) - radii

    def clearances(self, points: Dual) -> Clearances:
        """Wall distances (n_s, n_t, n) of joints 1..n and link-circle distances (n_s, n_t, n,
        n_obs) of the base, joint and tip positions points (n_s, n_t, n+1, 2), with tangents
        (..., n_dir) by the chain rule when points has them (interface `Environment`)."""
        shared = self.is_sampled and len(points.value) < len(self.radii)
        djoints = points.tangent
        if shared:  # one geometry, m worlds: the geometry's tangents stay one
            points = _every(points, len(self.radii))
        joints = points.value
        if points.tangent is None:
            return Clearances(
                Dual(self.wall_distances(joints)), Dual(self.obstacle_distances(joints))
            )
        if self.has_wall:
            wall = self.wall_distances(joints)
            dwall = np.einsum("stjxd,x->stjd", djoints[:, :, 1:], self.wall_normal)
            dwall = np.broadcast_to(dwall, (*wall.shape, dwall.shape[-1]))
        else:
            wall = np.zeros((*joints.shape[:2], 0))
            dwall = np.zeros((*joints.shape[:2], 0, djoints.shape[-1]))
        # Link-circle distance d = |gap| - r with gap = c - a - s (b - a) and the clamped
        # projection s: the derivative is dd = -nhat . ((1 - s) da + s db) (the s-term
        # drops out: gap is orthogonal to b - a wherever s is not clamped).
        centers, radii, _ = self._arrays(2)
        start, end = joints[:, :, :-1], joints[:, :, 1:]
        along = (end - start)[:, :, :, None, :]
        to_center = centers - start[:, :, :, None, :]  # (n_s, n_t, n, n_obs, 2)
        s = np.sum(to_center * along, axis=-1) / np.sum(along**2, axis=-1)
        s = np.clip(s, 0.0, 1.0)
        gap = to_center - s[..., None] * along
        distance = np.sqrt(np.sum(gap**2, axis=-1))
        unit = gap / distance[..., None]
        if shared:  # the one geometry's tangents against every world's unit vectors
            d_start = _contract(unit * (1.0 - s[..., None]), djoints[:, :, :-1])
            d_end = _contract(unit * s[..., None], djoints[:, :, 1:])
        else:
            d_start = np.einsum("stjox,stjxd->stjod", unit * (1.0 - s[..., None]),
                                djoints[:, :, :-1])
            d_end = np.einsum("stjox,stjxd->stjod", unit * s[..., None], djoints[:, :, 1:])
        return Clearances(Dual(wall, dwall), Dual(distance - radii, -(d_start + d_end)))

    def point_obstacle_distances(self, points: NDArray) -> NDArray:
        """Signed distances (..., n_obs) of points (..., 2) to every circle."""
        gap = points[..., None, :] - self.centers
        return np.sqrt(gap[..., 0] ** 2 + gap[..., 1] ** 2) - self.radii


def _every(points: Dual, m: int) -> Dual:
    """A geometry of one sample (1, ...) as the same for m samples (broadcast views)."""
    value = np.broadcast_to(points.value, (m, *points.value.shape[1:]))
    if points.tangent is None:
        return Dual(value)
    return Dual(value, np.broadcast_to(points.tangent, (m, *points.tangent.shape[1:])))


def _contract(unit: NDArray, tangent: NDArray) -> NDArray:
    """sum_x unit[s, t, j, o, x] tangent[0, t, j, x, d] -> (n_s, n_t, n, n_obs, n_dir): the
    planar sum of two products (x has two entries), broadcast over the samples."""
    return (unit[..., 0, None] * tangent[:, :, :, None, 0]
            + unit[..., 1, None] * tangent[:, :, :, None, 1])
