"""`motionuq simulate | solve | certify | show` through typer's CliRunner.

typer's own CliRunner (typer.testing, click vendored) keeps stdout and stderr apart
(`result.stdout`, `result.stderr`; `result.output` is both interleaved), so tests can
tell a printed table from an error message. Exit codes are SPEC's: 0 success, 1 not
converged / infeasible (file still written), 2 bad input (naming the file).

Solves are the expensive part (seconds each): one uncertain-effort solve (with figures)
is shared by the solve, certify, show and JSON tests; `certify` works on copies so the
tests do not depend on their order.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from tests_support import rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.errors import EXIT_BAD_INPUT, EXIT_OK
from motionuq.output import hdf5

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper"
UNCERTAIN = PAPER / "uncertain-effort.yaml"
DETERMINISTIC = PAPER / "deterministic.yaml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(cli.app, [str(a) for a in args])


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """`motionuq solve` of the paper's uncertain-effort problem, figures on."""
    out = tmp_path_factory.mktemp("solve")
    result = invoke("solve", UNCERTAIN, "-o", out, "-q")
    return result, out


@pytest.fixture
def solved_copy(solved, tmp_path):
    _, out = solved
    return Path(shutil.copy(out / "paper-uncertain-effort.h5", tmp_path / "copy.h5"))


# ---------------------------------------------------------------------------- simulate


def test_simulate_writes_simulation_file(tmp_path):
    result = invoke("simulate", UNCERTAIN, "-o", tmp_path, "--no-figures")
    assert result.exit_code == EXIT_OK, result.output
    path = tmp_path / "paper-uncertain-effort-simulation.h5"
    assert path.is_file()
    assert f"wrote {path}" in result.stdout
    assert "default initial guess" in result.stdout  # which plan was propagated
    assert result.stderr == ""
    with h5py.File(path, "r") as h5:
        assert h5.attrs["status"] == "simulated"
        assert "problem_yaml" in h5.attrs and "motionuq_version" in h5.attrs
        assert h5["solution/control_points"].shape == (12, 2)
        assert h5["solution/knots"].shape == (12 + 3 + 1,)
        assert int(h5["solution"].attrs["degree"]) == 3
        assert h5["time"].shape == (101,)
        assert h5["torque"].shape == (101, 2)
        for name, shape in [("q_mean", (101, 2)), ("q_std", (101, 2)), ("tip_mean", (101, 2)),
                            ("tip_std", (101, 2)), ("terminal_error_mean", (2,)),
                            ("terminal_error_std", (2,))]:  # fmt: skip
            assert h5[f"stats/{name}"].shape == shape, name
        assert h5["gpc/multi_indices"].shape == (6, 1)
        assert h5["gpc/nodes"].shape == (18, 1)
        assert h5["gpc/coefficients"].shape == (6, 101, 4)
        assert np.max(h5["stats/tip_std"][()]) > 0
    record = hdf5.read_plan(path)
    assert record.status == "simulated"
    assert not any(tmp_path.glob("*.png"))  # --no-figures


def test_simulate_with_monte_carlo_prints_comparison(tmp_path):
    result = invoke("simulate", UNCERTAIN, "-o", tmp_path, "--no-figures", "--monte-carlo", 200)
    assert result.exit_code == EXIT_OK, result.output
    assert "gPC vs Monte Carlo" in result.stdout
    for row in ("samples (seed)", "tip mean: max |gPC - MC| [m]", "tip std: max error / SE"):
        assert row in result.stdout, row
    assert "200 (0)" in result.stdout  # samples and the problem's seed
    comparison = hdf5.read_plan(tmp_path / "paper-uncertain-effort-simulation.h5").sections[
        "monte_carlo"
    ]
    assert comparison["n_samples"] == 200
    # 200 samples: the gPC is far more accurate than the MC, so errors are a few SE.
    assert comparison["tip_mean_max_error_in_se"] < 5.0


def test_simulate_json_is_valid(tmp_path):
    result = invoke("simulate", UNCERTAIN, "-o", tmp_path, "--no-figures", "--json")
    assert result.exit_code == EXIT_OK, result.output
    summary = json.loads(result.stdout)
    assert summary["status"] == "simulated"
    assert summary["file"] == str(tmp_path / "paper-uncertain-effort-simulation.h5")
    assert len(summary["terminal_error_std"]) == 2


def test_simulate_plan_of_wrong_shape_is_bad_input(tmp_path):
    """A plan of 8 control points (written by simulating an 8-point variant) does not fit
    the file's 12-point spline: exit 2, naming the plan file."""
    other = tmp_path / "eight"
    made = invoke("simulate", UNCERTAIN, "-o", other, "--no-figures",
                  "--set", "controls.control_points=8")  # fmt: skip
    assert made.exit_code == EXIT_OK, made.output
    plan = other / "paper-uncertain-effort-simulation.h5"
    assert hdf5.read_plan(plan).control_points.shape == (8, 2)
    result = invoke("simulate", UNCERTAIN, "--plan", plan, "-o", tmp_path / "out", "--no-figures")
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert str(plan) in result.stderr
    assert "8 control points" in result.stderr and "12" in result.stderr
    assert "Traceback" not in result.output
    assert not (tmp_path / "out" / "paper-uncertain-effort-simulation.h5").exists()


