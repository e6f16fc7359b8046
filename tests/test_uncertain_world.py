"""An uncertain world (issue 19, part 3): obstacle centres, radii and plane offsets as
uncertain parameters, mixed with the robot's.

Every statistic is held to an independent computation done here: the arm's joints by
its own forward kinematics (cos/sin of the joint path), the signed distances by their
own formulas, the statistics by the closed form (a wall offset and a radius enter the
distance linearly: exact from order 1), certify's share by the distances of the same
systems computed here, the worst case by the coverage box's quantile.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy import stats
from scipy.interpolate import BSpline
from tests_support import rounding_tolerance

from motionuq.checks.certify import FINE_FACTOR, RESOLUTION, certify, support_grid
from motionuq.checks.montecarlo import sample_parameters
from motionuq.dual import Dual
from motionuq.errors import SpecError
from motionuq.models import environment_of
from motionuq.models.urdf.environment import SpatialEnvironment
from motionuq.models.world import (
    DistinctSystems,
    EnvironmentPath,
    parse_environment_path,
)
from motionuq.nlp.assemble import build, formulation, planning_problem
from motionuq.nlp.formulation import inverse_dynamics_dual
from motionuq.planning.record import plan_record, sobol_section
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem_text

WALL_MEAN, WALL_STD = -0.02, 0.004  # [m] the wall moved away from the arm, normal
RADIUS_LOW, RADIUS_HIGH = 0.20, 0.25  # [m] the circle's radius, uniform
CENTER = (0.75, 0.95)  # [m]

PLANAR = """
name: uncertain-world
system:
  gravity: 1.0
  links: [{{length: 1.0, mass: 1.0}}, {{length: 1.0, mass: 1.0}}]
  payload_mass: 1.0
uncertainty:
  order: {order}
  parameters:
{parameters}
task: {{duration: 1.5, q0: [pi/6, pi/6], qf: [-pi/6, -pi/6], time_points: 21}}
controls: {{control_points: 7, torque_limits: [-10, 10]}}
environment:
  wall: {{point: [0, 0], normal: [1, 0]}}
  obstacles: [{{shape: circle, center: [{cx}, {cy}], radius: 0.23}}]
