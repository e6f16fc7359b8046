"""Signed distances of a spatial robot's collision spheres against independent answers.

`motionuq.models.urdf.environment.SpatialEnvironment`: sphere-half-space, sphere-ball and
sphere-box distances (centre distance minus the sphere's radius), the sphere-major wall
layout and balls-then-boxes obstacle layout, tangents by the chain rule, and the factory's
checks; `rotation_from_rpy` against scipy's fixed-axis Euler angles. The box distance is
checked against a brute-force minimum over dense surface samples (outside and inside),
the six face planes (inside), hand cases, and central finite differences.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation
from tests_support import rounding_tolerance

from motionuq.dual import Dual
from motionuq.models.urdf.environment import SpatialEnvironment, rotation_from_rpy

BOX_SIZE = np.array([0.4, 0.6, 1.0])  # full edge lengths [m]
BOX_CENTER = np.array([0.3, -0.2, 0.5])
BOX_RPY = np.array([0.3, -0.7, 1.1])
SURFACE_STEP = 0.004  # [m] spacing of the brute-force surface grid (at most)


def _box_env(n_pts: int, radius: float = 0.0) -> SpatialEnvironment:
    return SpatialEnvironment.create(
        np.full(n_pts, radius),
        box_centers=[BOX_CENTER],
        box_sizes=[BOX_SIZE],
        box_rpy=[BOX_RPY],
    )


def _surface_samples(size: np.ndarray, step: float) -> tuple[np.ndarray, float]:
    """Grid points on the six faces of the box [-size/2, size/2] (box frame) with spacing
    at most step along each edge (edges and corners included), and the largest distance
    from any surface point to its nearest sample (half a grid cell's diagonal)."""
    half = size / 2
    counts = np.ceil(size / step).astype(int) + 1
    axes = [np.linspace(-h, h, c) for h, c in zip(half, counts, strict=True)]
    spacing = size / (counts - 1)
    samples, cover = [], 0.0
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        u, v = np.meshgrid(axes[i], axes[j], indexing="ij")
        cover = max(cover, 0.5 * np.hypot(spacing[i], spacing[j]))
        for sign in (-1.0, 1.0):
            face = np.empty((u.size, 3))
            face[:, i], face[:, j], face[:, k] = u.ravel(), v.ravel(), sign * half[k]
            samples.append(face)
    return np.concatenate(samples), cover


def _world_from_box() -> np.ndarray:
    return Rotation.from_euler("xyz", BOX_RPY).as_matrix()  # fixed axes: Rz Ry Rx


def _random_env(rng: np.random.Generator, n_pts: int) -> SpatialEnvironment:
    """Two half-spaces, two balls, three rotated boxes, n_pts spheres of random radii."""
    return SpatialEnvironment.create(
        rng.uniform(0.02, 0.1, n_pts),
        plane_points=rng.normal(size=(2, 3)),
        plane_normals=rng.normal(size=(2, 3)),
        ball_centers=rng.normal(size=(2, 3)),
        ball_radii=rng.uniform(0.1, 0.4, 2),
        box_centers=rng.normal(size=(3, 3)),
        box_sizes=rng.uniform(0.2, 0.8, (3, 3)),
        box_rpy=rng.uniform(-np.pi, np.pi, (3, 3)),
    )


# --- values against brute force and hand cases ---------------------------------------


def test_box_distance_outside_matches_dense_surface_minimum():
    rng = np.random.default_rng(0)
    samples, cover = _surface_samples(BOX_SIZE, SURFACE_STEP)
    world = samples @ _world_from_box().T + BOX_CENTER
    local = rng.uniform(-1.5, 1.5, (400, 3)) * BOX_SIZE
    outside = local[np.any(np.abs(local) > BOX_SIZE / 2, axis=1)]
    points = outside @ _world_from_box().T + BOX_CENTER
    _, exact = _box_env(1).point_distances(points[:, None, :])
    brute, _ = cKDTree(world).query(points)
    # Outside, the distance to the box is the distance to its surface; the nearest surface
    # sample is at most `cover` (half a grid cell's diagonal) farther than the nearest
    # surface point and never nearer, so 0 <= brute - exact <= cover (+ round-off).
    error = brute - exact[:, 0, 0]
    assert len(points) > 300
    assert np.all(exact > 0.0)
    assert error.min() >= -1e-12
    assert error.max() <= cover + 1e-12


def test_box_distance_inside_is_minus_the_nearest_face_distance():
    rng = np.random.default_rng(1)
    local = rng.uniform(-0.5, 0.5, (300, 3)) * BOX_SIZE  # strictly inside
    rotation = _world_from_box()
    points = local @ rotation.T + BOX_CENTER
    _, exact = _box_env(1).point_distances(points[:, None, :])
    # Six face planes in the world frame: outward normals +-column k of the rotation,
    # through centre +- half_k * normal; a point inside is at distance half_k - n.(x - c).
    normals = np.concatenate([rotation.T, -rotation.T])  # (6, 3)
    halves = np.concatenate([BOX_SIZE, BOX_SIZE]) / 2
    to_faces = halves - (points - BOX_CENTER) @ normals.T  # (n, 6), all > 0 inside
    assert np.all(to_faces > 0.0)
    # Same arithmetic up to a rotation: round-off of a few ulps of ~1 m.
    np.testing.assert_allclose(exact[:, 0, 0], -to_faces.min(axis=1), rtol=0, atol=1e-12)
    # And against the surface samples: the nearest sample is at most `cover` farther.
    samples, cover = _surface_samples(BOX_SIZE, SURFACE_STEP)
    brute, _ = cKDTree(samples @ rotation.T + BOX_CENTER).query(points)
    error = brute + exact[:, 0, 0]
    assert error.min() >= -1e-12
    assert error.max() <= cover + 1e-12


def test_box_hand_cases_on_a_unit_cube():
    env = SpatialEnvironment.create(
        [0.0, 0.0, 0.0, 0.1], box_centers=[0, 0, 0], box_sizes=[1, 1, 1]
    )
    points = np.array(
        [
            [0.5, 0.2, -0.1],  # on the +x face
            [0.0, 0.0, 0.0],  # the centre
            [1.0, 1.2, 0.9],  # the corner region of (0.5, 0.5, 0.5)
            [1.0, 0.0, 0.0],  # 0.5 beyond the +x face, minus the sphere radius 0.1
        ]
    )
    _, distance = env.point_distances(points)
    expected = [0.0, -0.5, np.linalg.norm([0.5, 0.7, 0.4]), 0.4]
    # rounding: ~15 operations (the rotation, excesses, squares, a sum, a square root) on
    # coordinates up to 1.2 m.
    np.testing.assert_allclose(distance[:, 0], expected, rtol=0, atol=rounding_tolerance(1.2, 15))


def test_half_space_and_ball_distances_match_the_explicit_formulas():
    rng = np.random.default_rng(2)
    n_pts = 5
    radii = rng.uniform(0.0, 0.2, n_pts)
    a, n = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    b, big_r = rng.normal(size=(2, 3)), rng.uniform(0.1, 0.5, 2)
    env = SpatialEnvironment.create(
        radii, plane_points=a, plane_normals=n, ball_centers=b, ball_radii=big_r
    )
    points = rng.normal(size=(7, n_pts, 3))
    wall, obstacles = env.point_distances(points)
    assert wall.shape == (7, n_pts * 3) and obstacles.shape == (7, n_pts, 2)
    # rounding: ~15 operations (normalising, a difference, a 3-term dot product or a norm)
    # on operands up to the largest centre's norm plus the largest plane point's or ball
    # centre's norm and radius.
    norm = np.linalg.norm
    scale = norm(points, axis=-1).max() + max(norm(a, axis=-1).max(), norm(b, axis=-1).max()) + 1.0
    tolerance = rounding_tolerance(scale, 15)
    for s in range(7):
        for p in range(n_pts):
            for h in range(3):
                unit = n[h] / np.linalg.norm(n[h])
                expected = unit @ (points[s, p] - a[h]) - radii[p]
                # Same dot product, different association: rounding only.
                assert wall[s, p * 3 + h] == pytest.approx(expected, abs=tolerance)
            for k in range(2):
                expected = np.linalg.norm(points[s, p] - b[k]) - big_r[k] - radii[p]
                assert obstacles[s, p, k] == pytest.approx(expected, abs=tolerance)


# --- tangents ------------------------------------------------------------------------


def _regular_points(rng: np.random.Generator, env: SpatialEnvironment, n: int) -> np.ndarray:
    """Sphere centres (n, n_pts, 3) at least MARGIN from every box's surface, edges'
    Voronoi boundaries and medial surfaces, and from every ball's centre, so that every
    distance is smooth within a finite-difference step."""
    margin = 0.02
    kept = []
    while len(kept) < n:
        c = rng.normal(scale=1.0, size=(env.sphere_radii.size, 3))
        near = rng.integers(len(env.box_centers))  # half the spheres about one box
        box_local = rng.uniform(-1.6, 1.6, (env.sphere_radii.size // 2, 3))
        box_local *= env.box_half_sizes[near]
        c[: len(box_local)] = box_local @ env.box_rotations[near].T + env.box_centers[near]
        local = np.einsum("pxi,xij->pxj", c[:, None] - env.box_centers, env.box_rotations)
        excess = np.abs(local) - env.box_half_sizes
        top2 = np.sort(excess, axis=-1)[..., -2:]
        gaps = np.linalg.norm(c[:, None] - env.ball_centers, axis=-1)
        inside = np.all(excess < 0, axis=-1)
        if (
            np.all(np.abs(excess) > margin)
            and np.all(~inside | (top2[..., 1] - top2[..., 0] > margin))
            and np.all(np.abs(local) > margin)
            and np.all(gaps > margin)
        ):
            kept.append(c)
    return np.array(kept)


def test_tangents_match_central_differences():
    rng = np.random.default_rng(3)
    n_pts, n_dir = 4, 3
    env = _random_env(rng, n_pts)
    values = _regular_points(rng, env, 12).reshape(2, 6, n_pts, 3)
    directions = rng.normal(size=(2, 6, n_pts, 3, n_dir))
    got = env.clearances(Dual(values, directions))
    step = 1e-6
    for d in range(n_dir):
        plus = env.clearances(Dual(values + step * directions[..., d]))
        minus = env.clearances(Dual(values - step * directions[..., d]))
        for name in ("wall", "obstacles"):
            fd = (getattr(plus, name).value - getattr(minus, name).value) / (2 * step)
            tangent = getattr(got, name).tangent[..., d]
            # Central differences: truncation h^2 |f'''| / 6 with |f'''| <~ 3 |dir|^3 / d^2
            # (a Euclidean norm at d >= 0.02 m from its kink, |dir| <~ 4) is <~ 8e-8,
            # round-off eps |f| / h <~ 1e-9 (|f| of a few m); measured below 1e-9.
            np.testing.assert_allclose(tangent, fd, rtol=0, atol=2e-7)
    # Both branches of the box distance are exercised: centres inside and outside boxes.
    _, obstacles = env.point_distances(values)
    assert np.any(obstacles[..., 2:] + env.sphere_radii[:, None] < 0)
    assert np.any(obstacles[..., 2:] + env.sphere_radii[:, None] > 0)


def test_box_tangent_regions_of_a_unit_cube():
    env = SpatialEnvironment.create([0.0], box_centers=[0, 0, 0], box_sizes=[1, 1, 1])
    points = np.array([[0.1, 0.3, -0.1], [2.0, 0.1, 0.0], [2.0, 2.0, 0.1], [2.0, -2.0, 2.0]])
    directions = np.broadcast_to(np.eye(3), (4, 3, 3))  # d/dx, d/dy, d/dz
    got = env.clearances(Dual(points[:, None, None, :], directions[:, None, None]))
    grad = got.obstacles.tangent[:, 0, 0, 0, :]
    expected = [
        [0.0, 1.0, 0.0],  # inside: nearest face +y
        [1.0, 0.0, 0.0],  # face region +x
        [np.sqrt(0.5), np.sqrt(0.5), 0.0],  # edge region (+x, +y)
        [1 / np.sqrt(3), -1 / np.sqrt(3), 1 / np.sqrt(3)],  # corner region
    ]
    # rounding: ~10 operations (excesses, a norm, a division, the rotation) on coordinates
    # up to 2 m, for unit vectors.
    np.testing.assert_allclose(grad, expected, rtol=0, atol=rounding_tolerance(2.0, 10))


# --- shapes, orderings and empty environments ----------------------------------------


def test_shapes_and_orderings():
    rng = np.random.default_rng(4)
    n_s, n_t, n_pts, n_dir = 2, 3, 4, 5
    env = _random_env(rng, n_pts)
    assert env.has_wall and env.n_obstacles == 5
    points = rng.normal(size=(n_s, n_t, n_pts, 3))
    directions = rng.normal(size=(n_s, n_t, n_pts, 3, n_dir))
    got = env.clearances(Dual(points, directions))
    assert got.wall.value.shape == (n_s, n_t, n_pts * 2)
    assert got.wall.tangent.shape == (n_s, n_t, n_pts * 2, n_dir)
    assert got.obstacles.value.shape == (n_s, n_t, n_pts, 5)
    assert got.obstacles.tangent.shape == (n_s, n_t, n_pts, 5, n_dir)
    # Sphere-major wall: index p * n_h + h is sphere p against half-space h. One sphere
    # alone takes a matmul of another shape than the batch (other kernels, other rounding):
    # rounding of a 3-term dot product and two subtractions on the coordinates, the
    # plane offsets and the radii; tangents: a 3-term dot product of a unit normal with
    # the directions.
    norm = np.linalg.norm
    largest = norm(points, axis=-1).max() + norm(env.plane_points, axis=-1).max()
    value_tolerance = rounding_tolerance(largest + env.sphere_radii.max(), 6)
    tangent_tolerance = rounding_tolerance(3 * np.abs(directions).max(), 3)
    for p in range(n_pts):
        for h in range(2):
            alone = SpatialEnvironment.create(
                [env.sphere_radii[p]],
                plane_points=env.plane_points[h],
                plane_normals=env.plane_normals[h],
            )
            one = alone.clearances(Dual(points[:, :, p : p + 1], directions[:, :, p : p + 1]))
            np.testing.assert_allclose(
                one.wall.value[..., 0], got.wall.value[..., p * 2 + h], rtol=0, atol=value_tolerance
            )
            np.testing.assert_allclose(
                one.wall.tangent[..., 0, :],
                got.wall.tangent[..., p * 2 + h, :],
                rtol=0,
                atol=tangent_tolerance,
            )
    # Balls first, then boxes, each in the order given.
    balls = SpatialEnvironment.create(
        env.sphere_radii, ball_centers=env.ball_centers, ball_radii=env.ball_radii
    )
    boxes = SpatialEnvironment(
        env.sphere_radii,
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros(0),
        env.box_centers,
        env.box_half_sizes,
        env.box_rotations,
    )
    for part, columns in ((balls, slice(0, 2)), (boxes, slice(2, 5))):
        alone = part.clearances(Dual(points, directions))
        # identity: the same element-wise arithmetic (and einsum of the same shapes) on
        # the same centres and obstacles; only the concatenation differs.
        np.testing.assert_array_equal(alone.obstacles.value, got.obstacles.value[..., columns])
        # The tangents are a matmul over 2 or 3 obstacles instead of 5 (another shape):
        # rounding of a 3-term dot product of a unit gradient with the directions.
        np.testing.assert_allclose(
            alone.obstacles.tangent,
            got.obstacles.tangent[..., columns, :],
            rtol=0,
            atol=tangent_tolerance,
        )
    # Without tangents: the same values, no tangents; point_distances agrees.
    plain = env.clearances(Dual(points))
    assert plain.wall.tangent is None and plain.obstacles.tangent is None
    # identity: both paths call the same _wall, _balls and _boxes on the same centres; the
    # tangents are computed apart from the values.
    np.testing.assert_array_equal(plain.wall.value, got.wall.value)  # identity, above
    np.testing.assert_array_equal(plain.obstacles.value, got.obstacles.value)  # identity, above
    wall, obstacles = env.point_distances(points)
    # identity: point_distances is that same value path.
    np.testing.assert_array_equal(wall, got.wall.value)  # identity, above
    np.testing.assert_array_equal(obstacles, got.obstacles.value)  # identity, above


def test_empty_environment_has_empty_trailing_axes():
    env = SpatialEnvironment.create(np.full(4, 0.05))
    assert not env.has_wall and env.n_obstacles == 0
    points = np.zeros((2, 3, 4, 3))
    got = env.clearances(Dual(points, np.zeros((2, 3, 4, 3, 6))))
    assert got.wall.value.shape == (2, 3, 0) and got.wall.tangent.shape == (2, 3, 0, 6)
    assert got.obstacles.value.shape == (2, 3, 4, 0)
    assert got.obstacles.tangent.shape == (2, 3, 4, 0, 6)
    plain = env.clearances(Dual(points))
    assert plain.wall.value.shape == (2, 3, 0) and plain.obstacles.value.shape == (2, 3, 4, 0)


def test_sphere_count_mismatch_is_rejected():
    env = SpatialEnvironment.create(np.full(4, 0.05))
    with pytest.raises(ValueError, match="expected"):
        env.point_distances(np.zeros((2, 3, 5, 3)))


# --- rotations and the factory -------------------------------------------------------


def test_rotation_from_rpy_matches_explicit_rotations():
    quarter = np.pi / 2
    # Exact quarter turns up to cos(pi/2) ~ 6e-17. rounding: 4-ulp sin/cos and up to two
    # products and a sum per entry, then a 3-term dot product, on unit-size operands.
    tolerance = rounding_tolerance(1.0, 10)
    for rpy, axis, image in (((0, 0, quarter), [1, 0, 0], [0, 1, 0]),
                             ((0, quarter, 0), [1, 0, 0], [0, 0, -1]),
                             ((quarter, 0, 0), [0, 1, 0], [0, 0, 1])):  # fmt: skip
        np.testing.assert_allclose(rotation_from_rpy(*rpy) @ axis, image, rtol=0, atol=tolerance)
    rng = np.random.default_rng(5)
    for rpy in rng.uniform(-np.pi, np.pi, (20, 3)):
        r = rotation_from_rpy(*rpy)
        rz = Rotation.from_euler("z", rpy[2]).as_matrix()
        ry = Rotation.from_euler("y", rpy[1]).as_matrix()
        rx = Rotation.from_euler("x", rpy[0]).as_matrix()
        # rounding: products of unit-scale terms, ~30 operations in all (4-ulp sin/cos, two
        # 3x3 products, scipy's own formula), ~15 for r^T r and the determinant.
        np.testing.assert_allclose(r, rz @ ry @ rx, rtol=0, atol=rounding_tolerance(1.0, 30))
        np.testing.assert_allclose(r.T @ r, np.eye(3), rtol=0, atol=rounding_tolerance(1.0, 30))
        assert np.linalg.det(r) == pytest.approx(1.0, abs=rounding_tolerance(1.0, 15))


def test_factory_normalises_and_stores_half_sizes():
    env = SpatialEnvironment.create(
        [0.1],
        plane_points=[[0, 0, 1]],
        plane_normals=[[0, 0, 2]],
        box_centers=[[0, 0, 0]],
        box_sizes=[[0.2, 0.4, 0.6]],
    )
    # exact: sqrt(4) = 2 is correctly rounded, 0 / 2 and 2 / 2 are exact.
    np.testing.assert_array_equal(env.plane_normals, [[0, 0, 1]])  # exact, above
    # exact: halving a double is exact, fl(0.2) / 2 = fl(0.1) and so on.
    np.testing.assert_array_equal(env.box_half_sizes, [[0.1, 0.2, 0.3]])  # exact, above
    # rounding: rpy 0 gives products of 4-ulp cos(0) and sin(0) values.
    np.testing.assert_allclose(
        env.box_rotations, [np.eye(3)], rtol=0, atol=rounding_tolerance(1.0, 4)
    )
    wall, _ = env.point_distances(np.array([[0.0, 0.0, 3.0]]))
    # rounding: a dot product, the offset and two subtractions on operands up to 3 m.
    assert wall[0] == pytest.approx(1.9, abs=rounding_tolerance(3.0, 6))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"plane_points": [[0, 0, 0]], "plane_normals": [[0, 0, 0]]}, "normal is zero"),
        ({"box_centers": [[0, 0, 0]], "box_sizes": [[0.2, 0.0, 0.3]]}, "box_sizes"),
        ({"box_centers": [[0, 0, 0]], "box_sizes": [[0.2, -0.1, 0.3]]}, "box_sizes"),
        ({"ball_centers": [[0, 0, 0]], "ball_radii": [-0.1]}, "ball_radii"),
        ({"plane_points": [[0, 0, 0]], "plane_normals": np.zeros((2, 3))}, "plane normals"),
    ],
)
def test_factory_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SpatialEnvironment.create([0.1], **kwargs)
