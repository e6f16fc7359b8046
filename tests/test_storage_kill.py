"""SIGKILL during a write never leaves a half file under the final name.

A real subprocess rewrites a large result file over and over; the test kills it at random
moments and checks that the final name then holds either the earlier good file or one
complete new one, byte for byte the record that was meant. The records are rebuilt from
their generation number, stored in the file, so any mix of old and new data would show.
"""

from __future__ import annotations

import functools
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from test_storage import YAML, _assert_same, random_plan

from motionuq.output import hdf5
from motionuq.records import ParetoPoint, ParetoRecord, PlanRecord

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX SIGKILL"),
]

TESTS = Path(__file__).parent
PLAN_BULK = 50_000_000 // 8  # float64 values: a 50 MB plan file, so a write takes a while
POINT_BULK = 20_000_000 // 8
WEIGHTS = np.linspace(0.0, 1.0, 4)


@functools.cache
def _ramp(n_bulk: int) -> np.ndarray:
    ramp = np.arange(n_bulk, dtype=np.float64)
    ramp.flags.writeable = False
    return ramp


def make_plan(generation: int, n_bulk: int) -> PlanRecord:
    """The record of one generation; the bulk array makes the file large."""
    plan = random_plan(np.random.default_rng(generation))
    plan.sections = {"bulk": {"generation": generation, "values": _ramp(n_bulk) + generation}}
    return plan


def assert_is_generation(plan: PlanRecord, n_bulk: int) -> int:
    """Check `plan` is exactly the record of the generation it says it is; return that."""
    generation = plan.sections["bulk"]["generation"]
    expected = make_plan(generation, n_bulk)
    values = plan.sections["bulk"].pop("values")
    # The bulk is compared with plain array_equal: the generic comparison costs seconds.
    # identity: an HDF5 round trip of the values this same make_plan computes.
    assert values.dtype == np.float64 and values.shape == (n_bulk,)
    assert np.array_equal(values, expected.sections["bulk"].pop("values"))
    _assert_same(plan, expected)
    return generation


def make_point(index: int, generation: int, n_bulk: int) -> ParetoPoint:
    return ParetoPoint(
        index=index, weight=float(WEIGHTS[index]), plan=make_plan(generation, n_bulk)
    )


def child_main(mode: str, path: str, first_generation: int) -> None:
    """Run in the subprocess: write generation after generation until killed."""
    _ramp(PLAN_BULK if mode == "plan" else POINT_BULK)
    print("ready", flush=True)
    generation = first_generation
    while True:
        if mode == "plan":
            hdf5.write_plan(path, make_plan(generation, PLAN_BULK))
        else:  # replace the two big points of the sweep in turn
            point = make_point(2 + generation % 2, generation, POINT_BULK)
            hdf5.write_pareto_point(path, point, YAML, WEIGHTS)
        generation += 1


CHILD = (
    "import sys; sys.path.insert(0, sys.argv[1]); import test_storage_kill as t; "
    "t.child_main(sys.argv[2], sys.argv[3], int(sys.argv[4]))"
)


def _run_and_kill(mode: str, path: Path, first_generation: int, delay: float) -> None:
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(TESTS), mode, str(path), str(first_generation)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = child.stdout.readline()
        if line.strip() != "ready":
            child.wait(timeout=10)
            pytest.fail(f"child did not start: {line!r}\n{child.stderr.read()}")
        time.sleep(delay)
        assert child.poll() is None, f"child exited early:\n{child.stderr.read()}"
        os.kill(child.pid, signal.SIGKILL)
        assert child.wait(timeout=10) == -signal.SIGKILL
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        child.stdout.close()
        child.stderr.close()


def _remove_temp_files(path: Path) -> int:
    """Remove what the killed writer left; every leftover must be a temporary name."""
    pattern = re.compile(rf"\.{re.escape(path.name)}\.tmp-\d+-[0-9a-f]+")
    leftovers = [p for p in path.parent.iterdir() if p != path]
    for p in leftovers:
        assert pattern.fullmatch(p.name), f"unexpected file {p.name}"
        p.unlink()
    return len(leftovers)


MAX_ROUNDS = 20


def test_sigkill_during_write_plan_leaves_the_old_or_the_new_file(tmp_path: Path) -> None:
    path = tmp_path / "big.h5"
    hdf5.write_plan(path, make_plan(0, PLAN_BULK))
    current = 0
    rng = np.random.default_rng(2024)
    # Five kills at fixed random delays, then more (up to MAX_ROUNDS in all) until one has
    # landed in the middle of a write: whether one does depends on this machine's speed.
    delays = [0.02, *rng.uniform(0.05, 0.6, MAX_ROUNDS - 1)]
    interrupted = 0
    for round_, delay in enumerate(delays, start=1):
        if round_ > 5 and interrupted:
            break
        first = 1000 * round_
        _run_and_kill("plan", path, first, delay)
        interrupted += _remove_temp_files(path) > 0
        generation = assert_is_generation(hdf5.read_plan(path), PLAN_BULK)
        assert generation == current or generation >= first, (delay, generation, current)
        current = generation
    # Guard against a vacuous pass: some kill must have landed in the middle of a write.
    assert interrupted >= 1, delays


def test_sigkill_during_write_pareto_point_keeps_earlier_points(tmp_path: Path) -> None:
    path = tmp_path / "arm-pareto.h5"
    earlier = {i: make_point(i, 100 + i, 10) for i in (0, 1)}
    hdf5.write_pareto(path, ParetoRecord(YAML, WEIGHTS, points=dict(earlier)))
    solved: dict[int, int] = {}  # generation of each big point now in the file
    rng = np.random.default_rng(7)
    delays = [0.02, *rng.uniform(0.05, 0.6, 3)]
    interrupted = 0
    for round_, delay in enumerate(delays, start=1):
        first = 1000 * round_
        _run_and_kill("pareto", path, first, delay)
        interrupted += _remove_temp_files(path) > 0
        back = hdf5.read_pareto(path)
        assert set(back.points) >= {0, 1}
        for i in (0, 1):
            _assert_same(back.points[i], earlier[i])
        for i in sorted(set(back.points) - {0, 1}):
            assert back.points[i].weight == WEIGHTS[i]
            generation = assert_is_generation(back.points[i].plan, POINT_BULK)
            assert generation % 2 == i % 2, (i, generation)
            assert generation == solved.get(i) or generation >= first, (delay, i, generation)
            solved[i] = generation
    assert interrupted >= 1, delays
