"""A batch's motion integrated in parts on several cores (`motionuq.models.split`) is the
whole batch's, bit for bit, and so is a solve with `--workers 2`; a part's failure names
the whole batch's sample; a resident worker re-raises its method's exceptions and its
death is a `BrokenRunError` (exit 4).

Bit for bit, not to a tolerance: every sample's integration is its own arithmetic (the
same operations on its own states, whatever the batch around it), so a split can only
move numbers if it changes what is computed.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from motionuq.checks import certify as certify_module
from motionuq.errors import BrokenRunError, SimulationError
from motionuq.models import split
from motionuq.models.split import SplitSystems, _first
from motionuq.nlp.assemble import build, planning_problem
from motionuq.parallel import Runner
from motionuq.planning import planner
from motionuq.planning.planner import plan
from motionuq.planning.starts import initial_plan
from motionuq.resident import Resident
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
CLOSED_LOOP = ("formulation=inverse", "controller.kind=pd", "task.time_points=11")


def _same_outputs(whole, parts) -> None:
    for name in ("states_dual", "points_dual", "tip_dual", "wall_dual", "obstacles_dual"):
        a, b = getattr(whole, name), getattr(parts, name)
        # identity: the split over processes vs one process; a split batch integrates
        # sample by sample (models.base.integrates_per_sample), so each part runs the same
        # per-sample code on the same inputs as the whole batch.
        assert np.array_equal(a.value, b.value), name
        assert np.array_equal(a.tangent, b.tangent), name  # identity: as the values


@pytest.mark.parametrize(
    ("path", "overrides"),
    [(TEST_ARM, CLOSED_LOOP), (PAPER, ("uncertainty.order=2",)),
     (PAPER, ("uncertainty.order=2", "formulation=inverse", "controller.kind=pd",
              "controls.control_points=8"))],
    ids=["urdf-closed-loop", "planar-open-loop", "planar-closed-loop"],
)
def test_split_motion_is_the_whole_batch_bit_for_bit(path, overrides, monkeypatch):
    monkeypatch.setattr(split, "SPLIT_MIN_SECONDS", 0.0)
    monkeypatch.setattr(split, "SLOW_MOTIONS", 1)
    built = build(load_problem(path, overrides))
    x = initial_plan(built)
    whole = planning_problem(built).formulation
    parted = planning_problem(dataclasses.replace(built, sample_workers=2)).formulation
    assert isinstance(parted.systems, SplitSystems)
    assert len(parted.systems.parts) == 2 and parted.n_samples >= 4
    first = parted.outputs(x, with_directions=True)  # whole, here; then starts the parts
    assert parted.systems.splitting
    _same_outputs(whole.outputs(x, with_directions=True), first)
    _same_outputs(whole.outputs(x, with_directions=True), parted.outputs(x, True))
    values = parted.outputs(x)
    # identity: the split over processes vs one process (as in _same_outputs).
    assert np.array_equal(values.states, whole.outputs(x).states)
    parted.systems.close()


def test_a_cheap_batch_never_splits():
    """The paper arm's motion takes milliseconds: below SPLIT_MIN_SECONDS, no process."""
    built = dataclasses.replace(build(load_problem(PAPER)), sample_workers=2)
    formulation = planning_problem(built).formulation
    x = initial_plan(built)
    for _ in range(3):
        formulation.outputs(x, with_directions=True)
    assert not formulation.systems.splitting


def _few_certified_systems(monkeypatch) -> None:
    """A converged sigma-mode closed loop of a robot with joint limits is certified once for
    its hard limits (`planner.hard_limit_check`) on the default 2,000 random systems and
    the support grid (343 for the test arm's three inputs): minutes of closed-loop replays
    that these tests of the split do not need; 10 and 8 instead."""
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", 10)
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 8)


def test_a_solve_on_two_workers_is_the_solve_on_one(monkeypatch):
    _few_certified_systems(monkeypatch)
    monkeypatch.setattr(split, "SPLIT_MIN_SECONDS", 0.0)
    monkeypatch.setattr(split, "SLOW_MOTIONS", 1)
    started = []
    original = SplitSystems.start
    monkeypatch.setattr(SplitSystems, "start", lambda self: (started.append(1), original(self)))
    built = build(load_problem(TEST_ARM, (*CLOSED_LOOP, "solver.max_iterations=15")))
    one = plan(built)
    assert not started
    two = plan(built, runner=Runner(2))
    assert started  # the uncertain phase did integrate in parts
    assert two.result.status == one.result.status
    # identity: the split over processes vs one process, for the whole solve.
    assert np.array_equal(two.result.control_points, one.result.control_points)
    assert two.result.iterations == one.result.iterations


def test_a_part_failure_names_the_whole_batch_sample():
    """The earliest time wins, then the lowest sample, counted from the part's start."""
    late = SimulationError("the state became non-finite", sample=0, time=0.8)
    early = SimulationError("the state became non-finite", sample=1, time=0.3)
    tie = SimulationError("the state became non-finite", sample=0, time=0.3)
    chosen = _first([(late, 0), (early, 8), (tie, 12)])
    assert (chosen.sample, chosen.time) == (9, 0.3)
    assert str(chosen) == "the state became non-finite; sample 9; t = 0.3 s"


