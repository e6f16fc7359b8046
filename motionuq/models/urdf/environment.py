"""Signed distances of a spatial robot's collision spheres to half-spaces, balls and boxes [m].

The robot's collision model is n_pts spheres fixed to its links; their centres are the
geometry points (n_s, n_t, n_pts, 3) and their radii r_p (n_pts,) are the environment's.
Positive is clear, negative a collision: the signed distance of a sphere to anything is
the signed distance of its centre minus its radius.

- A half-space {x : n . (x - a) >= 0} (a point a on its plane, unit normal n into the
  allowed side): n . (c - a) - r_p. The wall distances are every sphere to every
  half-space, sphere-major: index p * n_h + h of (n_s, n_t, n_pts * n_h).
- A ball (centre b, radius R): |c - b| - R - r_p.
- A box (centre, half edge lengths e > 0, world-from-box rotation Q): the exact signed
  distance of the centre to the box minus r_p. In box coordinates u = Q^T (c - centre)
  with excess g = |u| - e (per axis): outside, the Euclidean distance to the box,
  |max(g, 0)|; inside, minus the distance to the nearest face, max_i g_i <= 0.

The obstacle distances are (n_s, n_t, n_pts, n_b + n_x), balls first then boxes, in the
order given. Empty trailing axes when there are no half-spaces or obstacles.

Differentiability: the distance to a closed convex set is continuously differentiable
outside it (its gradient is the unit vector from the closest point of the set, and the
closest point moves continuously), which SLSQP needs where a clearance constraint is
active. Inside a box the signed distance max_i (|u_i| - e_i) is piecewise linear: its
gradient, the outward normal of the nearest face, jumps on the box's medial surfaces
(where two faces are equally near; the first is taken), so it is only Lipschitz there,
which matters only deep in a collision. On a face the inside and outside gradients
agree (the face normal); on an edge or a corner the distance is not differentiable and
the face normal of the largest excess is returned. A sphere centred exactly at a ball's
centre gets a zero tangent (a subgradient of |c - b| there).

An uncertain environment (`motionuq.models.world`, `sampled`) has a leading sample axis
m on the obstacle arrays and the planes' offsets plane_offsets (m, n_h) (n . a moved
along n); its distances take the points' sample axis (m = n_s, or either of them 1).

Tangents (..., n_dir) follow by the chain rule in real arithmetic: d distance = grad .
d c, with points.tangent (n_s, n_t, n_pts, 3, n_dir). Everything is vectorised; the
largest intermediate is three times the obstacle output, (n_s, n_t, n_pts, n_x, 3).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from motionuq.dual import Dual
from motionuq.models.base import Clearances
from motionuq.models.world import EnvironmentPath, per_sample


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> NDArray:
    """The rotation matrix (3, 3) of URDF roll-pitch-yaw angles [rad]: R = Rz(yaw) Ry(pitch)
    Rx(roll) (fixed axes x, then y, then z), mapping frame coordinates to parent ones."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _rows(values: ArrayLike | None, width: int, name: str) -> NDArray:
    """values as a float array (k, width) (k = 0 for None or an empty sequence)."""
    if values is None:
        return np.zeros((0, width))
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return np.zeros((0, width))
    if array.ndim == 1 and array.shape == (width,):
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"{name}: expected shape (k, {width}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: every entry must be finite")
    return array


def _lengths(values: ArrayLike | None, name: str) -> NDArray:
    """values as a float array (k,) of finite lengths >= 0 [m]."""
    array = np.zeros(0) if values is None else np.asarray(values, dtype=float).reshape(-1)
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise ValueError(f"{name}: every radius must be finite and >= 0, got {array}")
    return array


