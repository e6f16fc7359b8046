"""Outputs of a spatial robot: 3-D tip statistics through the record, reports, HDF5,
Monte Carlo, certify and figures.

The Panda (tests/data/urdf-problems/panda.yaml) on 11 grid points, open loop (uncertain
states and tip) at its default guess, with two uncertain payload parameters at order 1
(n_b = 3, n_cp = 9) so that the Sobol section exists; statistics are recorded, not
solved for (the record of a plan is what the outputs read, whatever its status). One
end-to-end `solve` of the inverse formulation (11 grid points) writes the file and
the figures. Every number is checked against the record arrays or an independent
computation (Pinocchio's forward kinematics, a least-squares fit by lstsq, numpy moments).
The figures are checked by what they draw, as `plot_plan` hands them to save
(tests/figure_support.py): their artists' data against the record, Pinocchio's stick
figure and scipy's rotation of a box's rpy, and their pixels where the band must be.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from figure_support import (
    assert_band_shows,
    box_edges_by_scipy,
    captured,
    lines,
    match_segments,
    png_pixels,
    share_of,
    stick_figure,
)
from integration_bounds import TIGHTER_RUN_FACTOR
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import to_rgb
from matplotlib.patches import Circle, Polygon
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation
from tests_support import ROOT, rounding_tolerance

from motionuq.checks.certify import certify
from motionuq.checks.montecarlo import compare, monte_carlo, sample_parameters
from motionuq.checks.replay import true_trajectories
from motionuq.commands import workflows
from motionuq.models.reference import REFERENCE_ATOL, REFERENCE_RTOL
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5
from motionuq.output.figures import plan as plan_module
from motionuq.output.figures import plot_plan
from motionuq.output.figures.pareto import _std_norm
from motionuq.output.figures.style import ARM_COLOR, OBSTACLE_COLOR, START_COLOR, TIP_COLOR
from motionuq.output.figures.workspace3d import (
    box_edges,
    half_space_patch,
    robot_points,
    workspace3d_figure,
)
from motionuq.output.report import plan_summary, plan_summary_dict, summary_rows, tip_table
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import dump_problem, load_problem, load_problem_text
from motionuq.spec.schema import Box, HalfSpace

PANDA = ROOT / "tests" / "data" / "urdf-problems" / "panda.yaml"
TWO = (
    "uncertainty.parameters={payload.mass: {distribution: uniform, low: 0.5, high: 1.5}, "
    "payload.com.2: {distribution: uniform, low: 0.08, high: 0.12}}"
)
OPEN_LOOP = ("task.time_points=11", "uncertainty.order=1", TWO)
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def open_loop():
    """(built, control points, record) of the Panda's open-loop default guess."""
    built = build(load_problem(PANDA, overrides=OPEN_LOOP))
    control_points = initial_plan(built)
    record = plan_record(built, control_points, "not-converged", "a guess, not solved")
    return built, control_points, record


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """The end-to-end inverse solve: (its output folder, the command's output, {file name:
    the Figure handed to save})."""
    out = tmp_path_factory.mktemp("panda")
    overrides = ("formulation=inverse", "task.time_points=11", "uncertainty.order=1")
    output, figures = captured(
        plan_module, lambda: workflows.solve(PANDA, out, overrides, figures=True)
    )
    return out, output, figures


def _tip_by_pinocchio(built, q: np.ndarray) -> np.ndarray:
    """The end-effector point (..., 3) [m] of joint angles q (..., 7): Pinocchio's frame
    placement of the end-effector frame applied to its offset."""
    system = built.problem.system
    reduced = built.model.robot.model
    data = reduced.createData()
    frame = reduced.getFrameId(system.end_effector.frame)
    offset = np.asarray(system.end_effector.offset, dtype=float)
    flat = q.reshape(-1, q.shape[-1])
    out = np.empty((len(flat), 3))
    for k, pose in enumerate(flat):
        pin.forwardKinematics(reduced, data, pose)
        placement = pin.updateFramePlacement(reduced, data, frame)
        out[k] = placement.translation + placement.rotation @ offset
    return out.reshape(*q.shape[:-1], 3)