def test_a_split_blow_up_is_the_whole_batch_error(monkeypatch):
    """Torques far beyond the arm's: every sample leaves the finite numbers, the split
    batch raises what the whole one does."""
    monkeypatch.setattr(split, "SPLIT_MIN_SECONDS", 0.0)
    built = build(load_problem(PAPER, ("uncertainty.order=2", "numerics.method=rk4",
                                       "numerics.max_step=null")))  # fmt: skip
    x = np.full_like(initial_plan(built), 1e6)
    whole = planning_problem(built).formulation
    parted = planning_problem(dataclasses.replace(built, sample_workers=2)).formulation
    parted.systems.start()
    with pytest.raises(SimulationError) as expected:
        whole.outputs(x)
    with pytest.raises(SimulationError) as got:
        parted.outputs(x)
    assert str(got.value) == str(expected.value)
    parted.systems.close()


class _Target:
    def echo(self, value):
        return value

    def fail(self):
        raise ValueError("a method failed")

    def pid(self):
        return os.getpid()


def test_a_resident_answers_in_order_and_re_raises():
    resident = Resident(_Target)
    for value in (1, "two", np.arange(3)):
        resident.submit("echo", value)
    assert resident.result() == 1 and resident.result() == "two"
    # identity: a copy of integers through the worker and back.
    assert np.array_equal(resident.result(), np.arange(3))
    resident.submit("fail")
    with pytest.raises(ValueError, match="a method failed"):
        resident.result()
    resident.submit("echo", 4)
    assert resident.result() == 4
    resident.close()
    assert not resident.alive


def test_a_dead_resident_is_a_broken_run():
    resident = Resident(_Target)
    resident.submit("pid")
    os.kill(resident.result(), signal.SIGKILL)
    with pytest.raises(BrokenRunError, match="died unexpectedly"):
        resident.submit("echo", 1)
        resident.result()


class _Sleeper:
    def sleep(self, seconds):
        time.sleep(seconds)
        return seconds

    def echo(self, value):
        return value


def _refuse(*_args):
    raise ValueError("cannot build the target")


def test_an_interrupted_wait_stops_the_worker_and_a_split_restarts():
    """Ctrl-C while waiting for an answer: the worker is stopped (its answer could not be
    matched to its request any more), never read one call late."""
    resident = Resident(_Sleeper)
    resident.submit("echo", 0)
    assert resident.result() == 0
    resident.submit("sleep", 2.0)
    # A real SIGINT to the main thread (interrupt_main would only flag it, to be raised
    # once the blocking read had returned): the read is interrupted, as by Ctrl-C. With
    # Python's own handler and SIGINT unblocked, whatever the process inherited or an
    # earlier test left (a clean-clone run of the suite did not raise without them).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    blocked = signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    try:
        main = threading.main_thread().ident
        threading.Timer(0.3, signal.pthread_kill, (main, signal.SIGINT)).start()
        with pytest.raises(KeyboardInterrupt):
            resident.result()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
        signal.signal(signal.SIGINT, previous)
    assert not resident.alive
    with pytest.raises(BrokenRunError):
        resident.submit("echo", 1)
        resident.result()


def test_a_target_that_cannot_be_built_raises_its_error():
    """Even after a request larger than the pipe's buffer (the worker keeps reading)."""
    resident = Resident(_refuse)
    resident.submit("echo", np.zeros(2_000_000))
    with pytest.raises(ValueError, match="cannot build the target"):
        resident.result()
    assert not resident.alive


def test_a_batch_that_does_not_integrate_per_sample_is_not_split():
    """The generic integrator's batch products round by position: such a batch stays whole."""
    from motionuq.nlp.formulation import sample_systems

    class Plain:
        n_samples = 4

    class Model:
        def systems(self, theta):
            return Plain()

    _, systems = sample_systems(Model(), np.ones((4, 1)), workers=2)
    assert isinstance(systems, Plain)


def test_the_command_line_solve_splits_with_workers(monkeypatch, tmp_path):
    """`motionuq solve FILE --workers 2` reaches the planner's runner: the batch splits and
    the result file holds the one-worker plan."""
    from typer.testing import CliRunner

    from motionuq import cli
    from motionuq.output import hdf5

    _few_certified_systems(monkeypatch)
    monkeypatch.setattr(split, "SPLIT_MIN_SECONDS", 0.0)
    monkeypatch.setattr(split, "SLOW_MOTIONS", 1)
    started = []
    original = SplitSystems.start
    monkeypatch.setattr(SplitSystems, "start", lambda self: (started.append(1), original(self)))
    sets = [a for o in (*CLOSED_LOOP, "solver.max_iterations=15") for a in ("--set", o)]
    plans = []
    for workers in ("1", "2"):
        out = tmp_path / workers
        result = CliRunner().invoke(cli.app, ["solve", str(TEST_ARM), "-o", str(out), *sets,
                                              "--workers", workers, "--no-figures", "--quiet"])
        assert result.exit_code in (0, 1), result.output
        plans.append(hdf5.read_plan(out / "test-arm.h5").control_points)
        assert bool(started) == (workers == "2")
    # identity: the split over processes vs one process, through the CLI and HDF5.
    assert np.array_equal(plans[0], plans[1])
