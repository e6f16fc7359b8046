"""Pareto sweeps: resumable after a kill, the same points for any number of workers."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tests_support import SMALL, rounding_tolerance

from motionuq.commands.pareto import sweep
from motionuq.output import hdf5
from motionuq.planning.pareto import chains, nondominated, sweep_weights
from motionuq.spec import load_problem

PAPER = Path(__file__).resolve().parent.parent / "configs" / "paper" / "uncertain-effort.yaml"


def small_problem():
    return load_problem(PAPER, overrides=SMALL)


def test_weights_and_chains_cover_every_point_once():
    weights = sweep_weights(7)
    # rounding: an evenly spaced grid on [0, 1], a step and a product and a sum per value.
    np.testing.assert_allclose(
        weights, [1, 5 / 6, 4 / 6, 3 / 6, 2 / 6, 1 / 6, 0], rtol=0, atol=rounding_tolerance(1.0, 3)
    )
    up, down = chains(7)
    assert sorted([0, 6, *up, *down]) == list(range(7))
    assert up == sorted(up) and down == sorted(down, reverse=True)


def test_nondominated_mask():
    efforts = np.array([1.0, 2.0, 3.0, 2.5])
    variances = np.array([3.0, 2.0, 1.0, 2.5])  # the last is beaten by the second
    assert nondominated(efforts, variances).tolist() == [True, True, True, False]


def _points(record):
    return {k: p.plan.control_points for k, p in record.points.items()}


def test_sweep_is_the_same_for_one_and_two_workers(tmp_path):
    problem = small_problem()
    path, one = sweep(problem, tmp_path / "w1", n_points=5, workers=1)
    _, two = sweep(problem, tmp_path / "w2", n_points=5, workers=2)
    assert sorted(one.points) == sorted(two.points) == list(range(5))
    for k in range(5):
        # identity: the split over processes vs one process. The chain split does not
        # depend on the workers, and the numerics are deterministic, so the plans agree
        # to the last bit.
        np.testing.assert_array_equal(one.points[k].plan.control_points,  # identity, above
                                      two.points[k].plan.control_points)
    efforts = np.array([one.points[k].effort for k in range(5)])
    variances = np.array([one.points[k].terminal_variance for k in range(5)])
    assert all(one.points[k].plan.status == "converged" for k in range(5))
    # The ends are the pure designs: the effort anchor has the least effort and the
    # variance anchor the least terminal variance (neighbours may tie with it: 1e-9).
    assert efforts[0] <= efforts.min() * (1 + 1e-9)
    assert variances[-1] <= variances.min() * (1 + 1e-9)
    # Beside the sweep file, its study table: one row a point, the points' numbers.
    with open(path.with_name(f"{path.stem}-table.csv"), newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["point"]) for r in rows] == list(range(5))  # exact: indices
    # identity: the stored floats, written as repr text and parsed back.
    assert [float(r["objective_effort"]) for r in rows] == efforts.tolist()  # identity, above
    weights = [one.points[k].weight for k in range(5)]
    assert [float(r["weight"]) for r in rows] == weights  # identity: as above
    # No pseudo-term, no point total (incomparable), and one problem hash a point.
    assert "objective_weight" not in rows[0] and {r["objective_total"] for r in rows} == {""}
    assert len({r["problem_sha256"] for r in rows}) == 5  # exact: distinct texts


def _motionuq(*args: str) -> list[str]:
    return [sys.executable, "-c", "from motionuq.cli import main; main()", *args]


def _default_sigint() -> None:
    """In the child before exec: SIGINT back to its default disposition."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _solved(path: Path) -> int:
    try:
        return len(hdf5.read_pareto(path).points)
    except Exception:
        return 0


def test_killed_sweep_resumes_and_keeps_finished_points(tmp_path):
    out = tmp_path / "sweep"
    args = ["pareto", "sweep", str(PAPER), "--points", "5", "-o", str(out), "--no-figures"]
    for override in SMALL:
        args += ["--set", override]
    path = out / "paper-uncertain-effort-pareto.h5"
    process = subprocess.Popen(_motionuq(*args), stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while _solved(path) < 2 and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    before = hdf5.read_pareto(path)
    assert 2 <= len(before.points) < 5, "the kill should land mid-sweep"
    kept = _points(before)
    result = subprocess.run(_motionuq(*args), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    after = hdf5.read_pareto(path)
    assert sorted(after.points) == list(range(5))
    for k, plan in kept.items():
        # identity: a finished point is kept, not solved again: the HDF5 round trip of
        # the same record.
        np.testing.assert_array_equal(after.points[k].plan.control_points, plan)  # identity, above
    # Nothing but the sweep file and its table (and no temporary file) is left in the folder.
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [path.name, "paper-uncertain-effort-pareto-table.csv"]
    )


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_solve_exits_130_with_one_line(tmp_path, signum):
    out = tmp_path / "sweep"
    args = ["pareto", "sweep", str(PAPER), "--points", "5", "-o", str(out), "--no-figures"]
    # A shell starts background jobs with SIGINT ignored, and Python then installs no
    # KeyboardInterrupt handler: the child gets the default disposition back, as an
    # interactive `motionuq` has it (measured: run under `cmd &`, the SIGINT case exited 0).
    process = subprocess.Popen(_motionuq(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"},
                               preexec_fn=_default_sigint)
    # Past start-up: the sweep creates its output folder once the problem is loaded, inside
    # the command's error handling, just before the first solve (seconds at full size).
    deadline = time.monotonic() + 60
    while not out.is_dir() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.01)
    assert out.is_dir() and process.poll() is None, "the sweep should be running"
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert stderr.strip().splitlines() == ["interrupted"]
