"""`motionuq export RESULT.h5`: the plan sampled at a controller's rate.

Held to independent references (tests/arm_reference.py: the paper arm's textbook closed
form, scipy's BSpline on knots written from the definition, solve_ivp): the samples are
the spline and its derivatives, the effort is the planned torque (open loop) or the
nominal arm's inverse dynamics (joint path), equal to the result's stored torques at the
task grid times; an open-loop plan's motion is the nominal arm's under the torques.
`motionuq simulate FILE --plan EXPORT` fits the samples back onto the problem's spline
and replays them to the result's statistics within the bound of that fit. Bad rates, a
missing file and a plan that is not converged give exit 2.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from arm_reference import Arm, clamped_spline, open_loop_states
from integration_bounds import TIGHTER_RUN_FACTOR
from tests_support import PAPER, SMALL, UNIT_ROUNDOFF, rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.commands import export, workflows
from motionuq.models.integrate import TABLEAUS
from motionuq.nlp.assemble import build, formulation
from motionuq.output import hdf5, trajectory
from motionuq.spec import load_problem

RATE = 1000.0  # [Hz] the default
INVERSE = (*SMALL, "formulation=inverse")
CLOSED_LOOP = (*INVERSE, "controller={kind: pd, kp: [100, 100], kd: [20, 20]}")
GRID_RATE = 2000.0  # [Hz] a rate whose samples hold the task grid's (41 times over 1.5 s)
STRIDE = 75  # export samples per task-grid interval at GRID_RATE: 1.5 s / 40 x 2 kHz


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> dict[str, Path]:
    """A converged open-loop plan of the small paper problem (solved), and the default
    joint path of its inverse and closed-loop forms (simulated: status `simulated`)."""
    out = tmp_path_factory.mktemp("results")
    forward = workflows.solve(PAPER, out / "forward", SMALL, figures=False)
    assert forward.record.status == "converged", forward.record.message
    inverse = workflows.simulate(PAPER, out / "inverse", overrides=INVERSE, figures=False)
    closed = workflows.simulate(PAPER, out / "closed", overrides=CLOSED_LOOP, figures=False)
    return {"forward": forward.result_path, "inverse": inverse.result_path,
            "closed": closed.result_path}  # fmt: skip


def _invoke(*args: str):
    return CliRunner().invoke(cli.app, [str(a) for a in args])


def test_the_grid_holds_rate_times_duration_plus_one_samples_ending_at_t_f(results):
    plan = export.export(results["forward"], out=results["forward"].with_suffix(".a.csv")).plan
    assert len(plan.time) == round(RATE * 1.5) + 1  # exact: integers
    assert plan.time[0] == 0.0 and plan.time[-1] == 1.5  # exact: the duration itself
    # One control period apart: t_k is the float nearest k / rate, one division each,
    # written as its shortest text (1.499, not 1.4989999999999999).
    np.testing.assert_array_equal(plan.time, [k / RATE for k in range(1501)])  # exact: k/rate
    text = results["forward"].with_suffix(".a.csv").read_text().splitlines()
    rows = [line for line in text if not line.startswith("#")][1:]
    assert [row.split(",")[0] for row in rows[1498:1501]] == ["1.498", "1.499", "1.5"]
    # The JSON nanoseconds are those of the same floats: k ms, exactly.
    stamps = trajectory.time_from_start(plan.time)
    assert all(s["sec"] * 10**9 + s["nanosec"] == k * 10**6
               for k, s in enumerate(stamps))  # exact: integers  # fmt: skip


def test_an_open_loop_export_is_the_torque_spline_and_the_nominal_arm_under_it(results):
    record = hdf5.read_plan(results["forward"])
    plan = export.export(results["forward"], GRID_RATE,
                         out=results["forward"].with_suffix(".b.csv")).plan  # fmt: skip
    torque = clamped_spline(1.5, 3, record.control_points)
    size = float(np.max(np.abs(record.control_points)))
    # A B-spline value is a convex combination of degree + 1 control points (de Boor:
    # ~3 (degree + 1) operations): both evaluations round within that.
    np.testing.assert_allclose(plan.effort, torque(plan.time), rtol=0,
                               atol=rounding_tolerance(size, 12))  # fmt: skip
    # The stored torques at the task grid times (every STRIDE-th sample; the grid is
    # np.linspace, the export k t_f / n: times an ulp apart, the torque's slope times that).
    slope = float(np.max(np.abs(torque.derivative()(plan.time))))
    np.testing.assert_allclose(
        plan.effort[::STRIDE], record.torque, rtol=0,
        atol=rounding_tolerance(size, 12) + slope * 4 * UNIT_ROUNDOFF * 1.5,
    )  # fmt: skip
    # The motion: the nominal arm (payload 1 kg, the distribution's mean) under the
    # torques, against the independent closed form integrated by solve_ivp at two
    # tolerances. The export's DOP853 at rtol 1e-10 is taken to be within twice the error
    # of the independent run at the same tolerance, E_loose <= |loose - tight| + E_tight,
    # E_tight <= |loose - tight| / 1.5 (integration_bounds): |export - tight| <= 4 |loose - tight|.
    arm = Arm(payload=1.0)
    q0 = np.full(2, np.pi / 6)
    tight, loose = (open_loop_states(arm, torque, q0, np.zeros(2), plan.time, 1, rtol)[0]
                    for rtol in (1e-12, 1e-10))  # fmt: skip
    difference = float(np.max(np.abs(loose - tight)))
    bound = (2 * (1 + 1 / 1.5) + TIGHTER_RUN_FACTOR / 2) * difference
    motion = np.hstack([plan.positions, plan.velocities])
    scale = float(np.max(np.abs(tight)))
    assert np.max(np.abs(motion - tight)) <= bound + rounding_tolerance(scale, 100)
    # The accelerations: the closed form's forward dynamics at the exported states
    # (the mass matrix's 2x2 inverse: ~40 operations on operands up to its condition times
    # the acceleration's size).
    reference = arm.acceleration(plan.positions, plan.velocities, plan.effort)
    mass, _ = arm.terms(plan.positions, plan.velocities)
    condition = float(np.max(np.linalg.cond(mass)))
    np.testing.assert_allclose(
        plan.accelerations, reference, rtol=0,
        atol=rounding_tolerance(condition * float(np.max(np.abs(reference))) + size, 40),
    )  # fmt: skip


@pytest.mark.parametrize("form", ["inverse", "closed"])
def test_a_joint_path_export_is_the_path_and_its_nominal_feed_forward_torque(results, form):
    record = hdf5.read_plan(results[form])
    out = results[form].with_suffix(".json")
    code = _invoke("export", results[form], "--format", "json", "-o", out, "--force",
                   "--rate", GRID_RATE)  # fmt: skip
    assert code.exit_code == 0, code.stderr
    document = json.loads(out.read_text())
    plan = trajectory.read_export(out)
    path = clamped_spline(1.5, 3, record.control_points)
    n_ctrl = len(record.control_points)
    for k, values in enumerate((plan.positions, plan.velocities, plan.accelerations)):
        reference = path.derivative(k)(plan.time) if k else path(plan.time)
        # The k-th derivative's control points are differences divided by the knot
        # spacing t_f / (n_ctrl - 3): their size bounds the rounding.
        size = float(np.max(np.abs(record.control_points))) * (2 * (n_ctrl - 3) / 1.5) ** k
        np.testing.assert_allclose(values, reference, rtol=0, atol=rounding_tolerance(size, 20))
    # Nominal feed-forward torque: the textbook closed form at the path.
    tau = Arm(payload=1.0).inverse_dynamics(plan.positions, plan.velocities, plan.accelerations)
    acceleration = float(np.max(np.abs(plan.accelerations)))
    size = float(np.max(np.abs(tau))) + 4.0 * acceleration  # |M| <= 4 kg m^2 (1 kg payload)
    np.testing.assert_allclose(plan.effort, tau, rtol=0, atol=rounding_tolerance(size, 60))
    # ... which is the result's stored torque on the task grid (its own inverse dynamics).
    np.testing.assert_allclose(plan.effort[::STRIDE], record.torque, rtol=0,
                               atol=rounding_tolerance(size, 60))  # fmt: skip
    # Its header: not converged, so forced; a closed loop carries its gains.
    header = document["motionuq"]
    assert header["status"] == "simulated" and header["forced"] is True
    assert header["formulation"] == "inverse"
    if form == "closed":
        assert header["controller"] == "pd"
        assert header["kp"] == [100.0, 100.0] and header["kd"] == [20.0, 20.0]  # exact: inputs
    else:
        assert header["controller"] == "none" and header["kp"] is None


def test_the_json_export_is_a_ros_joint_trajectory(results):
    out = results["forward"].with_suffix(".ros.json")
    assert _invoke("export", results["forward"], "-f", "json", "-o", out).exit_code == 0
    document = json.loads(out.read_text())
    assert set(document) == {"header", "joint_names", "points", "motionuq"}
    assert document["joint_names"] == ["joint_0", "joint_1"]
    points = document["points"]
    assert len(points) == 1501
    assert set(points[0]) == {"positions", "velocities", "accelerations", "effort",
                              "time_from_start"}  # fmt: skip
    # exact: integer nanoseconds, one millisecond apart at 1 kHz.
    stamps = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"]
              for p in points]  # fmt: skip
    assert stamps == [k * 10**6 for k in range(1501)]  # exact: integers
    header = document["motionuq"]
    record = hdf5.read_plan(results["forward"])
    assert header["status"] == "converged" and header["forced"] is False
    assert header["problem_sha256"] == record.attrs["problem_sha256"]
    assert header["rate_hz"] == RATE and header["samples"] == 1501  # exact: inputs
    assert header["torque_lower"] == [-10.0, -10.0] and header["torque_upper"] == [10.0, 10.0]
    assert header["robot"] == "planar-serial, 2 links" and header["position_lower"] is None


def test_simulate_replays_an_export_to_the_result_statistics(results, tmp_path):
    """The export's effort samples lie on the plan's spline; simulate fits them back.

    Bound of that fit: the samples s = B P + e, |e| <= rounding of a spline value
    (rounding_tolerance(|P|, 12)), so the least-squares P' = B^+ s differs from P by at
    most ||B^+||_2 ||e||_2 plus the solve's own rounding (cond(B) u |P|). The replayed
    statistics then differ to first order by the tangents of every sample's tip times
    P' - P (exact derivatives of the planner's propagation), carried through the LSCM
    fit (mean: row 0 of its pseudo-inverse; std: the 2-norm of the other rows), plus the
    rounding of the two propagations (u x steps x stages on the tip's size)."""
    record = hdf5.read_plan(results["forward"])
    replayed = {}
    for fmt in ("csv", "json", "npz"):
        exported = tmp_path / f"plan.{fmt}"
        assert _invoke("export", results["forward"], "-f", fmt, "-o", exported).exit_code == 0
        code = _invoke("simulate", PAPER, *(f"--set={o}" for o in SMALL), "--plan", exported,
                       "-o", tmp_path / fmt, "--no-figures", "--quiet")  # fmt: skip
        assert code.exit_code == 0, code.stderr
        replayed[fmt] = hdf5.read_plan(tmp_path / fmt / "paper-uncertain-effort-simulation.h5")
    for fmt in ("json", "npz"):  # identity: the same floats fitted the same way
        np.testing.assert_array_equal(replayed[fmt].control_points,  # identity: above
                                      replayed["csv"].control_points)  # fmt: skip
    again = replayed["csv"]
    built = build(load_problem(PAPER, SMALL))
    plan = export.sample_plan(record, built, RATE)
    design = built.spline.design_matrix(plan.time)
    size = float(np.max(np.abs(record.control_points)))
    singular = np.linalg.svd(design, compute_uv=False)
    e_norm = rounding_tolerance(size, 12) * np.sqrt(design.shape[0] * 2)
    fit_bound = e_norm / singular[-1] + rounding_tolerance(size * singular[0] / singular[-1],
                                                           design.size)  # fmt: skip
    delta = again.control_points - record.control_points
    assert np.max(np.abs(delta)) <= fit_bound, (np.max(np.abs(delta)), fit_bound)

    outputs = formulation(built).outputs(record.control_points, with_directions=True)
    tangents = outputs.tip_dual.tangent  # (n_cp, n_t, 2, n_dir) exact d tip / d P
    change = np.abs(tangents @ delta.ravel())  # (n_cp, n_t, 2) first-order sample change
    pinv = built.gpc.fit.pseudo_inverse
    n_steps = int(record.attrs["integration_steps"])
    rounding = rounding_tolerance(3.0, n_steps * (TABLEAUS["dop853"].n_stages + 2))
    mean_bound = np.tensordot(np.abs(pinv[0]), change, axes=1) + np.sum(np.abs(pinv[0])) * rounding
    std_bound = np.linalg.norm(pinv[1:], 2) * (
        np.linalg.norm(change, axis=0) + np.sqrt(len(pinv[0])) * rounding
    )
    assert np.all(np.abs(again.tip_mean - record.tip_mean) <= mean_bound + rounding)
    assert np.all(np.abs(again.tip_std - record.tip_std) <= std_bound + rounding)
    assert np.all(np.abs(again.terminal_error_std - record.terminal_error_std)
                  <= std_bound[-1] + rounding)  # fmt: skip


def test_an_export_of_another_problem_is_refused_by_simulate(results, tmp_path):
    exported = tmp_path / "plan.csv"
    assert _invoke("export", results["forward"], "-o", exported).exit_code == 0
    other = _invoke("simulate", PAPER, *(f"--set={o}" for o in SMALL),
                    "--set=controls.control_points=10", "--plan", exported, "-o", tmp_path,
                    "--no-figures", "--quiet")  # fmt: skip
    assert other.exit_code == 2 and "off the problem's spline" in other.stderr
    inverse = _invoke("simulate", PAPER, *(f"--set={o}" for o in INVERSE), "--plan",
                      exported, "-o", tmp_path, "--no-figures", "--quiet")  # fmt: skip
    assert inverse.exit_code == 2 and "forward plan" in inverse.stderr


@pytest.mark.parametrize(
    ("rate", "words"),
    [("0", "positive"), ("-100", "positive"), ("2e5", "above"), ("nan", "positive"),
     ("7", "whole number")],
)  # fmt: skip
def test_a_bad_rate_is_exit_2_naming_the_option(results, rate, words):
    result = _invoke("export", results["forward"], "--rate", rate)
    assert result.exit_code == 2 and "--rate" in result.stderr and words in result.stderr


def test_a_missing_or_foreign_file_and_an_unconverged_plan_are_exit_2(results, tmp_path):
    missing = _invoke("export", tmp_path / "none.h5")
    assert missing.exit_code == 2 and "no such result file" in missing.stderr
    text = tmp_path / "text.h5"
    text.write_text("not a result")
    assert _invoke("export", text).exit_code == 2
    refused = _invoke("export", results["inverse"])
    assert refused.exit_code == 2 and "--force" in refused.stderr
    assert not results["inverse"].with_suffix(".csv").exists()
    bad = _invoke("export", results["forward"], "--format", "xml")
    assert bad.exit_code == 2 and "--format" in bad.stderr


def test_the_csv_export_reads_back_with_its_header(results, tmp_path):
    out = tmp_path / "plan.csv"
    written = export.export(results["forward"], out=out).plan
    text = out.read_text().splitlines()
    assert text[0] == "# motionuq export 1" and "# status: \"converged\"" in text
    columns = next(line for line in text if not line.startswith("#")).split(",")
    assert columns[0] == "time_from_start" and columns[1] == "joint_0.position"
    assert columns[-1] == "joint_1.effort" and len(columns) == 1 + 4 * 2
    back = trajectory.read_export(out)
    # identity: repr text reads back to the same floats.
    np.testing.assert_array_equal(back.effort, written.effort)  # identity, above
    np.testing.assert_array_equal(back.positions, written.positions)  # identity, above
    assert back.header == written.header


ROBOTS = sorted((PAPER.parents[1] / "robots").glob("*.yaml"))


@pytest.mark.parametrize("config", ROBOTS, ids=lambda p: p.stem)
def test_each_robot_example_exports_to_json_holding_rate_times_duration_plus_one(config,
                                                                                   tmp_path):
    """The configs/robots cases (their default joint path at a reduced size: 31 grid times,
    an order-1 gPC; simulated, not solved, so exported with --force)."""
    simulated = workflows.simulate(config, tmp_path, overrides=("task.time_points=31",
                                   "uncertainty.order=1"), figures=False)  # fmt: skip
    out = tmp_path / "plan.json"
    run = _invoke("export", simulated.result_path, "-f", "json", "-o", out, "--force")
    assert run.exit_code == 0, run.stderr
    document = json.loads(out.read_text())
    problem = load_problem(config)
    assert len(document["points"]) == round(RATE * problem.task.duration) + 1  # exact: ints
    assert document["joint_names"] == list(problem.system.joints)
    header = document["motionuq"]
    assert header["robot"] == problem.system.robot and header["kind"] == "urdf"
    lower, upper = (np.array(header[k], dtype=float) for k in ("position_lower", "position_upper"))
    positions = np.array([p["positions"] for p in document["points"]])
    # The path keeps inside the URDF's limits (the default path: q0 to qf, both inside).
    assert np.all(lower <= positions.min(axis=0)) and np.all(positions.max(axis=0) <= upper)


def test_the_format_is_the_suffix_of_o_unless_given(results, tmp_path):
    """-o's suffix chooses the format when --format is absent; an unknown suffix without
    --format, or a suffix that contradicts it, is exit 2; a folder gets RESULT.FMT."""
    source = results["forward"]
    for fmt in ("npz", "json", "csv"):
        out = tmp_path / f"x.{fmt}"
        run = _invoke("export", source, "-o", out)
        assert run.exit_code == 0, run.stderr
        assert trajectory.read_export(out).header.samples == 1501  # exact: integers
    assert np.load(tmp_path / "x.npz")["positions"].shape == (1501, 2)  # exact: ints
    assert "points" in json.loads((tmp_path / "x.json").read_text())
    unknown = _invoke("export", source, "-o", tmp_path / "x.txt")
    assert unknown.exit_code == 2 and "-o: " in unknown.stderr and "--format" in unknown.stderr
    clash = _invoke("export", source, "-f", "json", "-o", tmp_path / "y.csv")
    assert clash.exit_code == 2 and "--format json" in clash.stderr and "y.csv" in clash.stderr
    assert not (tmp_path / "y.csv").exists() and not (tmp_path / "x.txt").exists()
    asked = _invoke("export", source, "-f", "json", "-o", tmp_path / "plan.txt")
    assert asked.exit_code == 0 and json.loads((tmp_path / "plan.txt").read_text())["points"]
    folder = tmp_path / "folder"
    folder.mkdir()
    into = _invoke("export", source, "-o", folder)
    assert into.exit_code == 0, into.stderr
    assert trajectory.is_export(folder / f"{source.stem}.csv")
    assert _invoke("export", source, "-f", "npz", "-o", folder).exit_code == 0
    assert (folder / f"{source.stem}.npz").is_file()
