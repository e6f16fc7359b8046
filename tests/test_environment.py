"""Signed distances of the planar arm to the wall and to circles against independent answers.

`motionuq.models.planar.environment.Environment`: `wall_distances` (moving joints to the
wall line, positive on the allowed side), `obstacle_distances` (every link segment to
every circle: distance of the centre to the segment minus the radius) and `clearances`
(the same values with tangents by the chain rule). Checked against a brute-force minimum
over dense points on each segment, hand-computed cases, and central finite differences.
"""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.dual import Dual
from motionuq.models.planar.environment import Environment
from motionuq.nlp.assemble import build
from motionuq.spec import load_problem_text

BRUTE_POINTS = 20_001  # points on each segment, both ends included


def _env(centers, radii, wall_point=None, wall_normal=None) -> Environment:
    return Environment(
        None if wall_point is None else np.asarray(wall_point, float),
        None if wall_normal is None else np.asarray(wall_normal, float),
        np.asarray(centers, float).reshape(-1, 2),
        np.asarray(radii, float),
    )


def _random_arms(rng: np.random.Generator, n_s: int, n_t: int, n_links: int) -> np.ndarray:
    """Base, joint and tip positions (n_s, n_t, n_links + 1, 2) of random planar chains."""
    angles = np.cumsum(rng.uniform(-np.pi, np.pi, (n_s, n_t, n_links)), axis=-1)
    lengths = rng.uniform(0.3, 1.2, (n_s, n_t, n_links))
    steps = lengths[..., None] * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    base = rng.uniform(-0.5, 0.5, (n_s, n_t, 1, 2))
    return np.concatenate([base, base + np.cumsum(steps, axis=-2)], axis=-2)