def test_simulate_a_solved_plan(solved, tmp_path):
    _, out = solved
    plan = out / "paper-uncertain-effort.h5"
    result = invoke("simulate", UNCERTAIN, "--plan", plan, "-o", tmp_path, "--no-figures")
    assert result.exit_code == EXIT_OK, result.output
    simulated = hdf5.read_plan(tmp_path / "paper-uncertain-effort-simulation.h5")
    solved_record = hdf5.read_plan(plan)
    # identity: the plan read from the file, written again (HDF5 round trips).
    np.testing.assert_array_equal(simulated.control_points, solved_record.control_points)
    # Same plan, same propagation: the same statistics, up to the order of the fit's sums
    # (the solve may reuse an evaluation made with its directions). rounding: tip
    # coordinates <= 2 m (two 1 m links), each gPC coefficient an n_cp = 18-term sum, the
    # std 1-Lipschitz in its n_b - 1 = 5 coefficients; atol for t = 0, where the std is 0.
    np.testing.assert_allclose(
        simulated.tip_std, solved_record.tip_std, rtol=1e-12, atol=rounding_tolerance(2.0, 18 + 6)
    )


# ---------------------------------------------------------------------------- solve


def test_solve_exits_0_and_writes_result_and_figures(solved):
    result, out = solved
    assert result.exit_code == EXIT_OK, result.output
    path = out / "paper-uncertain-effort.h5"
    assert f"converged; wrote {path}" in result.stdout
    record = hdf5.read_plan(path)
    assert record.status == "converged"
    assert record.objective["effort"] > 0 and "terminal_variance" in record.objective
    assert record.constraints["max_violation"] <= 1e-6
    assert record.timing["wall_seconds"] > 0 and record.timing["iterations"] > 0
    figures = sorted(p.name for p in out.glob("*.png"))
    expected = [f"paper-uncertain-effort-{kind}.png"
                for kind in ("joints", "tip", "torques", "workspace")]  # fmt: skip
    assert figures == expected
    for name in figures:
        assert (out / name).read_bytes()[:8] == PNG_SIGNATURE, name
    assert not list(out.glob(".*tmp*"))  # atomic writes leave no temporary files


def test_solve_json_is_valid(tmp_path):
    result = invoke("solve", DETERMINISTIC, "-o", tmp_path, "--no-figures", "--json")
    assert result.exit_code == EXIT_OK, result.output
    summary = json.loads(result.stdout)
    assert summary["status"] == "converged"
    assert summary["file"] == str(tmp_path / "paper-deterministic.h5")
    assert summary["objective"]["effort"] > 0
    assert summary["terminal_error_std"] == [0.0, 0.0]
    assert not any(tmp_path.glob("*.png"))


def test_solve_bad_problem_file_exits_2_naming_it(tmp_path):
    bad = tmp_path / "typo.yaml"
    bad.write_text(UNCERTAIN.read_text().replace("control_points: 12", "control_point: 12"))
    result = invoke("solve", bad, "-o", tmp_path, "--no-figures")
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert str(bad) in result.stderr
    assert "controls.control_point" in result.stderr
    assert "Traceback" not in result.output
    assert not list(tmp_path.glob("*.h5"))


def test_solve_missing_problem_file_exits_2(tmp_path):
    missing = tmp_path / "nope.yaml"
    result = invoke("solve", missing, "-o", tmp_path, "--no-figures")
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert str(missing) in result.stderr


# ---------------------------------------------------------------------------- certify


def test_certify_prints_table_and_writes_section(solved, solved_copy):
    result = invoke("certify", solved_copy, "--samples", 50)
    assert result.exit_code == EXIT_OK, result.output
    for row in ("systems (random + support grid)", "share breaking a constraint",
                "worst violation [m]", "terminal tip error std [m]"):  # fmt: skip
        assert row in result.stdout, row
    record = hdf5.read_plan(solved_copy)
    section = record.sections["certify"]
    assert section["random_systems"] == 50
    assert section["systems"] == 50 + section["support_grid_systems"]
    assert 0.0 <= section["share_violating"] <= 1.0
    assert section["fine_grid_points"] == 10 * 100 + 1
    # The plan itself is untouched by the update.
    assert record.status == "converged"
    original = hdf5.read_plan(solved[1] / "paper-uncertain-effort.h5")
    assert "certify" not in original.sections
    # identity: certify rewrites the file; the plan's values are an HDF5 round trip.
    np.testing.assert_array_equal(record.control_points, original.control_points)  # identity, above


def test_certify_json_is_valid(solved_copy):
    result = invoke("certify", solved_copy, "--samples", 20, "--json")
    assert result.exit_code == EXIT_OK, result.output
    summary = json.loads(result.stdout)
    assert summary["random_systems"] == 20
    assert len(summary["terminal_error_std"]) == 2
    assert "certify" in hdf5.read_plan(solved_copy).sections


def test_certify_missing_file_exits_2(tmp_path):
    missing = tmp_path / "missing.h5"
    result = invoke("certify", missing)
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert str(missing) in result.stderr


# ---------------------------------------------------------------------------- show


def test_show_prints_the_summary(solved):
    _, out = solved
    path = out / "paper-uncertain-effort.h5"
    result = invoke("show", path)
    assert result.exit_code == EXIT_OK, result.output
    assert result.stdout.startswith(f"{path}:")
    assert "converged" in result.stdout
    assert "effort" in result.stdout


def test_show_json_is_valid(solved):
    _, out = solved
    path = out / "paper-uncertain-effort.h5"
    result = invoke("show", path, "--json")
    assert result.exit_code == EXIT_OK, result.output
    summary = json.loads(result.stdout)
    record = hdf5.read_plan(path)
    assert summary["file"] == str(path)
    assert summary["status"] == "converged"
    np.testing.assert_allclose(summary["objective"]["effort"], record.objective["effort"])


def test_show_missing_file_exits_2_naming_it(tmp_path):
    missing = tmp_path / "no-such-result.h5"
    result = invoke("show", missing)
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert str(missing) in result.stderr
    assert result.stdout == ""
    assert "Traceback" not in result.output


def test_show_not_a_result_file_exits_2(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    result = invoke("show", junk)
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert str(junk) in result.stderr