def _lstsq_coefficients(built, values: np.ndarray) -> np.ndarray:
    """gPC coefficients (n_b, ...) of per-sample values (n_cp, ...) by numpy's lstsq."""
    gpc = built.gpc
    psi = gpc.basis.evaluate(gpc.nodes)
    weights = gpc.fit.weights if gpc.fit.weights is not None else np.ones(len(psi))
    root = np.sqrt(weights)[:, None]
    flat = values.reshape(len(values), -1)
    return np.linalg.lstsq(root * psi, root * flat, rcond=None)[0].reshape(-1, *values.shape[1:])


def _png_size(path: Path) -> tuple[int, int]:
    """(width, height) [px] from a PNG's IHDR chunk (checks the signature first)."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG_SIGNATURE, path
    assert head[12:16] == b"IHDR", path
    return struct.unpack(">II", head[16:24])


# ---------------------------------------------------------------------------- statistics


def test_tip_statistics_are_three_dimensional(open_loop):
    """Tip mean and std (n_t, 3) against Pinocchio's tip of every sample's propagated
    joint angles, fitted by lstsq; the terminal error is tip(q_f) - mean tip(t_f) and the
    terminal variance the trace of its covariance, sum of the three variances. rtol 1e-9
    (atol 1e-12 m): two fits of the same values and two forward kinematics agree to
    rounding times the fit's O(1) condition number."""
    built, control_points, record = open_loop
    n_t = len(built.grid)
    assert record.tip_mean.shape == record.tip_std.shape == (n_t, 3)
    assert record.terminal_error_mean.shape == record.terminal_error_std.shape == (3,)
    states = planning_problem(built).evaluate(control_points).outputs.states
    tips = _tip_by_pinocchio(built, states[..., :7])  # (n_cp, n_t, 3)
    c = _lstsq_coefficients(built, tips)
    mean, std = c[0], np.sqrt(np.sum(c[1:] ** 2, axis=0))
    np.testing.assert_allclose(record.tip_mean, mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(record.tip_std, std, rtol=1e-9, atol=1e-12)
    target = _tip_by_pinocchio(built, np.asarray(built.problem.task.qf, dtype=float))
    np.testing.assert_allclose(record.terminal_error_mean, target - mean[-1], rtol=1e-9,
                               atol=1e-12)  # fmt: skip
    assert np.all(record.terminal_error_std > 0)  # every axis varies with the payload
    assert record.objective["terminal_variance"] == pytest.approx(np.sum(std[-1] ** 2),
                                                                  rel=1e-9)  # fmt: skip


def test_sobol_section_has_the_z_error(open_loop):
    """First-order and total indices of the terminal error along x, y and z, from lstsq
    coefficients: at order 1 every term depends on one parameter, so first = total =
    c_i^2 / sum_j c_j^2. rtol 1e-9 as above."""
    built, control_points, record = open_loop
    section = record.sections["sobol"]
    assert section["outputs"][:3] == ["terminal_error_x", "terminal_error_y",
                                      "terminal_error_z"]  # fmt: skip
    tips = planning_problem(built).evaluate(control_points).outputs.tip[:, -1, :]
    c = _lstsq_coefficients(built, tips)  # (3, 3): basis term, axis
    share = (c[1:] ** 2 / np.sum(c[1:] ** 2, axis=0)).T  # (axis, parameter)
    np.testing.assert_allclose(section["first"][:3], share, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(section["total"][:3], share, rtol=1e-9, atol=1e-12)


def test_reports_show_three_coordinates(open_loop):
    """`show`'s rows, the tip table and the JSON summary carry all three coordinates, each
    the record's number at 6 significant digits."""
    _, _, record = open_loop
    rows = dict(summary_rows(record))

    def numbers(text: str) -> list[float]:
        return [float(v) for v in text.strip("()").split(",")]

    for key, values in (("terminal error mean [m]", record.terminal_error_mean),
                        ("terminal error std [m]", record.terminal_error_std)):  # fmt: skip
        # exact: both sides parse the same 6-significant-digit decimal string
        np.testing.assert_array_equal(numbers(rows[key]), [float(f"{v:.6g}") for v in values])

    lines = tip_table(record, n_rows=3).splitlines()
    assert lines[0].split() == ["t", "[s]", "tip", "x", "mean", "[m]", "x", "std", "[m]",
                                "tip", "y", "mean", "[m]", "y", "std", "[m]", "tip", "z",
                                "mean", "[m]", "z", "std", "[m]"]  # fmt: skip
    for line, index in zip(lines[2:], (0, 5, 10), strict=True):
        cells = [float(v) for v in line.split()]
        expected = [record.time[index]]
        for d in range(3):
            expected += [record.tip_mean[index, d], record.tip_std[index, d]]
        # exact: both sides parse the same 6-significant-digit decimal string
        np.testing.assert_array_equal(cells, [float(f"{v:.6g}") for v in expected])  # exact, above

    summary = json.loads(json.dumps(plan_summary_dict(record)))
    # identity: a JSON round trip (a float's repr reads back to the same float)
    np.testing.assert_array_equal(summary["terminal_error_mean"], record.terminal_error_mean)
    assert summary["constraints"]["joint_violation"] == record.constraints["joint_violation"]
    text = plan_summary(record)
    rows = dict(line.split("  ", 1) for line in text.splitlines() if "  " in line)
    assert rows["joint limit violation"].strip() == (
        f"{record.constraints['joint_violation']:.6g} rad or rad/s")  # fmt: skip
    assert rows["true-dynamics replay error"].strip() == (
        f"{record.attrs['replay_state_error']:.6g} rad or rad/s")  # fmt: skip


def test_the_result_file_keeps_three_coordinates(open_loop, tmp_path):
    _, _, record = open_loop
    back = hdf5.read_plan(hdf5.write_plan(tmp_path / "panda.h5", record))
    for name in ("tip_mean", "tip_std", "terminal_error_mean", "terminal_error_std"):
        # identity: an HDF5 round trip
        np.testing.assert_array_equal(getattr(back, name), getattr(record, name))  # identity, above
    assert back.tip_mean.shape[1] == 3
    assert list(back.sections["sobol"]["outputs"]) == record.sections["sobol"]["outputs"]
    assert back.constraints["joint_violation"] == record.constraints["joint_violation"]
    assert back.attrs["replay_state_error"] == record.attrs["replay_state_error"]


def test_monte_carlo_is_three_dimensional(open_loop):
    """Monte Carlo's tip moments (n_t, 3) are the plain sample mean and std (ddof 1) of
    the same systems' true tips (its shifted power sums against numpy; 1e-9 relative to
    the spread: the shift keeps them of the spread's order)."""
    built, control_points, record = open_loop
    mc = monte_carlo(built, control_points, n_samples=5, seed=4)
    theta = sample_parameters(built, 5, np.random.default_rng(4))
    tips = true_trajectories(built, control_points, theta, built.grid).tip
    assert mc.tip_mean.shape == mc.tip_std.shape == (len(built.grid), 3)
    spread = np.max(np.std(tips, axis=0)) + 1e-300
    np.testing.assert_allclose(mc.tip_mean, tips.mean(axis=0), rtol=0, atol=1e-9 * spread)
    np.testing.assert_allclose(mc.tip_std, tips.std(axis=0, ddof=1), rtol=0,
                               atol=1e-9 * spread)  # fmt: skip
    comparison = compare(record, mc)
    largest = np.max(np.abs(record.tip_mean - mc.tip_mean))
    # A difference of coordinates of ~1 m: rounded at 1 m's ulp.
    bound = rounding_tolerance(1.0, 2)
    assert comparison.tip_mean_max_error == pytest.approx(largest, rel=0, abs=bound)


def test_certify_reports_a_three_dimensional_terminal_error():
    """The nominal Panda (a deterministic problem: one system) under the open-loop guess:
    certify's terminal error (3,) is the tip at q_f minus the true final tip, from an
    integration of our own (scipy DOP853, in one piece) and Pinocchio's tip, within both
    integrations' errors carried to the tip by the joints' levers."""
    built = build(load_problem(PANDA, overrides=("uncertainty=null", "task.time_points=11")))
    control_points = initial_plan(built)
    result = certify(built, control_points)
    assert result.terminal_error_mean.shape == result.terminal_error_std.shape == (3,)
    systems = built.model.nominal()
    spline = built.spline.spline(control_points)
    n = len(built.model.q0)

    def final_angles(rtol: float, atol: float) -> np.ndarray:
        solution = solve_ivp(lambda t, x: systems.state_derivative(x[None], spline(t)[None])[0],
                             (0.0, built.duration), systems.x0[0], method="DOP853", rtol=rtol,
                             atol=atol)  # fmt: skip
        return solution.y[:n, -1]

    # certify integrates at REFERENCE_RTOL / ATOL: its error at most 3 |run - 10x tighter
    # run| for our run at those tolerances, and the tighter run's (our reference) at most 2
    # |run - tighter run| (integration_bounds.TIGHTER_RUN_FACTOR; E(loose) <= |loose -
    # tight| + E(tight)), per joint: 5 |run - tighter run|. An angle error dq_j moves the
    # tip by at most the distance from joint j's axis to the tip (<= the reach) times
    # |dq_j|: to first order the tip is off by at most reach x sum_j |dq_j|. Plus the
    # rounding of both forward kinematics (~100 operations on coordinates up to the reach).
    loose = final_angles(REFERENCE_RTOL, REFERENCE_ATOL)
    tight = final_angles(REFERENCE_RTOL / 10, REFERENCE_ATOL / 10)
    angle_error = (1 + 2 * TIGHTER_RUN_FACTOR) * np.abs(loose - tight)
    reach = built.model.reach
    bound = reach * float(np.sum(angle_error)) + rounding_tolerance(reach, 2 * 100)
    assert bound < 1e-3  # far below the terminal error itself (below)
    final_tip = _tip_by_pinocchio(built, tight)
    target = _tip_by_pinocchio(built, np.asarray(built.problem.task.qf, dtype=float))
    assert np.linalg.norm(target - final_tip) > 100 * bound
    np.testing.assert_allclose(result.terminal_error_mean, target - final_tip, rtol=0,
                               atol=bound)  # fmt: skip
    assert result.terminal_error_max_norm == pytest.approx(
        np.linalg.norm(result.terminal_error_mean), rel=1e-12)  # fmt: skip


# ---------------------------------------------------------------------------- figures


def test_a_solve_writes_the_spatial_figures(solved):
    """The command's figures: four valid PNGs of a sensible size (the workspace: a 3-D
    view and three projections, 13 x 11 in at 150 dpi before cropping) and the scene's
    HTML page (tests/test_workspace_html.py checks its content); the workspace it wrote
    draws the solved record (`_check_workspace_data`)."""
    _, output, figures = solved
    assert output.record.status == "converged", output.record.message
    names = {path.name for path in output.figures}
    assert names == {f"panda-table-{kind}.png" for kind in ("joints", "tip", "workspace",
                                                             "torques")} | {
        "panda-table-workspace.html"}  # fmt: skip
    pngs = [path for path in output.figures if path.suffix == ".png"]
    sizes = {path.name.split("-")[-1]: _png_size(path) for path in pngs}
    width, height = sizes["workspace.png"]
    assert 1200 <= width <= 2100 and 1100 <= height <= 1800
    for kind in ("joints.png", "tip.png", "torques.png"):
        width, height = sizes[kind]
        assert 800 <= width <= 2500 and 500 <= height <= 1800, (kind, width, height)
    for path in pngs:  # not blank: no one colour covers 99 % of it
        image = png_pixels(path)
        assert share_of(image, image[0, 0]) < 0.99, f"{path.name} is blank"
    assert output.record.tip_mean.shape[1] == 3
    problem = load_problem_text(output.record.problem_yaml)
    _check_workspace_data(figures["panda-table-workspace.png"], build(problem), output.record,
                          problem, problem.constraints.sigma_factor)  # fmt: skip


def _pose_by_pinocchio(built, q: np.ndarray) -> np.ndarray:
    """The stick figure (..., n + 2, 3) [m] at joint angles q (..., n), by Pinocchio
    (`figure_support.stick_figure`)."""
    effector = built.problem.system.end_effector
    return stick_figure(built.model.robot.model, effector.frame, effector.offset, q)


# A turned box and a band of 2 std, so that the figure's rotation and factor k show.
TURNED = (0.3, -0.2, 0.7)
K = 2.0
# Coordinates of at most ~1.5 m through at most ~200 operations (7 chained joint
# placements, each a few rotations of 4-ulp sin/cos) on either side.
FIGURE_TOLERANCE = rounding_tolerance(1.5, 200)


@pytest.fixture(scope="module")
def drawn(open_loop, tmp_path_factory):
    """The open-loop record (its box turned by TURNED, band k = K) drawn by `plot_plan`:
    (built, record, problem, written paths, {file name: the Figure handed to save})."""
    built, _, record = open_loop
    problem = load_problem(PANDA, overrides=OPEN_LOOP)
    sphere, box = problem.environment.obstacles
    turned = dataclasses.replace(box, rpy=TURNED)
    environment = dataclasses.replace(problem.environment, obstacles=(sphere, turned))
    problem = dataclasses.replace(problem, environment=environment,
                                  constraints=dataclasses.replace(problem.constraints,
                                                                  sigma_factor=K))  # fmt: skip
    record = dataclasses.replace(record, problem_yaml=dump_problem(problem))
    out = tmp_path_factory.mktemp("open")
    written, figures = captured(plan_module, lambda: plot_plan(record, out, "open"))
    return built, record, load_problem_text(record.problem_yaml), written, figures


def _check_workspace_data(fig, built, record, problem, k: float) -> None:
    """The spatial workspace figure draws the record: in the 3-D view the tip mean path,
    the per-time segments mean ± k·std along x, y and z, the robot (Pinocchio's stick
    figure) at 5 grid times, the target pose at q_f, the ball (a mesh on its surface), the
    boxes' edges (rotated by scipy's rpy), the half-space plane's patch (in its plane, as
    wide as the view); in each projection the same path, the per-time ellipses of
    semi-axes k·std, the poses, the boxes' projected edges, the ball's circle and an
    edge-on plane as a line with its forbidden side shaded. Every panel shows one cube
    holding all of that."""
    tol = FIGURE_TOLERANCE
    mean, band = record.tip_mean, k * record.tip_std
    ax3, *panels = fig.axes
    assert ax3.name == "3d"
    assert [ax.get_title() for ax in panels] == ["top view (x-y)", "front view (x-z)",
                                                 "side view (y-z)"]  # fmt: skip
    (path,) = lines(ax3, color=TIP_COLOR)
    np.testing.assert_allclose(np.column_stack(path.get_data_3d()), mean, rtol=0, atol=tol)
    instants = [0, 2, 5, 8, 10]  # 5 times evenly spread over the 11 grid times
    poses = lines(ax3, marker="o")
    assert [to_rgb(p.get_color()) for p in poses] == [to_rgb(START_COLOR)] + [
        to_rgb(ARM_COLOR)] * 4  # fmt: skip
    expected_poses = _pose_by_pinocchio(built, record.q_mean[instants])
    for line, pose in zip(poses, expected_poses, strict=True):
        np.testing.assert_allclose(np.column_stack(line.get_data_3d()), pose, rtol=0, atol=tol)
    target = _pose_by_pinocchio(built, np.asarray(problem.task.qf, dtype=float))
    (dashed,) = lines(ax3, linestyle="--")
    np.testing.assert_allclose(np.column_stack(dashed.get_data_3d()), target, rtol=0, atol=tol)
    (cross,) = lines(ax3, marker="x")
    np.testing.assert_allclose(np.column_stack(cross.get_data_3d())[0], target[-1], rtol=0,
                               atol=tol)  # fmt: skip

    # mplot3d keeps 3-D segments and faces in private attributes (no public getter).
    collections = [c for c in ax3.collections if isinstance(c, Line3DCollection)]
    orange = [c for c in collections if np.allclose(c.get_color()[0][:3], to_rgb(OBSTACLE_COLOR))]
    uncertain = bool(np.any(record.tip_std > 0))  # else no band is drawn (and none checked)
    if uncertain:
        (band_lines,) = [c for c in collections if c not in orange]
        expected = []
        for axis in range(3):
            offset = np.zeros_like(band)
            offset[:, axis] = band[:, axis]
            expected += list(np.stack([mean - offset, mean + offset], axis=1))
        match_segments(np.asarray(band_lines._segments3d), np.array(expected), tol)
    else:
        assert len(collections) == len(orange)
    sphere, box = problem.environment.obstacles
    (box_lines,) = [c for c in orange if len(c._segments3d) == 12]
    match_segments(np.asarray(box_lines._segments3d), box_edges_by_scipy(box), tol)
    (mesh,) = [c for c in orange if c is not box_lines]
    surface = np.concatenate([np.asarray(s) for s in mesh._segments3d])
    centre, radius = np.asarray(sphere.center), sphere.radius
    np.testing.assert_allclose(np.linalg.norm(surface - centre, axis=1), radius, rtol=0,
                               atol=tol)  # fmt: skip
    assert np.all(np.ptp(surface, axis=0) >= 1.9 * radius)  # the whole ball, not a patch

    limits = np.array([ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()])  # (3, 2)
    middle, side = limits.mean(axis=1), limits[:, 1] - limits[:, 0]
    np.testing.assert_allclose(side, side[0], rtol=1e-12)  # one cube
    (patch,) = [c for c in ax3.collections if isinstance(c, Poly3DCollection)]
    (corners,) = patch._faces  # the table top z = 0, a square centred under the view's centre
    np.testing.assert_allclose(corners[:, 2], 0.0, rtol=0, atol=tol)
    np.testing.assert_allclose(np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1),
                               side[0], rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose(corners.mean(axis=0), [middle[0], middle[1], 0.0], rtol=0,
                               atol=tol)  # fmt: skip
    shown = np.concatenate([mean - band, mean + band, expected_poses.reshape(-1, 3), target,
                            box_edges_by_scipy(box).reshape(-1, 3), centre - radius,
                            centre + radius], axis=None).reshape(-1, 3)  # fmt: skip
    assert np.all(shown >= limits[:, 0]) and np.all(shown <= limits[:, 1])

    for ax, (a, b) in zip(panels, ((0, 1), (0, 2), (1, 2)), strict=True):
        assert ax.get_xlim() == pytest.approx(tuple(limits[a]), rel=1e-12)
        assert ax.get_ylim() == pytest.approx(tuple(limits[b]), rel=1e-12)
        (path,) = lines(ax, color=TIP_COLOR)
        np.testing.assert_allclose(path.get_xydata(), mean[:, [a, b]], rtol=0, atol=tol)
        ellipses = [c for c in ax.collections if isinstance(c, PatchCollection)]
        assert len(ellipses) == uncertain
        for collection in ellipses:
            boxes = np.array([p.get_extents().extents for p in collection.get_paths()])
            np.testing.assert_allclose(boxes, np.column_stack([mean[:, [a, b]] - band[:, [a, b]],
                                                               mean[:, [a, b]] + band[:, [a, b]]]),
                                       rtol=0, atol=tol)  # fmt: skip
        for line, pose in zip(lines(ax, marker="o"), expected_poses, strict=True):
            np.testing.assert_allclose(line.get_xydata(), pose[:, [a, b]], rtol=0, atol=tol)
        (edges,) = [c for c in ax.collections if type(c) is LineCollection]
        match_segments(np.array(edges.get_segments()), box_edges_by_scipy(box)[..., [a, b]], tol)
        (circle,) = [p for p in ax.patches if isinstance(p, Circle)]
        np.testing.assert_allclose(circle.center, centre[[a, b]], rtol=0, atol=tol)
        assert circle.radius == pytest.approx(radius, rel=1e-12)
        shaded = [p for p in ax.patches if isinstance(p, Polygon)]
        if b != 2:  # seen face-on from above, the table top is left out
            assert shaded == []
            continue
        (plane,) = lines(ax, color="0.2")  # edge-on: the line z = 0, the side z < 0 shaded
        np.testing.assert_allclose(plane.get_xydata()[:, 1], 0.0, rtol=0, atol=tol)
        (forbidden,) = shaded
        assert np.all(forbidden.get_xy()[:, 1] <= tol) and np.min(forbidden.get_xy()[:, 1]) < 0


def test_the_spatial_workspace_draws_the_record(drawn):
    """The workspace figure `plot_plan` writes, as it hands it to save: its artists' data
    against the record and independent geometry (`_check_workspace_data`); and the other
    figures are written beside it (with the Sobol figure, two uncertain parameters, and
    the page)."""
    built, record, problem, written, figures = drawn
    kinds = ("joints", "sobol", "tip", "torques", "workspace")
    assert sorted(figures) == [f"open-{kind}.png" for kind in kinds]
    assert sorted(p.name for p in written) == sorted([*figures, "open-workspace.html"])
    _check_workspace_data(figures["open-workspace.png"], built, record, problem, K)


def test_the_spatial_workspace_shows_the_band(drawn):
    """Rendered, every projection shows the band's colour inside the per-time ellipses
    wherever nothing else is drawn (`assert_band_shows`); a record without std draws no
    band at all, and its mean path still."""
    _, record, problem, written, figures = drawn
    fig = figures["open-workspace.png"]
    mean, band = record.tip_mean, K * record.tip_std
    bands = []
    for ax, (a, b) in zip(fig.axes[1:], ((0, 1), (0, 2), (1, 2)), strict=True):
        (ellipses,) = [c for c in ax.collections if isinstance(c, PatchCollection)]
        bands.append((ax, ellipses, mean[:, [a, b]], band[:, [a, b]]))
    assert_band_shows(fig, bands)
    # The file written is that figure: its pixels hold the band's tint too.
    image = png_pixels(next(p for p in written if p.name == "open-workspace.png"))
    count = share_of(image, bands[0][1].get_facecolor()[0][:3]) * image.shape[0] * image.shape[1]
    assert count >= 1000, f"{count:.0f} pixels of the band's tint in the file"

    certain = dataclasses.replace(record, tip_std=np.zeros_like(record.tip_std))
    plain = workspace3d_figure(certain, problem, K)
    assert not any(isinstance(c, PatchCollection) for ax in plain.axes for c in ax.collections)
    assert len([c for c in plain.axes[0].collections if isinstance(c, Line3DCollection)]) == 2
    (path,) = lines(plain.axes[0], color=TIP_COLOR)
    np.testing.assert_allclose(np.column_stack(path.get_data_3d()), mean, rtol=0,
                               atol=FIGURE_TOLERANCE)  # fmt: skip


def test_the_tip_figure_draws_the_record(drawn):
    """One panel a coordinate: the mean, its band mean ± k·std (filled, and its two edges
    dashed), the target tip (Pinocchio's at q_f); rendered, the band's colour shows
    between the edges wherever nothing else is drawn."""
    built, record, problem, _, figures = drawn
    fig = figures["open-tip.png"]
    t, mean, band = record.time, record.tip_mean, K * record.tip_std
    target = _tip_by_pinocchio(built, np.asarray(problem.task.qf, dtype=float))
    assert len(fig.axes) == 3
    bands = []
    for c, ax in enumerate(fig.axes):
        tol = FIGURE_TOLERANCE
        (line,) = lines(ax, color=TIP_COLOR, linestyle="-")
        np.testing.assert_allclose(line.get_xydata(), np.column_stack([t, mean[:, c]]), rtol=0,
                                   atol=tol)  # fmt: skip
        (upper,) = lines(ax, linestyle="--")
        (lower,) = lines(ax, linestyle="-.")
        np.testing.assert_allclose(upper.get_ydata(), mean[:, c] + band[:, c], rtol=0, atol=tol)
        np.testing.assert_allclose(lower.get_ydata(), mean[:, c] - band[:, c], rtol=0, atol=tol)
        (goal,) = lines(ax, linestyle=":")
        np.testing.assert_allclose(goal.get_ydata(), target[c], rtol=0, atol=tol)
        (fill,) = ax.collections
        vertices = fill.get_paths()[0].vertices
        for time, low, high in zip(t, mean[:, c] - band[:, c], mean[:, c] + band[:, c],
                                   strict=True):  # fmt: skip
            ys = vertices[np.abs(vertices[:, 0] - time) <= tol, 1]
            assert ys.min() == pytest.approx(low, abs=tol)
            assert ys.max() == pytest.approx(high, abs=tol)
        bands.append((ax, fill, np.column_stack([t, mean[:, c]]),
                      np.column_stack([np.zeros_like(t), band[:, c]])))  # fmt: skip
    assert_band_shows(fig, bands)


def test_geometry_of_the_spatial_figure():
    """A rotated box's 12 edges against scipy's rotation of its rpy (the URDF convention,
    R = Rz(yaw) Ry(pitch) Rx(roll)); a half-space's patch: a square of the given side in
    its plane, centred on the projection of the centre; the stick figure: base, joint
    origins, tip, against Pinocchio."""
    box = Box(center=(0.4, -0.2, 0.3), size=(0.2, 0.4, 0.6), rpy=TURNED)
    edges = box_edges(box)
    # Corners of ~0.7 m through a 3x3 rotation of 4-ulp sin/cos and one sum: ~20 operations.
    tol = rounding_tolerance(1.0, 20)
    match_segments(edges, box_edges_by_scipy(box), tol)
    # The box's own axes: its x edges (length 0.2) run along R's first column.
    x_edges = edges[np.isclose(np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1), 0.2)]
    along = Rotation.from_euler("xyz", TURNED).as_matrix()[:, 0]
    np.testing.assert_allclose(np.abs((x_edges[:, 1] - x_edges[:, 0]) @ along), 0.2, rtol=0,
                               atol=tol)  # fmt: skip

    plane = HalfSpace(point=(0.0, 0.0, 0.1), normal=(0.0, 1.0, 1.0))
    corners = half_space_patch(plane, np.array([0.3, 0.2, 0.5]), 2.0)
    normal = np.array([0.0, 1.0, 1.0]) / np.sqrt(2)
    tol = rounding_tolerance(2.0, 20)  # corners of ~1.5 m, a normalisation and two products
    np.testing.assert_allclose((corners - plane.point) @ normal, 0.0, rtol=0, atol=tol)
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    np.testing.assert_allclose(sides, 2.0, rtol=0, atol=tol)
    centre = np.array([0.3, 0.2, 0.5])
    np.testing.assert_allclose(corners.mean(axis=0),
                               centre - np.dot(centre - plane.point, normal) * normal,
                               rtol=0, atol=tol)  # fmt: skip

    built = build(load_problem(PANDA))
    q = np.asarray(built.problem.task.q0, dtype=float)
    points = robot_points(built.model, q)
    assert points.shape == (9, 3)
    np.testing.assert_allclose(points, _pose_by_pinocchio(built, q), rtol=0,
                               atol=FIGURE_TOLERANCE)  # fmt: skip


def test_pareto_norms_of_three_dimensional_stds():
    # A norm of three numbers: a few operations and one sqrt, far below the floor 1e-13.
    np.testing.assert_allclose(_std_norm(np.array([[3.0, 4.0, 12.0], [0.0, 0.0, 1.0]])),
                               [13.0, 1.0], rtol=1e-13)  # fmt: skip
    np.testing.assert_allclose(_std_norm(np.array([[3.0, 4.0]])), [5.0], rtol=1e-13)
