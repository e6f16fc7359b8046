"""Runners give the same results in the same order on every backend; a sweep on a real
dask LocalCluster gives the same numbers as one worker."""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import small_paper_problem

from motionuq.commands.pareto import sweep
from motionuq.parallel import BACKENDS, Runner


def _square(x: int) -> int:
    return x * x


@pytest.mark.parametrize("backend", [b for b in BACKENDS if b != "dask"])
def test_runner_keeps_order(backend):
    with Runner(2, backend) as runner:
        assert runner.map(_square, range(7)) == [x * x for x in range(7)]
        assert list(runner.imap(_square, range(5))) == [x * x for x in range(5)]


def test_runner_refuses_unknown_backend():
    with pytest.raises(ValueError, match="unknown backend 'spark'; valid: loky, threading"):
        Runner(2, "spark")


def test_sweep_on_a_local_dask_cluster_matches_one_worker(tmp_path):
    problem = small_paper_problem()
    _, serial = sweep(problem, tmp_path / "serial", n_points=4, workers=1)
    # No scheduler address: the dask backend starts a LocalCluster of 2 worker processes.
    _, dask = sweep(problem, tmp_path / "dask", n_points=4, workers=2, backend="dask")
    assert sorted(dask.points) == sorted(serial.points) == [0, 1, 2, 3]
    for k in serial.points:
        # identity: the split over processes vs one process. Same tasks, same
        # deterministic numerics: identical to the last bit.
        np.testing.assert_array_equal(  # identity, above
            dask.points[k].plan.control_points, serial.points[k].plan.control_points
        )


def test_certify_on_a_local_dask_cluster_matches_one_process():
    """Large certifications run through the same backends: chunks of CHUNK systems on a
    LocalCluster of 2 workers give the one-process numbers bit for bit."""
    from motionuq.checks.certify import CHUNK, certify
    from motionuq.nlp.assemble import build
    from motionuq.planning.starts import initial_plan

    built = build(small_paper_problem())
    plan = initial_plan(built)
    samples = 2 * CHUNK + 100  # several chunks (plus the support grid)
    serial = certify(built, plan, samples, seed=3)
    with Runner(2, "dask") as runner:
        distributed = certify(built, plan, samples, seed=3, runner=runner)
    serial, distributed = serial.as_section(), distributed.as_section()
    assert serial.keys() == distributed.keys()
    for key, value in serial.items():
        # identity: the split over processes vs one process; the chunks are fixed (CHUNK
        # systems each), so both integrate the same chunks and combine them in order.
        np.testing.assert_array_equal(np.asarray(distributed[key]), np.asarray(value), key)