@dataclass(frozen=True)
class SpatialEnvironment:
    """Half-spaces, balls and boxes around a robot of n_pts collision spheres (z up).

    sphere_radii (n_pts,) [m]: the robot's collision spheres. Half-spaces: plane_points
    (n_h, 3) [m] on the planes, plane_normals (n_h, 3) unit, into the allowed side. Balls:
    ball_centers (n_b, 3) [m], ball_radii (n_b,) [m]. Boxes: box_centers (n_x, 3) [m],
    box_half_sizes (n_x, 3) [m] > 0 (half the edge lengths), box_rotations (n_x, 3, 3)
    world-from-box rotation matrices. Build it with `create`, which checks and normalises.
    """

    sphere_radii: NDArray
    plane_points: NDArray
    plane_normals: NDArray
    ball_centers: NDArray
    ball_radii: NDArray
    box_centers: NDArray
    box_half_sizes: NDArray
    box_rotations: NDArray
    file_order: tuple[tuple[str, int], ...] | None = None
    """Obstacle I of the problem file as ("ball", k) or ("box", k) (None: balls, then boxes)."""
    plane_offsets: NDArray | None = None
    """Sampled: n . a of every plane per sample (m, n_h) [m] (None: from plane_points)."""

    @property
    def is_sampled(self) -> bool:
        """Whether the obstacle and plane arrays have a leading sample axis (`sampled`)."""
        return self.ball_radii.ndim == 2

    @property
    def _file_order(self) -> tuple[tuple[str, int], ...]:
        if self.file_order is not None:
            return self.file_order
        n_b = self.ball_radii.shape[-1]
        return (*(("ball", k) for k in range(n_b)),
                *(("box", k) for k in range(self.box_centers.shape[-2])))

    def sampled(self, paths: tuple[EnvironmentPath, ...], values: NDArray) -> SpatialEnvironment:
        """The environment of m samples: values (m, k) of the k environment paths replace
        the file's (an offset moves half-space I's plane along its normal from the file's
        point); the rest is the same for every sample."""
        values = np.atleast_2d(np.asarray(values, dtype=float))
        m = len(values)

        def rows(array: NDArray, tail: int) -> NDArray:
            return np.array(np.broadcast_to(array, (m, *array.shape[array.ndim - tail:])))

        base = (self.plane_offsets if self.plane_offsets is not None
                else np.sum(self.plane_points * self.plane_normals, axis=-1))
        arrays = {
            "ball_centers": rows(self.ball_centers, 2), "ball_radii": rows(self.ball_radii, 1),
            "box_centers": rows(self.box_centers, 2),
            "box_half_sizes": rows(self.box_half_sizes, 2), "plane_offsets": rows(base, 1),
        }
        plane = np.sum(self.plane_points * self.plane_normals, axis=-1)
        order = self._file_order
        for column, path in enumerate(paths):
            value = values[:, column]
            if path.group == "half_spaces":
                arrays["plane_offsets"][:, path.index] = plane[path.index] + value
                continue
            if path.group != "obstacles":
                raise ValueError(f"a spatial environment has no parameter {path}")
            shape, k = order[path.index]
            if path.key == "center":
                arrays[f"{shape}_centers"][:, k, path.component] = value
            elif path.key == "radius" and shape == "ball":
                arrays["ball_radii"][:, k] = value
            elif path.key == "size" and shape == "box":
                arrays["box_half_sizes"][:, k, path.component] = 0.5 * value
            else:
                raise ValueError(f"obstacle {path.index} (a {shape}) has no {path.key}")
        return replace(self, file_order=order, **arrays)

    def _sampled(self, array: NDArray, lead: int, tail: int) -> NDArray:
        """A sampled array (m, *shape) shaped for points with `lead` axes before (n_pts, 3)
        (unchanged when the environment is not sampled)."""
        if not self.is_sampled:
            return array
        return per_sample(array, lead + 1, array.shape[array.ndim - tail:])

    @classmethod
    def create(
        cls,
        sphere_radii: ArrayLike,
        *,
        plane_points: ArrayLike | None = None,
        plane_normals: ArrayLike | None = None,
        ball_centers: ArrayLike | None = None,
        ball_radii: ArrayLike | None = None,
        box_centers: ArrayLike | None = None,
        box_sizes: ArrayLike | None = None,
        box_rpy: ArrayLike | None = None,
    ) -> SpatialEnvironment:
        """The environment of the problem file's description (`environment` section).

        plane_points, plane_normals (n_h, 3): a point on each plane and a normal of any
        length (normalised here) into the allowed side. ball_centers (n_b, 3), ball_radii
        (n_b,) [m]. box_centers (n_x, 3), box_sizes (n_x, 3) full edge lengths [m],
        box_rpy (n_x, 3) URDF roll-pitch-yaw [rad] of each box (default: axis-aligned).
        Raises ValueError on a zero normal, a box size <= 0, a negative radius, a
        non-finite entry or mismatched counts.
        """
        radii = _lengths(sphere_radii, "sphere_radii")
        points = _rows(plane_points, 3, "plane_points")
        normals = _rows(plane_normals, 3, "plane_normals")
        if len(points) != len(normals):
            raise ValueError(f"{len(points)} plane points but {len(normals)} plane normals")
        norms = np.sqrt(np.sum(normals**2, axis=-1))
        if np.any(norms == 0.0):
            raise ValueError(f"plane_normals: a half-space normal is zero, {normals.tolist()}")
        centers = _rows(ball_centers, 3, "ball_centers")
        ball_r = _lengths(ball_radii, "ball_radii")
        if len(centers) != len(ball_r):
            raise ValueError(f"{len(centers)} ball centres but {len(ball_r)} ball radii")
        box_c = _rows(box_centers, 3, "box_centers")
        sizes = _rows(box_sizes, 3, "box_sizes")
        rpy = np.zeros_like(box_c) if box_rpy is None else _rows(box_rpy, 3, "box_rpy")
        if not len(box_c) == len(sizes) == len(rpy):
            raise ValueError(
                f"{len(box_c)} box centres, {len(sizes)} box sizes and {len(rpy)} box rpy"
            )
        if np.any(sizes <= 0.0):
            raise ValueError(f"box_sizes: every edge length must be > 0, {sizes.tolist()}")
        rotations = np.array([rotation_from_rpy(*angles) for angles in rpy]).reshape(-1, 3, 3)
        return cls(
            sphere_radii=radii,
            plane_points=points,
            plane_normals=normals / norms[:, None],
            ball_centers=centers,
            ball_radii=ball_r,
            box_centers=box_c,
            box_half_sizes=0.5 * sizes,
            box_rotations=rotations,
        )

    @property
    def n_obstacles(self) -> int:
        return self.ball_radii.shape[-1] + self.box_centers.shape[-2]

    @property
    def has_wall(self) -> bool:
        return len(self.plane_normals) > 0

    def _check(self, centers: NDArray) -> None:
        if centers.ndim < 2 or centers.shape[-2:] != (len(self.sphere_radii), 3):
            raise ValueError(
                f"sphere centres of shape {centers.shape}, expected (..., "
                f"{len(self.sphere_radii)}, 3)"
            )

    def _wall(self, centers: NDArray) -> NDArray:
        """n . (c - a) - r_p (..., n_pts, n_h) of centres (..., n_pts, 3)."""
        if self.is_sampled:
            offsets = self._sampled(self.plane_offsets, centers.ndim - 2, 1)
        else:
            offsets = np.sum(self.plane_points * self.plane_normals, axis=-1)  # (n_h,)
        return centers @ self.plane_normals.T - offsets - self.sphere_radii[:, None]

    def _balls(self, centers: NDArray) -> tuple[NDArray, NDArray]:
        """Signed distances (..., n_pts, n_b) and their gradients (..., n_pts, n_b, 3) in c."""
        lead = centers.ndim - 2
        # (..., n_pts, n_b, 3)
        gap = centers[..., None, :] - self._sampled(self.ball_centers, lead, 2)
        length = np.sqrt(np.sum(gap**2, axis=-1))
        unit = gap / np.where(length > 0.0, length, 1.0)[..., None]
        radii = self._sampled(self.ball_radii, lead, 1)
        return length - radii - self.sphere_radii[:, None], unit

    def _boxes(self, centers: NDArray) -> tuple[NDArray, NDArray]:
        """Signed distances (..., n_pts, n_x) and their gradients (..., n_pts, n_x, 3) in c."""
        lead = centers.ndim - 2
        # (..., n_pts, n_x, 3)
        offset = centers[..., None, :] - self._sampled(self.box_centers, lead, 2)
        local = np.einsum("...xi,xij->...xj", offset, self.box_rotations)  # Q^T offset
        side = np.where(local >= 0.0, 1.0, -1.0)
        excess = np.abs(local) - self._sampled(self.box_half_sizes, lead, 2)
        beyond = np.maximum(excess, 0.0)
        outside = np.sqrt(np.sum(beyond**2, axis=-1))
        deepest = np.max(excess, axis=-1)
        distance = outside + np.minimum(deepest, 0.0) - self.sphere_radii[:, None]
        # Outside: the unit vector from the closest box point, side * beyond / |beyond|;
        # inside or on the surface: the outward normal of the face of the largest excess.
        face = np.argmax(excess, axis=-1)[..., None] == np.arange(3)
        is_out = outside > 0.0
        grad_local = side * np.where(
            is_out[..., None], beyond / np.where(is_out, outside, 1.0)[..., None], face
        )
        grad = np.einsum("...xj,xij->...xi", grad_local, self.box_rotations)
        return distance, grad

    def point_distances(self, centers: NDArray) -> tuple[NDArray, NDArray]:
        """Wall distances (..., n_pts * n_h) (sphere-major) and obstacle distances (...,
        n_pts, n_b + n_x) (balls, then boxes) [m] of sphere centres (..., n_pts, 3) [m]."""
        centers = np.asarray(centers, dtype=float)
        self._check(centers)
        wall = self._wall(centers)
        balls, _ = self._balls(centers)
        boxes, _ = self._boxes(centers)
        return (
            wall.reshape(*wall.shape[:-2], wall.shape[-2] * wall.shape[-1]),
            np.concatenate([balls, boxes], axis=-1),
        )

    def clearances(self, points: Dual) -> Clearances:
        """Wall distances (n_s, n_t, n_pts * n_h) and sphere-obstacle distances (n_s, n_t,
        n_pts, n_b + n_x) of the sphere centres points (n_s, n_t, n_pts, 3), with tangents
        (..., n_dir) by the chain rule when points has them, (n_s, n_t, n_pts, 3, n_dir)
        (interface `Environment`)."""
        centers = np.asarray(points.value, dtype=float)
        m = len(self.ball_radii) if self.is_sampled else 1
        if m > len(centers):  # one geometry, m worlds
            centers = np.broadcast_to(centers, (m, *centers.shape[1:]))
        if points.tangent is None:
            wall, obstacles = self.point_distances(centers)
            return Clearances(Dual(wall), Dual(obstacles))
        self._check(centers)
        dcenters = points.tangent  # (n_s, n_t, n_pts, 3, n_dir)
        if m > len(dcenters):
            dcenters = np.broadcast_to(dcenters, (m, *dcenters.shape[1:]))
        wall = self._wall(centers)
        dwall = self.plane_normals @ dcenters  # (n_s, n_t, n_pts, n_h, n_dir)
        balls, ball_grad = self._balls(centers)
        boxes, box_grad = self._boxes(centers)
        grad = np.concatenate([ball_grad, box_grad], axis=-2)  # (n_s, n_t, n_pts, n_obs, 3)
        return Clearances(
            Dual(
                wall.reshape(*wall.shape[:-2], wall.shape[-2] * wall.shape[-1]),
                dwall.reshape(*dwall.shape[:-3], wall.shape[-2] * wall.shape[-1], dwall.shape[-1]),
            ),
            Dual(np.concatenate([balls, boxes], axis=-1), grad @ dcenters),
        )
