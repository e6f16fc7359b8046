"""A loky worker process that dies mid-run (SIGKILL, as the out-of-memory killer does).

The product promise: the run stops with one clear line on stderr naming what happened and
what is saved, exit code 4 (README, "When things go wrong"), no traceback; every item
finished before the death is kept in complete, valid files (also one finished by the
other worker while the dying one still ran); rerunning the same command solves only what
is missing and gives the same numbers as a run that was never broken off.

The worker is really killed: the `motionuq` command runs as a subprocess with a real loky
pool, and `tests/worker_kill/sitecustomize.py`, put on its PYTHONPATH, makes the worker
that receives the chosen problem (or sweep weight) SIGKILL itself once the other worker's
result has been saved. No production code knows about it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pytest
from tests_support import PAPER, SMALL, small_paper_problem

from motionuq.commands.pareto import sweep
from motionuq.output import hdf5
from motionuq.parallel import EXIT_BROKEN_OFF, BrokenRunError, Runner
from motionuq.planning.pareto import sweep_weights

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX SIGKILL")

KILL_HOOK = Path(__file__).resolve().parent / "worker_kill"
DEATH = "a worker process died unexpectedly (exit code SIGKILL(-9))"


def _run(args: list[str], kill: str | None = None, after: Path | None = None):
    """Run `motionuq ARGS` (quiet, no figures, the SMALL problem); with `kill`, the worker
    that gets that item dies once `after` is written."""
    env = {key: value for key, value in os.environ.items() if not key.startswith("MOTIONUQ_TEST")}
    if kill is not None:
        env["PYTHONPATH"] = os.pathsep.join(
            [str(KILL_HOOK), *filter(None, [os.environ.get("PYTHONPATH")])]
        )
        env["MOTIONUQ_TEST_KILL"] = kill
        env["MOTIONUQ_TEST_KILL_AFTER"] = str(after)
    command = [sys.executable, "-c", "from motionuq.cli import main; main()", *args]
    command += ["--quiet", "--no-figures"]
    for override in SMALL:
        command += ["--set", override]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=180)


def _same_problem_named(name: str, folder: Path) -> Path:
    """The (SMALL) paper problem under another name, so results must agree to the bit."""
    text = PAPER.read_text().replace("name: paper-uncertain-effort", f"name: {name}", 1)
    path = folder / f"{name}.yaml"
    path.write_text(text)
    return path


def _assert_one_line(stderr: str, start: str, end: str) -> None:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(start) and lines[0].endswith(end), lines[0]
    assert "Traceback" not in stderr


@pytest.mark.slow
def test_batch_keeps_every_finished_problem_when_a_worker_dies(tmp_path: Path) -> None:
    files = [_same_problem_named(name, tmp_path) for name in ("doomed", "first", "last")]
    out = tmp_path / "out"
    args = ["solve", *map(str, files), "-o", str(out), "--workers", "2"]
    # "doomed" and "first" start together; the worker of "doomed" dies as soon as
    # first.h5 is written (the other worker then runs "last"): an earlier problem dies
    # after a later one finished.
    broken = _run(args, kill="problem:doomed", after=out / "first.h5")
    assert broken.returncode == EXIT_BROKEN_OFF, broken.stderr
    _assert_one_line(
        broken.stderr,
        f"the batch broke off: {DEATH}; 1 of 3 problems are solved and saved in {out} "
        "(see batch-summary.json)",
        "rerun the same command to solve the other 2",
    )
    assert sorted(p.name for p in out.iterdir()) == [
        "batch-summary.json", "batch-table.csv", "first.h5"]
    first = hdf5.read_plan(out / "first.h5")
    assert first.status == "converged"
    summary = json.loads((out / "batch-summary.json").read_text())
    rows = {row["name"]: row for row in summary["problems"]}
    assert rows["first"]["status"] == "converged"
    for name in ("doomed", "last"):
        assert rows[name]["status"] == "failed"
        assert rows[name]["message"] == f"not solved: the parallel run broke off ({DEATH})"
    first_bytes = (out / "first.h5").read_bytes()

    again = _run(args)
    assert again.returncode == 0, again.stderr
    assert again.stderr == ""
    rows = {r["name"]: r for r in json.loads((out / "batch-summary.json").read_text())["problems"]}
    assert [rows[n]["skipped"] for n in ("doomed", "first", "last")] == [False, True, False]
    assert (out / "first.h5").read_bytes() == first_bytes  # kept, not solved again
    for name in ("doomed", "last"):
        record = hdf5.read_plan(out / f"{name}.h5")
        assert record.status == "converged"
        # identity: a rerun, the same problem solved in another run: identical to the
        # last bit.
        np.testing.assert_array_equal(record.control_points, first.control_points)
        assert record.objective == first.objective
    assert sorted(p.name for p in out.iterdir()) == [
        "batch-summary.json", "batch-table.csv", "doomed.h5", "first.h5", "last.h5"
    ]


@pytest.mark.slow
def test_sweep_keeps_every_finished_point_when_a_worker_dies(tmp_path: Path) -> None:
    out = tmp_path / "out"
    path = out / "paper-uncertain-effort-pareto.h5"
    args = ["pareto", "sweep", str(PAPER), "--points", "4", "-o", str(out), "--workers", "2"]
    # The anchors 0 and 3 are solved in the main process; then points 1 and 2 run
    # together in the two workers, and the worker of point 2 dies as soon as point 1 is
    # added to the sweep file.
    weight = float(sweep_weights(4)[2])
    broken = _run(args, kill=f"weight:{weight!r}", after=path)
    assert broken.returncode == EXIT_BROKEN_OFF, broken.stderr
    _assert_one_line(
        broken.stderr,
        f"the sweep broke off: {DEATH}; 3 of 4 points are saved in {path}",
        "rerun the same command to finish",
    )
    assert [p.name for p in out.iterdir()] == [path.name]  # the table comes with the end
    before = hdf5.read_pareto(path)
    assert sorted(before.points) == [0, 1, 3]
    assert all(p.plan.status == "converged" for p in before.points.values())

    again = _run(args)
    assert again.returncode == 0, again.stderr
    assert again.stderr == ""
    after = hdf5.read_pareto(path)
    assert sorted(after.points) == [0, 1, 2, 3]
    for k, point in before.points.items():  # kept as they were, not solved again
        # identity: an HDF5 round trip of the kept point.
        np.testing.assert_array_equal(after.points[k].plan.control_points,  # identity, above
                                      point.plan.control_points)
        assert after.points[k].plan.timing == point.plan.timing
    # The same numbers as a sweep that was never broken off.
    _, reference = sweep(small_paper_problem(), tmp_path / "reference", n_points=4, workers=1)
    for k in range(4):
        # identity: the split over processes vs one process (the chains do not depend on
        # the workers): a rerun of the same solves.
        np.testing.assert_array_equal(after.points[k].plan.control_points,  # identity, above
                                      reference.points[k].plan.control_points)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [path.name, path.name.replace(".h5", "-table.csv")])


def _die_on_flag(item: tuple[int, str]) -> int:
    """Item 0 SIGKILLs its worker once the flag file exists; the others return at once."""
    value, flag = item
    if value == 0:
        deadline = time.monotonic() + 60.0
        while not os.path.exists(flag) and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(os.getpid(), signal.SIGKILL)
    return value * value


def test_runner_hands_over_finished_results_then_reports_the_death(tmp_path: Path) -> None:
    flag = str(tmp_path / "flag")
    received = []
    with (
        Runner(2, "loky") as runner,
        pytest.raises(BrokenRunError, match=r"^a worker process died unexpectedly \(exit"),
    ):
        for index, value in runner.imap_unordered(_die_on_flag, [(0, flag), (1, flag)]):
            received.append((index, value))
            Path(flag).touch()  # item 1 is in: now let item 0's worker die
    assert received == [(1, 1)]
    with Runner(2, "loky") as runner:  # a new pool works again
        assert sorted(runner.imap_unordered(abs, [-1, -2, -3])) == [(0, 1), (1, 2), (2, 3)]


def _finish_after(item: tuple[int, float]) -> int:
    """Item `index` finishes after `delay` s; index 2 then fails as a lost worker does."""
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    index, delay = item
    time.sleep(delay)
    if index == 2:
        raise TerminatedWorkerError("simulated lost worker")
    return index


def _refuse_to_load() -> None:
    raise ValueError("this result cannot be loaded")


class _UnloadableResult:
    """Pickles fine in the worker, fails to unpickle in the parent: loky then reports a
    broken pool ('A result has failed to un-serialize') although no worker died."""

    def __reduce__(self) -> tuple:
        return (_refuse_to_load, ())


def _unpicklable_result(_: int) -> object:
    return _UnloadableResult()


@pytest.mark.parametrize("backend", ["threading", "loky"])
def test_a_result_finished_while_the_caller_is_busy_is_not_lost(backend: str) -> None:
    """Item 1 finishes while the caller is still busy with item 0's result (saving it,
    drawing figures); then item 2's worker dies. Item 1 must still be handed over before
    the break is reported (joblib's unordered generator dropped it)."""
    received = []
    items = [(0, 0.0), (1, 0.2), (2, 0.4)]
    with Runner(3, backend) as runner, pytest.raises(BrokenRunError, match="lost worker"):
        for index, value in runner.imap_unordered(_finish_after, items):
            received.append((index, value))
            time.sleep(1.0)  # busy: items 1 and 2 finish meanwhile
    assert sorted(received) == [(0, 0), (1, 1)]


def test_a_broken_pool_that_is_no_worker_death_is_an_internal_error() -> None:
    """A result that cannot be pickled breaks loky's pool too, but a rerun would fail the
    same way: it must not be reported as 'broke off, rerun' (BrokenRunError, exit 4)."""
    with Runner(2, "loky") as runner:
        # loky's own BrokenProcessPool (a subclass of concurrent.futures'), passed through.
        with pytest.raises(BrokenProcessPool, match="failed to un-serialize") as caught:
            list(runner.imap_unordered(_unpicklable_result, [0, 1]))
    assert not isinstance(caught.value, BrokenRunError)
