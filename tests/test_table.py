"""`motionuq table`: one row per result file or sweep point, and the table a batch writes.

A batch of the three paper configs (reduced: 41 grid times, 8 control points) writes
`batch-table.csv` beside `batch-summary.json`, which pandas reads back to the numbers of
the result files (the same floats: repr text); `motionuq table` over a folder gives the
same rows, skips with a warning a file that is not a result or of another format version,
gives one row per sweep point, and the certification share and interval when certified;
docs/table_figure.py draws a figure from the table.
"""

from __future__ import annotations

import hashlib
import json
import runpy
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest
from tests_support import ROOT, rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.commands import batch, workflows
from motionuq.output import hdf5
from motionuq.records import ParetoPoint, ParetoRecord

CONFIGS = [ROOT / "configs" / "paper" / f"{n}.yaml"
           for n in ("deterministic", "uncertain-effort", "terminal-variance")]  # fmt: skip
REDUCED = ("task.time_points=41", "controls.control_points=8")


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    """The folder of a batch of the three paper configs, reduced (about 12 s)."""
    out = tmp_path_factory.mktemp("study")
    summary = batch.solve_batch(CONFIGS, out, REDUCED, figures=False)
    assert [p["status"] for p in summary["problems"]] == ["converged"] * 3, summary
    return out


def test_a_batch_writes_a_table_that_pandas_reads(study):
    # The table holds every float as its shortest repr. pandas 3 parses it back exactly by
    # default; before 3.0 the default fast parser may land an ulp away (pandas 2.2, the
    # floor, did), its round-trip parser does not (deprecated in 3.0, being the default).
    exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
    df = pd.read_csv(study / batch.BATCH_TABLE, **exact)
    summary = json.loads((study / "batch-summary.json").read_text())
    assert list(df["name"]) == [p["name"] for p in summary["problems"]]
    for item, (_, row) in zip(summary["problems"], df.iterrows(), strict=True):
        record = hdf5.read_plan(item["file"])
        assert row["file"] == item["file"] and row["status"] == record.status
        for term, value in record.objective.items():
            # identity: the file's float, written as repr text and parsed back.
            assert row[f"objective_{term}"] == value  # identity, above
        assert row["max_violation"] == record.constraints["max_violation"]  # identity
        assert row["terminal_error_std_x"] == record.terminal_error_std[0]  # identity
        assert row["terminal_error_mean_y"] == record.terminal_error_mean[1]  # identity
        assert np.isnan(row["terminal_error_std_z"])  # planar: no z
        assert row["iterations"] == record.timing["iterations"]  # exact: integers
        assert row["wall_seconds"] == record.timing["wall_seconds"]  # identity
        assert row["overrides"] == "; ".join(REDUCED)
        assert row["seed"] == 0  # exact: the configs' default seed
        yaml_hash = hashlib.sha256(record.problem_yaml.encode()).hexdigest()
        assert row["problem_sha256"] == yaml_hash
        assert row["kind"] == "planar-serial" and row["formulation"] == "forward"
        assert row["controller"] == "none"
    assert list(df["mode"]) == ["deterministic", "sigma", "sigma"]
    assert df["certify_share"].isna().all()  # none is certified


