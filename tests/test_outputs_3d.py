"""Outputs of a spatial robot: 3-D tip statistics through the record, reports, HDF5,
Monte Carlo, certify and figures.

The Panda (tests/data/urdf-problems/panda.yaml) on 11 grid points, open loop (uncertain
states and tip) at its default guess, with two uncertain payload parameters at order 1
(n_b = 3, n_cp = 9) so that the Sobol section exists; statistics are recorded, not
solved for (the record of a plan is what the outputs read, whatever its status). One
end-to-end `solve` of the inverse formulation (11 grid points) writes the file and
the figures. Every number is checked against the record arrays or an independent
computation (Pinocchio's forward kinematics, a least-squares fit by lstsq, numpy moments).
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from tests_support import ROOT

from motionuq.checks.certify import certify
from motionuq.checks.montecarlo import compare, monte_carlo, sample_parameters
from motionuq.checks.replay import true_trajectories
from motionuq.commands import workflows
from motionuq.nlp.assemble import build, initial_plan, planning_problem
from motionuq.output import hdf5
from motionuq.output.figures import plot_plan
from motionuq.output.figures.pareto import _std_norm
from motionuq.output.figures.tip import tip_figure
from motionuq.output.figures.workspace3d import box_edges, half_space_patch, robot_points
from motionuq.output.report import plan_summary, plan_summary_dict, summary_rows, tip_table
from motionuq.planning.record import plan_record
from motionuq.spec import load_problem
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
    """The end-to-end inverse solve: (its output folder, the command's output)."""
    out = tmp_path_factory.mktemp("panda")
    overrides = ("formulation=inverse", "task.time_points=11", "uncertainty.order=1")
    return out, workflows.solve(PANDA, out, overrides, figures=True)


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
        np.testing.assert_array_equal(cells, [float(f"{v:.6g}") for v in expected])

    summary = json.loads(json.dumps(plan_summary_dict(record)))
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
        np.testing.assert_array_equal(getattr(back, name), getattr(record, name))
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
    assert comparison.tip_mean_max_error == pytest.approx(
        np.max(np.abs(record.tip_mean - mc.tip_mean)), rel=1e-15)  # fmt: skip


def test_certify_reports_a_three_dimensional_terminal_error():
    """The nominal Panda (a deterministic problem: one system) under the open-loop guess:
    certify's terminal error (3,) is the tip at q_f minus the true final tip, from an
    integration of our own (scipy DOP853, rtol 1e-11, in one piece) and Pinocchio's tip.
    atol 1e-5 m: the two integrations of this unstable open-loop arm agree to ~1e-6 rad
    (measured), times a lever of ~1 m."""
    built = build(load_problem(PANDA, overrides=("uncertainty=null", "task.time_points=11")))
    control_points = initial_plan(built)
    result = certify(built, control_points)
    assert result.terminal_error_mean.shape == result.terminal_error_std.shape == (3,)
    systems = built.model.nominal()
    spline = built.spline.spline(control_points)
    solution = solve_ivp(lambda t, x: systems.state_derivative(x[None], spline(t)[None])[0],
                         (0.0, built.duration), systems.x0[0], method="DOP853", rtol=1e-11,
                         atol=1e-12)  # fmt: skip
    final_tip = _tip_by_pinocchio(built, solution.y[:7, -1])
    target = _tip_by_pinocchio(built, np.asarray(built.problem.task.qf, dtype=float))
    np.testing.assert_allclose(result.terminal_error_mean, target - final_tip, atol=1e-5)
    assert result.terminal_error_max_norm == pytest.approx(
        np.linalg.norm(result.terminal_error_mean), rel=1e-12)  # fmt: skip


# ---------------------------------------------------------------------------- figures


def test_a_solve_writes_the_spatial_figures(solved):
    """The command's figures: four valid PNGs of a sensible size (the workspace: a 3-D
    view and three projections, 13 x 11 in at 150 dpi before cropping) and the scene's
    HTML page (tests/test_workspace_html.py checks its content)."""
    _, output = solved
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
    assert output.record.tip_mean.shape[1] == 3


def test_uncertain_figures_draw_the_band(open_loop, tmp_path):
    """The open-loop record (a band on every axis) draws as well; its tip figure has one
    panel per coordinate."""
    _, _, record = open_loop
    written = plot_plan(record, tmp_path, "open")
    assert len(written) == 6  # with the Sobol figure (two uncertain parameters), the page
    assert sum(path.suffix == ".html" for path in written) == 1
    for path in (path for path in written if path.suffix == ".png"):
        width, height = _png_size(path)
        assert width >= 800 and height >= 400
    problem = load_problem(PANDA, overrides=OPEN_LOOP)
    assert len(tip_figure(record, problem, 1.0).axes) == 3


def test_geometry_of_the_spatial_figure():
    """A rotated box's 12 edges: four of each edge length, each along one of the rotated
    axes; a half-space's patch: a square of the given side in its plane, centred on the
    projection of the centre; the stick figure: base, joint origins, tip."""
    box = Box(center=(0.4, -0.2, 0.3), size=(0.2, 0.4, 0.6), rpy=(0.3, -0.2, 0.7))
    edges = box_edges(box)
    lengths = np.linalg.norm(edges[:, 1] - edges[:, 0], axis=1)
    np.testing.assert_allclose(np.sort(lengths), np.repeat([0.2, 0.4, 0.6], 4), atol=1e-14)
    np.testing.assert_allclose(edges.reshape(-1, 3).mean(axis=0), box.center, atol=1e-14)

    plane = HalfSpace(point=(0.0, 0.0, 0.1), normal=(0.0, 1.0, 1.0))
    corners = half_space_patch(plane, np.array([0.3, 0.2, 0.5]), 2.0)
    normal = np.array([0.0, 1.0, 1.0]) / np.sqrt(2)
    np.testing.assert_allclose((corners - plane.point) @ normal, 0.0, atol=1e-14)
    sides = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    np.testing.assert_allclose(sides, 2.0, atol=1e-14)
    centre = np.array([0.3, 0.2, 0.5])
    np.testing.assert_allclose(corners.mean(axis=0),
                               centre - np.dot(centre - plane.point, normal) * normal,
                               atol=1e-14)  # fmt: skip

    model = build(load_problem(PANDA)).model
    q = np.asarray(load_problem(PANDA).task.q0, dtype=float)
    points = robot_points(model, q)
    assert points.shape == (9, 3)
    np.testing.assert_array_equal(points[0], 0.0)
    np.testing.assert_allclose(points[-1], model.tip_at(q), atol=1e-12)


def test_pareto_norms_of_three_dimensional_stds():
    np.testing.assert_allclose(_std_norm(np.array([[3.0, 4.0, 12.0], [0.0, 0.0, 1.0]])),
                               [13.0, 1.0], rtol=1e-15)  # fmt: skip
    np.testing.assert_allclose(_std_norm(np.array([[3.0, 4.0]])), [5.0], rtol=1e-15)