formulation: {formulation}
constraints: {{mode: {mode}}}
"""
ENVIRONMENT_ONLY = (
    f"    environment.wall.offset: {{distribution: normal, mean: {WALL_MEAN}, "
    f"std: {WALL_STD}}}\n"
    f"    environment.obstacles.0.radius: {{distribution: uniform, low: {RADIUS_LOW}, "
    f"high: {RADIUS_HIGH}}}"
)
CENTER_Y = "    environment.obstacles.0.center.1: {distribution: normal, mean: 0.95, std: 0.02}"
PAYLOAD = "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}"


def planar(parameters: str, order: int = 1, formulation: str = "inverse",
           mode: str = "sigma", center: tuple[float, float] = CENTER) -> object:
    return load_problem_text(PLANAR.format(parameters=parameters, order=order,
                                           formulation=formulation, mode=mode,
                                           cx=center[0], cy=center[1]))


def joints_of(q: np.ndarray) -> np.ndarray:
    """Base, elbow and tip (..., 3, 2) [m] of the unit two-link arm at relative angles q
    (..., 2): computed here, independently of the model."""
    a1, a2 = q[..., 0], q[..., 0] + q[..., 1]
    elbow = np.stack([np.cos(a1), np.sin(a1)], axis=-1)
    tip = elbow + np.stack([np.cos(a2), np.sin(a2)], axis=-1)
    return np.stack([np.zeros_like(elbow), elbow, tip], axis=-2)


def segment_distance(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Distance from points c (..., 2) to the segments a-b (..., 2) (the closest point
    clamped to the segment)."""
    ab, ac = b - a, c - a
    s = np.clip(np.sum(ac * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(ac - s[..., None] * ab, axis=-1)


@pytest.fixture(scope="module")
def environment_only():
    """An inverse-formulation problem with only the wall offset and the radius uncertain,
    at order 1, its initial plan and the record of that plan."""
    built = build(planar(ENVIRONMENT_ONLY))
    problem = planning_problem(built)
    plan = initial_plan(built)
    return built, problem, plan, plan_record(built, plan, "simulated", "", problem=problem)


def test_environment_paths_parse_and_refuse_other_forms() -> None:
    assert parse_environment_path("environment.obstacles.2.center.1") == EnvironmentPath(
        "obstacles", 2, "center", 1)
    assert parse_environment_path("environment.half_spaces.0.offset") == EnvironmentPath(
        "half_spaces", 0, "offset")
    assert parse_environment_path("environment.wall.offset") == EnvironmentPath(
        "wall", None, "offset")
    for bad in ("environment.obstacles.0.centre.1", "environment.obstacles.01.radius",
                "environment.wall", "environment.obstacles.0.center", "environment.floor.0"):
        with pytest.raises(ValueError, match="environment"):
            parse_environment_path(bad)


def test_clearance_statistics_are_exact_from_order_1(environment_only) -> None:
    """A wall offset and a radius enter the signed distance linearly: at order 1 the gPC
    mean and std are the closed form, E[d] = d(E[theta]), std(d) = std(theta) (normal
    offset std; uniform radius (high - low)/sqrt(12)), at every grid time and joint."""
    _, problem, plan, record = environment_only
    q = problem.formulation.path(plan)[0]  # (n_t, 2): the deterministic joint path
    joints = joints_of(q)
    # Wall: joints 1 and 2 (the elbow and the tip), x - offset.
    wall = joints[:, 1:, 0] - WALL_MEAN
    # Rounding: the test's and the model's kinematics (a few ops on 2 m), the order-1 fit
    # over 6 points of sizes up to 2 m.
    tolerance = rounding_tolerance(2.0, 60)
    assert np.max(np.abs(record.wall_mean - wall)) <= tolerance
    assert np.max(np.abs(record.wall_std - WALL_STD)) <= tolerance
    # The circle: each link's distance to its centre minus the mean radius.
    links = segment_distance(joints[:, :-1], joints[:, 1:], np.array(CENTER))
    mean_radius = 0.5 * (RADIUS_LOW + RADIUS_HIGH)
    assert np.max(np.abs(record.obstacle_mean[..., 0] - (links - mean_radius))) <= tolerance
    radius_std = (RADIUS_HIGH - RADIUS_LOW) / np.sqrt(12.0)
    assert np.max(np.abs(record.obstacle_std[..., 0] - radius_std)) <= tolerance


def test_worst_case_covers_the_coverage_box_of_a_normal_offset() -> None:
    """Worst-case mode's wall statistic is the distance at the offset's upper coverage
    quantile, mu + z sigma with z = Phi^-1((1 + coverage)/2) (the one unbounded input);
    the radius (bounded) at its upper end high."""
    built = build(planar(ENVIRONMENT_ONLY, mode="worst-case"))
    problem = planning_problem(built)
    plan = initial_plan(built)
    record = plan_record(built, plan, "simulated", "", problem=problem)
    q = problem.formulation.path(plan)[0]
    joints = joints_of(q)[1:]  # constrained at t > 0
    z = stats.norm.ppf(0.5 * (1.0 + built.constraints.coverage))
    wall = np.min(joints[:, 1:, 0]) - (WALL_MEAN + z * WALL_STD)
    links = segment_distance(joints[:, :-1], joints[:, 1:], np.array(CENTER))
    # The surrogate at 201 points including the box ends; its evaluation rounds at 2 m.
    tolerance = rounding_tolerance(2.0, 60)
    assert abs(record.constraints["min_wall_statistic"] - wall) <= tolerance
    assert abs(record.constraints["min_obstacle_statistic"]
               - (np.min(links) - RADIUS_HIGH)) <= tolerance


def test_only_the_distinct_robots_are_integrated() -> None:
    """Forward formulation, the obstacle alone uncertain: one robot is integrated for every
    collocation sample, the same bits as the deterministic problem's nominal arm (the same
    code path, one sample); the distances differ per sample. With the payload too, as many
    robots as distinct payloads among the nodes."""
    built = build(planar(CENTER_Y, order=2, formulation="forward"))
    uncertain = formulation(built)
    assert isinstance(uncertain.systems, DistinctSystems)
    assert uncertain.systems.distinct.n_samples == 1  # exact: one robot
    plan = initial_plan(built)
    out = uncertain.outputs(plan)
    nominal = formulation(built, deterministic=True).outputs(plan)
    # identity: the nominal arm through the same integrator, one sample each
    np.testing.assert_array_equal(out.states[0], nominal.states[0])  # identity: above
    assert np.all(out.states == out.states[:1])  # identity: the one motion handed to all
    assert np.ptp(out.obstacles[:, -1]) > 0.01  # the centre moves the distances
    mixed = build(planar(PAYLOAD + "\n" + CENTER_Y, order=2, formulation="forward"))
    systems = formulation(mixed).systems
    payloads = np.unique(mixed.gpc.theta[:, 0])
    assert systems.distinct.n_samples == len(payloads) < systems.n_samples  # exact: counts


BEYOND = (2.2, 0.0)  # [m] a circle just beyond the stretched arm's reach (2 m at q = 0)


def test_certify_draws_the_environment() -> None:
    """certify's share of systems breaking a constraint, for a plan whose tip passes
    through the circle's uncertain range (its radius uniform 0.15-0.25 m, 0.2 m beyond the
    stretched arm; the wall offset as above): the distances of the same systems (its
    seeded draw and its support grid) on its fine grid, computed here."""
    radius = "    environment.obstacles.0.radius: {distribution: uniform, low: 0.15, high: 0.25}"
    wall = ENVIRONMENT_ONLY.splitlines()[0]
    built = build(planar(wall + "\n" + radius, center=BEYOND))
    plan = initial_plan(built)
    n = 300
    result = certify(built, plan, n_samples=n, seed=3)
    rng = np.random.default_rng(3)
    theta = np.concatenate([sample_parameters(built, n, rng), support_grid(built)])
    spline = BSpline(built.spline.knots, plan, built.spline.degree)
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    joints = joints_of(spline(fine))  # (n_f, 3, 2)
    wall = np.min(joints[:, 1:, 0], axis=1)[None] - theta[:, :1]  # (m, n_f)
    links = np.min(segment_distance(joints[:, :-1], joints[:, 1:], np.array(BEYOND)), 1)
    circle = links[None] - theta[:, 1:2]
    worst = np.max(np.maximum(-wall, -circle), axis=1)
    assert result.systems == len(theta)  # exact: counts
    # Rounding of both distance computations (size 2 m) near the threshold.
    slack = rounding_tolerance(2.0, 60)
    low = np.mean(worst > RESOLUTION + slack)
    high = np.mean(worst > RESOLUTION - slack)
    assert low <= result.share_geometric_violating <= high
    assert 0.05 < result.share_geometric_violating < 0.95  # the check can fail either way
    assert abs(result.geometric_violation - np.max(worst)) <= slack
    # Worst-case's verdict reads the systems inside the coverage box: the offset (normal)
    # within mu +- z sigma, z = Phi^-1((1 + coverage)/2), the radius (bounded) anywhere.
    z = stats.norm.ppf(0.5 * (1.0 + built.constraints.coverage))
    inside = np.abs(theta[:, 0] - WALL_MEAN) <= z * WALL_STD
    assert abs(result.covered_geometric_violation - np.max(worst[inside])) <= slack


def test_sobol_indices_tell_the_payload_from_the_obstacle() -> None:
    """A joint path (inverse formulation): the payload moves the torques, not the arm, so
    the smallest clearance's spread is the obstacle centre's alone: total index 1 for the
    centre, 0 for the payload (closed form), up to the rounding of the fit."""
    built = build(planar(PAYLOAD + "\n" + CENTER_Y, order=2))
    problem = planning_problem(built)
    outputs = problem.formulation.outputs(initial_plan(built))
    section = sobol_section(problem, outputs)
    row = section["outputs"].index("min_obstacle_clearance")
    total = dict(zip(section["paths"], section["total"][row], strict=True))
    tolerance = 1e-9  # relative variance: (rounding 1e-13 m / spread 1e-2 m)^2 is far below
    assert total["payload_mass"] <= tolerance
    assert total["environment.obstacles.0.center.1"] >= 1.0 - tolerance


def test_the_sampled_environment_is_the_nominal_one_per_sample(environment_only) -> None:
    """environment_of: sample s's distances are those of the nominal environment with
    the sample's values (here computed by the closed form) at one shared geometry."""
    built, problem, plan, _ = environment_only
    theta = np.array([[-0.03, 0.21], [-0.01, 0.24]])
    env = environment_of(built.model, built.environment, theta)
    outputs = problem.formulation.outputs(plan)
    points = outputs.points[:1]
    clear = env.clearances(Dual(points))
    joints = points[0]
    np.testing.assert_allclose(clear.wall.value, joints[None, :, 1:, 0] - theta[:, 0, None, None],
                               rtol=0, atol=rounding_tolerance(2.0, 4))
    links = segment_distance(joints[:, :-1], joints[:, 1:], np.array(CENTER))
    np.testing.assert_allclose(clear.obstacles.value[..., 0],
                               links[None] - theta[:, 1, None, None],
                               rtol=0, atol=rounding_tolerance(2.0, 30))


@pytest.mark.parametrize(
    ("parameter", "message"),
    [
        ("environment.obstacles.1.radius: {distribution: uniform, low: 0.2, high: 0.3}",
         "no obstacle 1"),
        ("environment.obstacles.0.size.0: {distribution: uniform, low: 0.2, high: 0.3}",
         "circle: it has a radius"),
        ("environment.obstacles.0.center.2: {distribution: normal, mean: 0, std: 1}",
         "component 2 out of range"),
        ("environment.half_spaces.0.offset: {distribution: normal, mean: 0, std: 1}",
         "not half_spaces"),
        ("environment.obstacles.0.radius: {distribution: normal, mean: 0.23, std: 0.1}",
         "radius <= 0"),
        ("environment.obstacles.0.center.1: {distribution: normal, mean: 0.95, std: 0.2}",
         "inside the box the constraints cover"),
    ],
)
def test_bad_environment_parameters_are_input_errors(parameter: str, message: str) -> None:
    with pytest.raises(SpecError, match=message):
        planar("    " + parameter)


def test_a_sampled_spatial_environment_is_each_sample_built_alone() -> None:
    """SpatialEnvironment.sampled: sample s's distances and tangents are those of the
    environment created from the file's description with sample s's values (a half-space
    moved along its normal, a sphere's centre and radius, a box's centre and size, the
    obstacles in file order: box, sphere), at one geometry shared by the samples."""
    radii = np.array([0.05, 0.08])
    plane_point, plane_normal = np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.6, 0.8])
    box = dict(center=np.array([0.4, 0.1, 0.2]), size=np.array([0.2, 0.3, 0.25]),
               rpy=np.array([0.1, -0.2, 0.3]))
    ball = dict(center=np.array([-0.3, 0.2, 0.5]), radius=0.12)

    def create(offset: float, box_center: np.ndarray, box_size: np.ndarray,
               ball_center: np.ndarray, ball_radius: float) -> SpatialEnvironment:
        return SpatialEnvironment.create(
            radii, plane_points=[plane_point + offset * plane_normal],
            plane_normals=[plane_normal], ball_centers=[ball_center],
            ball_radii=[ball_radius], box_centers=[box_center], box_sizes=[box_size],
            box_rpy=[box["rpy"]])

    nominal = replace(create(0.0, box["center"], box["size"], ball["center"], ball["radius"]),
                      file_order=(("box", 0), ("ball", 0)))
    paths = (EnvironmentPath("half_spaces", 0, "offset"),
             EnvironmentPath("obstacles", 0, "center", 2),
             EnvironmentPath("obstacles", 0, "size", 1),
             EnvironmentPath("obstacles", 1, "center", 0),
             EnvironmentPath("obstacles", 1, "radius"))
    values = np.array([[0.02, 0.25, 0.35, -0.25, 0.1], [-0.01, 0.15, 0.2, -0.35, 0.15]])
    sampled = nominal.sampled(paths, values)
    rng = np.random.default_rng(0)
    points = Dual(rng.uniform(-0.5, 0.6, (1, 5, 2, 3)), rng.normal(size=(1, 5, 2, 3, 4)))
    got = sampled.clearances(points)
    for s, (offset, cz, sy, bx, br) in enumerate(values):
        alone = create(offset, box["center"] + [0, 0, cz - box["center"][2]],
                       box["size"] + [0, sy - box["size"][1], 0],
                       ball["center"] + [bx - ball["center"][0], 0, 0], br)
        want = alone.clearances(points)
        # Both keep the balls first, then the boxes (the file order maps paths only).
        tolerance = rounding_tolerance(1.0, 40)
        np.testing.assert_allclose(got.wall.value[s], want.wall.value[0], rtol=0, atol=tolerance)
        np.testing.assert_allclose(got.wall.tangent[s], want.wall.tangent[0], rtol=0,
                                   atol=tolerance)
        np.testing.assert_allclose(got.obstacles.value[s], want.obstacles.value[0], rtol=0,
                                   atol=tolerance)
        np.testing.assert_allclose(got.obstacles.tangent[s], want.obstacles.tangent[0],
                                   rtol=0, atol=tolerance)