def _brute_force(joints: np.ndarray, env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """min over BRUTE_POINTS even points of each segment of |p - c| - r, shape
    (..., n_links, n_obs), and the spacing of those points (..., n_links, 1) [m]."""
    s = np.linspace(0.0, 1.0, BRUTE_POINTS)
    start, end = joints[..., :-1, :], joints[..., 1:, :]
    out = np.empty((*start.shape[:-1], env.n_obstacles))
    for index in np.ndindex(start.shape[:-1]):
        a, b = start[index], end[index]
        points = a + s[:, None] * (b - a)  # (BRUTE_POINTS, 2)
        gap = points[:, None, :] - env.centers  # (BRUTE_POINTS, n_obs, 2)
        out[index] = np.min(np.sqrt(np.sum(gap**2, axis=-1)), axis=0) - env.radii
    spacing = np.linalg.norm(end - start, axis=-1)[..., None] / (BRUTE_POINTS - 1)
    return out, spacing


# ---------------------------------------------------------------------------- brute force


def test_link_circle_distances_match_brute_force_over_dense_points():
    """The closest point of a segment is within half a spacing h/2 of a sampled one, so
    the brute-force minimum is >= the exact distance and exceeds it by at most h/2 (the
    distance is 1-Lipschitz in the point): a two-sided bound, exact in real arithmetic,
    with both sides' rounding allowed on top (rule 4 of tests/README.md)."""
    rng = np.random.default_rng(11)
    joints = _random_arms(rng, 3, 4, 3)
    env = _env(rng.uniform(-2.0, 2.0, (5, 2)), rng.uniform(0.05, 0.6, 5))
    exact = env.obstacle_distances(joints)
    assert exact.shape == (3, 4, 3, 5)
    brute, spacing = _brute_force(joints, env)
    excess = brute - exact
    # rounding: ~20 operations (differences, a projection, squares, a square root) on
    # coordinates up to the arms' reach plus the circles' offsets.
    scale = np.abs(joints).max() + np.abs(env.centers).max()
    tolerance = rounding_tolerance(scale, 20)
    assert np.all(excess >= -tolerance), np.min(excess)
    assert np.all(excess <= spacing / 2 + tolerance), np.max(excess - spacing / 2)
    # Both signs occur (links through circles and clear of them): the check means something.
    assert np.any(exact < 0) and np.any(exact > 0)
    # clearances gives the same values, with and without tangents.
    # identity: without tangents clearances calls obstacle_distances on the same joints.
    np.testing.assert_array_equal(env.clearances(Dual(joints)).obstacles.value, exact)
    # With tangents it takes another formula of the same distance (np.sum and np.clip
    # instead of explicit sums and np.where): rounding, as above.
    with_tangent = env.clearances(Dual(joints, np.zeros((*joints.shape, 1)))).obstacles.value
    np.testing.assert_allclose(with_tangent, exact, rtol=0, atol=tolerance)


def test_point_obstacle_distances_are_centre_distances_minus_radius():
    env = _env([[0.0, 0.0], [3.0, 4.0]], [1.0, 2.0])
    points = np.array([[0.0, 2.0], [3.0, 0.0]])
    # rounding: a difference, two squares, a sum, a square root and the radius on
    # coordinates up to 4 m.
    np.testing.assert_allclose(
        env.point_obstacle_distances(points), [[1.0, np.hypot(3, 2) - 2], [2.0, 2.0]],
        rtol=0, atol=rounding_tolerance(4.0, 6),
    )  # fmt: skip


# ---------------------------------------------------------------------------- hand cases


def _one_link(a, b) -> np.ndarray:
    """A one-link chain (1, 1, 2, 2): base a, tip b."""
    return np.array([[[a, b]]], dtype=float)


@pytest.mark.parametrize(
    ("a", "b", "center", "radius", "expected"),
    [
        # Tangent contact: the segment touches the circle at (0, 0).
        ((-1.0, 0.0), (1.0, 0.0), (0.0, 0.5), 0.5, 0.0),
        # Closest point at the far end b = (1, 0): sqrt(1^2 + 1^2) - 0.5.
        ((0.0, 0.0), (1.0, 0.0), (2.0, 1.0), 0.5, np.sqrt(2.0) - 0.5),
        # Closest point at the near end a, the centre behind it.
        ((0.0, 0.0), (1.0, 0.0), (-3.0, -4.0), 1.0, 4.0),
        # Through the circle: -(r - distance of the centre to the segment's line).
        ((-1.0, 0.1), (1.0, 0.1), (0.0, 0.0), 0.5, -(0.5 - 0.1)),
        # Through the centre: -r.
        ((-1.0, -1.0), (1.0, 1.0), (0.0, 0.0), 0.3, -0.3),
        # The infinite line passes through the circle, the finite segment does not: the
        # distance is to the end (1, 0), not the line's -0.5.
        ((1.0, 0.0), (2.0, 0.0), (0.0, 0.0), 0.5, 0.5),
        # Same with the segment reversed, and one off the axis.
        ((2.0, 0.0), (1.0, 0.0), (0.0, 0.0), 0.5, 0.5),
        ((1.0, 1.0), (2.0, 2.0), (0.0, 0.0), 0.5, np.sqrt(2.0) - 0.5),
    ],
    ids=["tangent", "far-end", "near-end", "through", "through-centre", "line-only",
         "line-only-reversed", "line-only-diagonal"],
)  # fmt: skip
def test_hand_cases(a, b, center, radius, expected):
    env = _env([center], [radius])
    joints = _one_link(a, b)
    # rounding: ~20 operations (a projection with one division, squares, a square root)
    # on coordinates up to the largest given here (5 m).
    tolerance = rounding_tolerance(max(np.abs([*a, *b, *center])), 20)
    np.testing.assert_allclose(
        env.obstacle_distances(joints)[0, 0, 0, 0], expected, rtol=0, atol=tolerance
    )
    np.testing.assert_allclose(
        env.clearances(Dual(joints)).obstacles.value[0, 0, 0, 0], expected, rtol=0, atol=tolerance
    )


def test_each_link_gets_its_own_distance():
    """Three links of an L-shaped chain against one circle near the middle link only."""
    joints = np.array([[[[0, 0], [2, 0], [2, 2], [0, 2]]]], dtype=float)
    env = _env([[2.5, 1.0]], [0.25])
    # rounding: as in the hand cases, on coordinates up to 2.5 m.
    np.testing.assert_allclose(
        env.obstacle_distances(joints)[0, 0, :, 0],
        [np.hypot(0.5, 1.0) - 0.25, 0.25, np.hypot(0.5, 1.0) - 0.25],
        rtol=0, atol=rounding_tolerance(2.5, 20),
    )  # fmt: skip


# ---------------------------------------------------------------------------- wall


def test_wall_distance_sign_and_moving_joints_only():
    """x >= 0 allowed: a joint at x = 0.3 is +0.3, at x = -0.2 is -0.2; the base (here
    deliberately on the wrong side) has no distance."""
    env = _env(np.empty((0, 2)), np.empty(0), wall_point=[0.0, 0.0], wall_normal=[1.0, 0.0])
    joints = np.array([[[[-5.0, 0.0], [0.3, 7.0], [-0.2, -1.0]]]])
    # exact: x - 0, times 1, plus y times 0: every operation is exact.
    np.testing.assert_array_equal(env.wall_distances(joints), [[[0.3, -0.2]]])  # exact, above
    # exact: the same, through clearances.
    np.testing.assert_array_equal(env.clearances(Dual(joints)).wall.value, [[[0.3, -0.2]]])


def test_wall_distance_of_an_oblique_wall():
    """Wall through (1, 0) with unit normal (1, 1)/sqrt 2: (2, 1) lies sqrt 2 inside,
    (0, 0) lies 1/sqrt 2 outside, (1, 0) on the line."""
    normal = np.array([1.0, 1.0]) / np.sqrt(2.0)
    env = _env(np.empty((0, 2)), np.empty(0), wall_point=[1.0, 0.0], wall_normal=normal)
    joints = np.array([[[[9.0, 9.0], [2.0, 1.0], [0.0, 0.0], [1.0, 0.0]]]])
    # rounding: the normal (a square root, a division), a difference and a 2-term dot
    # product on coordinates up to 2 m (the base at 9 m has no distance).
    np.testing.assert_allclose(
        env.wall_distances(joints), [[[np.sqrt(2.0), -1 / np.sqrt(2.0), 0.0]]],
        rtol=0, atol=rounding_tolerance(2.0, 6),
    )  # fmt: skip


PROBLEM = """\
name: wall-normal
system:
  links: [{length: 1.0, mass: 1.0}, {length: 1.0, mass: 1.0}]
task: {duration: 1.0, q0: [0.2, 0.1], qf: [0.2, 0.1]}
controls: {control_points: 6}
environment:
  wall: {point: [-0.5, 0], normal: [3, 0]}
  obstacles: [{shape: circle, center: [0.0, 3.0], radius: 0.5}]
"""


def test_a_non_unit_wall_normal_in_a_file_gives_metric_distances():
    """normal [3, 0] in the file: the distances are in metres, not three times them."""
    env = build(load_problem_text(PROBLEM)).environment
    joints = np.array([[[[0.0, 0.0], [1.0, 0.0], [0.25, 2.0]]]])
    # rounding: normalising the file's normal, a difference and a 2-term dot product on
    # coordinates up to 2 m.
    np.testing.assert_allclose(
        env.wall_distances(joints), [[[1.5, 0.75]]], rtol=0, atol=rounding_tolerance(2.0, 6)
    )


def test_no_wall_gives_empty_wall_distances():
    env = _env([[0.0, 0.0]], [0.1])
    joints = _random_arms(np.random.default_rng(0), 2, 3, 2)
    assert env.wall_distances(joints).shape == (2, 3, 0)
    clear = env.clearances(Dual(joints, np.ones((*joints.shape, 4))))
    assert clear.wall.value.shape == (2, 3, 0) and clear.wall.tangent.shape == (2, 3, 0, 4)


# ---------------------------------------------------------------------------- tangents


def test_clearance_tangents_match_central_differences_of_the_values():
    """Tangents along random directions of the points against central differences of the
    values (steps 1e-5 and 2e-5 m). The distances are smooth wherever the projection is not at the
    switch between interior and end point and the distance is not 0, which random
    configurations avoid."""
    rng = np.random.default_rng(5)
    n_dir = 3
    joints = _random_arms(rng, 2, 3, 3)
    directions = rng.normal(size=(*joints.shape, n_dir))
    env = _env(
        rng.uniform(-2.0, 2.0, (4, 2)), rng.uniform(0.05, 0.4, 4),
        wall_point=[0.1, -0.2], wall_normal=[0.6, 0.8],
    )  # fmt: skip
    clear = env.clearances(Dual(joints, directions))
    # Central differences at h and 2h. Their error is the truncation h^2 |f'''| / 6 (0 for
    # the wall distance, which is linear in the points; for a circle it is estimated by
    # Richardson: (D(2h) - D(h)) / 3 to leading order, safety 2) plus the values' rounding
    # over the step: each value is ~20 operations (differences, a projection, squares, a
    # square root; the shifted points rounded once more) on coordinates up to the scale
    # below, two values over 2h: rounding_tolerance(scale, 20) / h. h = 1e-5 m keeps both
    # small; a wrong chain rule is off by order one (tangents up to ~3).
    h = 1e-5
    scale = np.abs(joints).max() + 2 * h * np.abs(directions).max() + np.abs(env.centers).max()
    noise = rounding_tolerance(scale, 20) / h
    for d in range(n_dir):
        fd = {}
        for step in (h, 2 * h):
            plus = env.clearances(Dual(joints + step * directions[..., d]))
            minus = env.clearances(Dual(joints - step * directions[..., d]))
            fd[step] = (
                (plus.wall.value - minus.wall.value) / (2 * step),
                (plus.obstacles.value - minus.obstacles.value) / (2 * step),
            )
        np.testing.assert_allclose(clear.wall.tangent[..., d], fd[h][0], rtol=0, atol=noise)
        truncation = float(np.max(np.abs(fd[2 * h][1] - fd[h][1]))) / 3
        np.testing.assert_allclose(
            clear.obstacles.tangent[..., d], fd[h][1], rtol=0, atol=2 * truncation + noise
        )
    assert np.max(np.abs(clear.obstacles.tangent)) > 0.1  # the directions move the links


def test_clearance_tangent_at_an_end_point_is_the_unit_vector_from_the_end():
    """Closest point at the tip b: dd/db = -(c - b)/|c - b|, dd/da = 0."""
    env = _env([[2.0, 1.0]], [0.5])
    joints = _one_link((0.0, 0.0), (1.0, 0.0))
    tangent = np.zeros((*joints.shape, 4))
    tangent[0, 0, 0, 0, 0] = tangent[0, 0, 0, 1, 1] = 1.0  # a_x, a_y
    tangent[0, 0, 1, 0, 2] = tangent[0, 0, 1, 1, 3] = 1.0  # b_x, b_y
    derivative = env.clearances(Dual(joints, tangent)).obstacles.tangent[0, 0, 0, 0]
    # rounding: ~10 operations (the gap, its norm, a division, the chain rule) on
    # coordinates up to 2 m, for a unit vector.
    np.testing.assert_allclose(
        derivative,
        [0.0, 0.0, -1 / np.sqrt(2.0), -1 / np.sqrt(2.0)],
        rtol=0,
        atol=rounding_tolerance(2.0, 10),
    )
