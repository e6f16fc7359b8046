"""`motionuq simulate FILE --plan PLAN` replays a plan made by any tool: a complete
result file, a minimal HDF5 file with just /solution/control_points and /solution/knots
(SPEC's layout), or the control points alone as .npy or .csv; the propagated statistics
are the same whichever form the plan came in. A plan on other knots, of another size or
not finite, or a file that lacks the datasets, is refused with exit 2 naming the file."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from motionuq import cli
from motionuq.nlp.assemble import build
from motionuq.output import hdf5
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"


@pytest.fixture(scope="module")
def plan() -> tuple[np.ndarray, np.ndarray, int]:
    built = build(load_problem(PAPER))
    points = initial_plan(built) * 0.9 + 0.1
    return points, built.spline.knots, built.spline.degree


def _simulate(tmp_path: Path, plan_path: Path) -> tuple[int, str, Path]:
    out = tmp_path / "out"
    result = CliRunner().invoke(
        cli.app, ["simulate", str(PAPER), "--plan", str(plan_path), "--out", str(out),
                  "--no-figures", "--quiet"],
    )  # fmt: skip
    return result.exit_code, result.stderr, out / "paper-uncertain-effort-simulation.h5"


def _minimal(path: Path, points, knots, degree: int | None) -> Path:
    with h5py.File(path, "w") as h5:
        h5["solution/control_points"] = points
        h5["solution/knots"] = knots
        if degree is not None:
            h5["solution"].attrs["degree"] = degree
    return path


@pytest.mark.parametrize("form", ["minimal-h5", "minimal-h5-no-degree", "npy", "csv"])
def test_any_form_of_the_plan_gives_the_same_propagation(form, plan, tmp_path: Path):
    points, knots, degree = plan
    if form == "minimal-h5":
        source = _minimal(tmp_path / "plan.h5", points, knots, degree)
    elif form == "minimal-h5-no-degree":
        source = _minimal(tmp_path / "plan.hdf5", points, knots, None)
    elif form == "npy":
        source = tmp_path / "plan.npy"
        np.save(source, points)
    else:
        source = tmp_path / "plan.csv"
        np.savetxt(source, points, delimiter=",", header="tau1, tau2 [N m]")
    code, stderr, written = _simulate(tmp_path, source)
    assert code == 0, stderr
    record = hdf5.read_plan(written)
    # identity: a round trip through the file; csv text holds 19 significant digits
    # (numpy's default %.18e, >= 17 round-trips every float64): the same floats.
    np.testing.assert_array_equal(record.control_points, points)  # identity, above
    # The complete result file of the first run replays to the same statistics.
    code, stderr, again = _simulate(tmp_path / "again", written)
    assert code == 0, stderr
    # identity: a rerun of the same propagation on the same plan.
    np.testing.assert_array_equal(hdf5.read_plan(again).tip_std, record.tip_std)  # identity, above


@pytest.mark.parametrize(
    ("case", "words"),
    [
        ("no-knots", "/solution/knots"),
        ("other-knots", "on the same knots"),
        ("wrong-size", "control points"),
        ("not-finite", "not all finite"),
        ("not-hdf5", "not an HDF5 file"),
        ("bad-csv", "cannot read the control points"),
        ("missing", "no such plan file"),
    ],
)
def test_bad_plans_exit_2_naming_the_file(case, words, plan, tmp_path: Path):
    points, knots, degree = plan
    if case == "no-knots":
        source = tmp_path / "plan.h5"
        with h5py.File(source, "w") as h5:
            h5["solution/control_points"] = points
    elif case == "other-knots":
        source = _minimal(tmp_path / "plan.h5", points, np.sort(knots * 1.1), degree)
    elif case == "wrong-size":
        source = tmp_path / "plan.npy"
        np.save(source, points[:-1])
    elif case == "not-finite":
        source = tmp_path / "plan.npy"
        bad = points.copy()
        bad[3, 1] = np.nan
        np.save(source, bad)
    elif case == "not-hdf5":
        source = tmp_path / "plan.h5"
        source.write_text("not hdf5")
    elif case == "bad-csv":
        source = tmp_path / "plan.csv"
        source.write_text("1, 2\nthree, 4\n")
    else:
        source = tmp_path / "absent.npy"
    code, stderr, written = _simulate(tmp_path, source)
    assert code == 2, stderr
    assert words in stderr
    assert str(source.name) in stderr
    assert not written.exists()