def test_the_replay_integrates_one_arm_for_an_uncertain_world() -> None:
    """The true dynamics of an open-loop plan with only the obstacle uncertain: every
    system moves as the nominal arm (one reference integration, handed to each), and the
    deterministic problem's replay is the same integration (identity)."""
    from motionuq.checks.replay import true_trajectories

    built = build(planar(CENTER_Y, order=2, formulation="forward"))
    plan = initial_plan(built)
    theta = np.array([[0.9], [0.95], [1.0]])
    motion = true_trajectories(built, plan, theta, built.grid)
    alone = true_trajectories(built, plan, np.empty((1, 0)), built.grid)
    assert motion.states.shape[0] == 3  # exact: one per system
    for s in range(3):  # identity: the one integration of the nominal arm
        np.testing.assert_array_equal(motion.states[s], alone.states[0])  # identity: above
        np.testing.assert_array_equal(motion.points[s], alone.points[0])  # identity: above


def test_a_half_space_offset_is_exact_from_order_1_on_a_urdf_robot() -> None:
    """The Panda's table (half-space z >= 0) moved along its normal by a normal offset
    (mean -1 cm, std 5 mm), order 1: every sphere's wall statistic is the closed form,
    mean z_c - r - mu, std sigma (the distance is linear in the offset), on the path
    the record's geometry places (the same for every sample)."""
    from pathlib import Path

    from motionuq.spec import load_problem

    mean, std = -0.01, 0.005
    path = Path(__file__).resolve().parents[1] / "configs/robots/panda-crate-uncertain.yaml"
    problem = load_problem(path, (
        "uncertainty.order=1", "task.time_points=13",
        "uncertainty.parameters={environment.half_spaces.0.offset: "
        f"{{distribution: normal, mean: {mean}, std: {std}}}}}"))
    built = build(problem)
    planning = planning_problem(built)
    plan = initial_plan(built)
    record = plan_record(built, plan, "simulated", "", problem=planning)
    outputs = planning.formulation.outputs(plan)
    centers = outputs.points[0]  # (n_t, n_pts, 3): one geometry (no uncertain length)
    radii = np.array([sphere.radius for sphere in problem.system.collision])
    want = centers[..., 2] - radii - mean  # (n_t, n_pts): one half-space
    # Rounding: the fit over 6 points of distances up to the arm's height (~1.2 m).
    tolerance = rounding_tolerance(1.5, 60)
    assert np.max(np.abs(record.wall_mean - want)) <= tolerance
    assert np.max(np.abs(record.wall_std - std)) <= tolerance