def test_the_table_command_reads_a_folder_skipping_what_is_no_result(study, tmp_path):
    folder = tmp_path / "mixed"
    shutil.copytree(study, folder)
    (folder / "notes.h5").write_text("not HDF5")
    older = folder / "older.h5"
    shutil.copy(folder / "paper-deterministic.h5", older)
    with h5py.File(older, "r+") as h5:
        h5.attrs["format_version"] = 0
    # A certified result: its certify group gives the share and its interval.
    certified = folder / "paper-uncertain-effort.h5"
    result = workflows.certify_result(certified, samples=20)
    # A sweep file of two points (the batch's plans standing in for its points).
    plans = [hdf5.read_plan(folder / f"{n}.h5")
             for n in ("paper-uncertain-effort", "paper-terminal-variance")]  # fmt: skip
    for weight, plan in zip((1.0, 0.0), plans, strict=True):
        plan.objective["weight"] = weight  # as a sweep stores it (planning/pareto.py)
        plan.problem_yaml = plans[0].problem_yaml  # a sweep's points share their YAML
    points = {i: ParetoPoint(i, w, p) for i, (w, p) in enumerate(zip((1.0, 0.0), plans,
                                                                       strict=True))}
    sweep = ParetoRecord(plans[0].problem_yaml, np.array([1.0, 0.0]), points)
    hdf5.write_pareto(folder / "sweep-pareto.h5", sweep)

    out = tmp_path / "table.json"
    run = CliRunner().invoke(cli.app, ["table", str(folder), "--format", "json", "-o", str(out)])
    assert run.exit_code == 0, run.stderr
    assert "notes.h5" in run.stderr and "not an HDF5 file" in run.stderr
    assert "older.h5" in run.stderr and "format version 0" in run.stderr
    rows = json.loads(out.read_text())
    assert len(rows) == 3 + 2  # three plan files, two sweep points
    by_file = {(Path(r["file"]).name, r["point"]): r for r in rows}
    row = by_file[("paper-uncertain-effort.h5", None)]
    assert row["certify_systems"] == result.systems  # exact: integers
    # The share is over the random systems alone: share x n_r is a whole count of them.
    assert row["certify_random_systems"] == result.random_systems == 20  # exact: samples
    assert result.systems > result.random_systems  # the support grid's systems besides
    broken = row["certify_share"] * row["certify_random_systems"]
    assert abs(broken - round(broken)) <= rounding_tolerance(20.0, 2)
    assert row["certify_share"] == result.share_violating_random  # identity: stored float
    assert row["certify_low"] <= row["certify_share"] <= row["certify_high"]
    assert row["certify_low"] == result.share_violating_random_low  # identity
    hashes = set()
    for index, weight in enumerate((1.0, 0.0)):
        point = by_file[("sweep-pareto.h5", index)]
        assert point["weight"] == weight  # exact: the stored input
        assert point["objective_effort"] == plans[index].objective["effort"]  # identity
        # The sweep's weight is its column, no term; a point's own total is not comparable
        # between points (raw effort at the anchor, normalised sums else): left empty.
        assert "objective_weight" not in point and point["objective_total"] is None
        line = f"# pareto point: method weighted, weight {weight!r}\n"
        expected = hashlib.sha256((plans[index].problem_yaml + line).encode()).hexdigest()
        assert point["problem_sha256"] == expected
        hashes.add(point["problem_sha256"])
    assert len(hashes) == 2  # one hash a point, whatever problem_yaml they share
    assert row["objective_total"] == hdf5.read_plan(certified).objective["total"]  # identity
    assert by_file[("paper-deterministic.h5", None)]["certify_share"] is None

    # -o's suffix is the format (no --format); a folder gets FOLDER/table.FMT.
    by_suffix = tmp_path / "by-suffix.json"
    run = CliRunner().invoke(cli.app, ["table", str(folder), "-o", str(by_suffix)])
    assert run.exit_code == 0 and json.loads(by_suffix.read_text()) == rows
    into = tmp_path / "into"
    into.mkdir()
    run = CliRunner().invoke(cli.app, ["table", str(folder), "-o", str(into)])
    assert run.exit_code == 0 and (into / "table.csv").read_text().startswith("file,point")
    for args, words in ((["-o", str(tmp_path / "t.txt")], "-o: "),
                        (["-o", str(tmp_path / "t.csv"), "-f", "json"], "--format json"),
                        (["-o", str(tmp_path / "t.npz")], "-o: ")):  # fmt: skip
        run = CliRunner().invoke(cli.app, ["table", str(folder), *args])
        assert run.exit_code == 2 and words in run.stderr, (args, run.stderr)

    printed = CliRunner().invoke(cli.app, ["table", str(folder / "paper-deterministic.h5")])
    assert printed.exit_code == 0 and printed.stdout.splitlines()[0].startswith("file,point")
    assert len(printed.stdout.splitlines()) == 2


def test_no_result_at_all_is_exit_2(tmp_path):
    (tmp_path / "notes.h5").write_text("not HDF5")
    run = CliRunner().invoke(cli.app, ["table", str(tmp_path)])
    assert run.exit_code == 2 and "no result file" in run.stderr
    missing = CliRunner().invoke(cli.app, ["table", str(tmp_path / "none")])
    assert missing.exit_code == 2 and "no such file or folder" in missing.stderr


def test_the_docs_script_draws_a_figure_from_the_table(study, tmp_path, monkeypatch):
    figure = tmp_path / "study.png"
    script = ROOT / "docs" / "table_figure.py"
    monkeypatch.setattr(sys, "argv", [str(script), str(study / batch.BATCH_TABLE), str(figure)])
    runpy.run_path(str(script), run_name="__main__")
    from matplotlib.image import imread

    pixels = imread(figure)
    assert pixels.shape[0] > 100 and pixels.shape[1] > 100
    # Not a blank canvas: some pixels are far from white (the points, axes, labels).
    assert np.mean(np.min(pixels[..., :3], axis=-1) < 0.5) > 0.001


def test_the_docs_scripts_are_ruff_clean():
    """`make lint` checks docs/ too (its scripts are run by the suite and read by users)."""
    makefile = (ROOT / "Makefile").read_text()
    assert "ruff check motionuq tests benchmarks docs" in makefile
    run = subprocess.run([sys.executable, "-m", "ruff", "check", "docs"], cwd=ROOT,
                         capture_output=True, text=True)  # fmt: skip
    assert run.returncode == 0, run.stdout