def test_each_sample_gets_its_own_robots_torques() -> None:
    """A joint path with the payload and the obstacle uncertain: the torques (and their
    tangents) computed once per distinct payload are each sample's own robot's, the
    payload's problem realised one arm per sample along the same path."""
    built = build(planar(PAYLOAD + "\n" + CENTER_Y, order=2))
    inverse = formulation(built)
    plan = initial_plan(built)
    got = inverse.outputs(plan, with_directions=True).torque_dual
    robot = built.model.robot.systems(built.gpc.theta[:, :1])  # one arm per sample
    q, qd, qdd = inverse.joint_path.at(plan, inverse._designs, inverse._tangents)
    n_s = inverse.n_samples

    def every(v: Dual) -> Dual:
        return Dual(np.repeat(v.value[:, None], n_s, axis=1),
                    np.repeat(v.tangent[:, None], n_s, axis=1))

    want = inverse_dynamics_dual(robot, every(q), every(qd), every(qdd))
    # Rounding: the inverse dynamics and its Jacobian products (tens of operations) at the
    # size of the torques and of their tangents (two batches of another composition).
    for have, truth in ((got.value, want.value), (got.tangent, want.tangent)):
        tolerance = rounding_tolerance(float(np.max(np.abs(truth))), 100)
        assert np.max(np.abs(have - np.moveaxis(truth, 1, 0))) <= tolerance
    assert np.ptp(got.value[:, -1, 0]) > 0.1  # the payload moves the torques
