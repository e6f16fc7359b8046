"""Certification: the share of random systems outside the worst case's coverage box.

One small sigma-mode design of the paper problem (uniform payload, `SMALL` overrides) is
solved once and certified on variants of its problem: as it is (every input bounded), with
a normal payload, and with a normal payload and a normal first link (two unbounded
inputs). The coverage is lowered to 0.9 so that a tenth of the random systems fall outside
the box and 2,000 of them test the share within 4 binomial standard errors.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from tests_support import PAPER, SMALL, rounding_tolerance
from typer.testing import CliRunner

from motionuq import cli
from motionuq.checks.certify import CertifyResult, certify
from motionuq.commands import workflows
from motionuq.errors import EXIT_OK
from motionuq.nlp.assemble import build
from motionuq.output import hdf5
from motionuq.output.report import certify_table
from motionuq.parallel import Runner
from motionuq.planning.planner import plan
from motionuq.spec import load_problem

NORMAL_PAYLOAD = "uncertainty.parameters.payload_mass={distribution: normal, mean: 1.0, std: 0.15}"
NORMAL_LINK = "uncertainty.parameters.links.0.length={distribution: normal, mean: 1.0, std: 0.01}"
COVERAGE = "constraints.coverage=0.9"
SAMPLES = 2000
# The `certify` group of a result file, in order (CertifyResult's fields).
SECTION_KEYS = (
    "systems",
    "random_systems",
    "support_grid_systems",
    "seed",
    "fine_grid_points",
    "share_violating",
    "share_violating_random",
    "share_violating_beyond_tolerance",
    "tolerance",
    "worst_violation",
    "worst_parameters",
    "torque_violation",
    "geometric_violation",
    "share_geometric_violating",
    "share_torque_exceeding",
    "joint_limit_violation",
    "share_joint_limit_exceeding",
    "terminal_error_mean",
    "terminal_error_std",
    "terminal_error_max_norm",
    "terminal_error_p95_norm",
    "constraints_mode",
    "coverage",
    "unbounded_inputs",
    "random_systems_outside",
    "share_random_outside",
    "expected_share_random_outside",
    "share_violating_random_inside",
    "share_violating_random_outside",
    "share_violating_random_low",
    "share_violating_random_high",
    "probability",
    "probability_holds",
    "covered_geometric_violation",
    "covered_torque_violation",
    "covered_joint_limit_violation",
    "stopped_early",
)
NEW_KEYS = (
    "coverage",
    "unbounded_inputs",
    "random_systems_outside",
    "share_random_outside",
    "expected_share_random_outside",
    "share_violating_random_inside",
    "share_violating_random_outside",
)


@pytest.fixture(scope="module")
def control_points() -> np.ndarray:
    """Control points (8, 2) [N m] of the small paper problem's sigma-mode design."""
    outcome = plan(build(load_problem(PAPER, overrides=SMALL)))
    assert outcome.result.status == "converged"
    return outcome.result.control_points


def _certify(control_points: np.ndarray, *overrides: str, samples: int = SAMPLES) -> CertifyResult:
    return certify(build(load_problem(PAPER, overrides=SMALL + overrides)), control_points,
                   samples, seed=7)  # fmt: skip


def _assert_split_adds_up(result: CertifyResult) -> None:
    """Inside and outside violation shares, weighted by the systems there, give the
    share of violating random systems: exactly in counts, to rounding in shares."""
    n = result.random_systems
    n_out = result.random_systems_outside
    n_in = n - n_out
    # exact: a mean of booleans is an exact integer sum and one correctly rounded division,
    # the same as n_out / n.
    assert result.share_random_outside == n_out / n
    counts = [0, 0]
    for k, (count, key) in enumerate(((n_in, "inside"), (n_out, "outside"))):
        share = getattr(result, f"share_violating_random_{key}")
        if count:
            counts[k] = share * count
            assert counts[k] == pytest.approx(round(counts[k]), abs=1e-9)
        else:
            assert math.isnan(share)
    assert round(counts[0]) + round(counts[1]) == round(result.share_violating_random * n)
    weighted = sum(c / n for c in counts)
    # rounding: a product, a division and a sum of two shares (each <= 1) against one
    # division: a few operations on operands of size 1.
    assert weighted == pytest.approx(
        result.share_violating_random, rel=1e-12, abs=rounding_tolerance(1.0, 6)
    )


def test_the_section_is_the_certify_group_format(control_points):
    """`as_section` gives the stored `certify` group: these keys in this order, numbers as
    Python ints / floats, the worst system as a dict, the terminal error as (2,) arrays;
    the dict it gives is the caller's (the record stays as it was)."""
    result = _certify(control_points, samples=50)
    section = result.as_section()
    assert tuple(section) == SECTION_KEYS
    for key in ("systems", "random_systems", "support_grid_systems", "seed",
                "fine_grid_points", "unbounded_inputs", "random_systems_outside"):  # fmt: skip
        assert type(section[key]) is int, key
    assert type(section["worst_violation"]) is float
    assert section["worst_parameters"] == {"payload_mass": result.worst_parameters["payload_mass"]}
    assert section["constraints_mode"] == "sigma"
    # A planar arm has no joint limits: nothing to exceed.
    assert section["joint_limit_violation"] == -math.inf
    assert section["share_joint_limit_exceeding"] == 0.0
    assert section["stopped_early"] is False  # `motionuq certify` checks every system
    for key in ("terminal_error_mean", "terminal_error_std"):
        assert section[key].shape == (2,)
    section["worst_parameters"]["payload_mass"] = -1.0
    assert result.worst_parameters["payload_mass"] > 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.systems = 0  # type: ignore[misc]


def test_bounded_inputs_have_no_system_outside(control_points):
    result = _certify(control_points, COVERAGE, samples=300)
    # exact: every input bounded, so no system is outside (a mean of all-False masks is
    # 0.0, 1 - P(box) is 1.0 - 1.0) and the inside share is the same mean of the same mask.
    assert result.unbounded_inputs == 0
    assert result.random_systems_outside == 0
    assert result.share_random_outside == 0.0
    assert result.expected_share_random_outside == 0.0
    assert result.coverage == 0.9
    assert result.share_violating_random_inside == result.share_violating_random
    assert math.isnan(result.share_violating_random_outside)
    _assert_split_adds_up(result)
    text = certify_table(result.as_section())
    assert "the whole support (every input bounded)" in text
    assert "- (none outside)" in text


def _binomial_check(result: CertifyResult, expected: float) -> None:
    assert result.expected_share_random_outside == pytest.approx(expected, rel=1e-12)
    se = math.sqrt(expected * (1.0 - expected) / result.random_systems)
    assert abs(result.share_random_outside - expected) <= 4.0 * se


def test_normal_input_share_outside_matches_coverage(control_points):
    result = _certify(control_points, NORMAL_PAYLOAD, COVERAGE)
    assert result.unbounded_inputs == 1
    _binomial_check(result, 1.0 - 0.9**1)
    # The design was made for payloads in [0.5, 1.5] kg: some systems collide, so the split
    # is not trivial.
    assert 0.0 < result.share_violating_random < 1.0
    _assert_split_adds_up(result)
    text = certify_table(result.as_section())
    assert "holds probability 0.9 of the 1 unbounded input(s)" in text
    assert "share of random systems outside that box" in text


def test_two_normal_inputs_share_the_coverage(control_points):
    """The box holds `coverage` as a whole (each of the k inputs coverage**(1/k)), so the
    expected share outside is 1 - coverage, not 1 - coverage**k (0.19 here)."""
    result = _certify(control_points, NORMAL_PAYLOAD, NORMAL_LINK, COVERAGE)
    assert result.unbounded_inputs == 2
    _binomial_check(result, 1.0 - 0.9)
    _assert_split_adds_up(result)


class _CountingRunner(Runner):
    """A one-process runner that counts its runs over items (certify streams its chunks
    through `imap`, for its progress count) and whether it was closed."""

    def __init__(self) -> None:
        super().__init__(1)
        self.maps, self.closed = 0, False

    def map(self, function, items):
        self.maps += 1
        return super().map(function, items)

    def imap(self, function, items):
        self.maps += 1
        return super().imap(function, items)

    def close(self) -> None:
        self.closed = True
        super().close()


def test_stored_read_back_and_old_files_still_shown(control_points, tmp_path):
    problem = load_problem(PAPER, overrides=(*SMALL, NORMAL_PAYLOAD, COVERAGE))
    path = workflows.solve(None, tmp_path, figures=False, problem=problem).result_path
    result = workflows.certify_result(path, samples=200, seed=3)
    section = hdf5.read_plan(path).sections["certify"]
    # A runner passed in is the one used, and it is left open (the caller owns it).
    runner = _CountingRunner()
    again = workflows.certify_result(path, samples=200, seed=3, runner=runner)
    assert runner.maps == 1 and not runner.closed
    for key, value in result.as_section().items():
        # identity: a rerun of the same certification (same file, samples and seed).
        np.testing.assert_equal(getattr(again, key), value, err_msg=key)
    for key in NEW_KEYS:
        assert key in section, key
        # identity: the HDF5 round trip of the numbers certify_result stored.
        np.testing.assert_equal(section[key], getattr(result, key))
    runner = CliRunner()
    shown = runner.invoke(cli.app, ["show", str(path)])
    assert shown.exit_code == EXIT_OK, shown.output
    assert "share breaking, among those outside" in shown.stdout
    # A file certified before these keys existed: read and shown, the rows say so.
    old = Path(shutil.copy(path, tmp_path / "old.h5"))
    hdf5.update_sections(old, {"certify": {k: v for k, v in result.as_section().items()
                                              if k not in NEW_KEYS}})  # fmt: skip
    assert not set(NEW_KEYS) & set(hdf5.read_plan(old).sections["certify"])
    for args in (["show", str(old)], ["show", str(old), "--json"]):
        shown = runner.invoke(cli.app, args)
        assert shown.exit_code == EXIT_OK, shown.output
    assert "share breaking a constraint" in runner.invoke(cli.app, ["show", str(old)]).stdout
    assert "not recorded (older file" in runner.invoke(cli.app, ["show", str(old)]).stdout


def test_certify_on_two_workers_gives_the_same_numbers(control_points):
    """Chunks of CHUNK systems are cut before dispatch and put back in order, so two loky
    workers (and any backend) give the numbers of one process, bit for bit."""
    from motionuq.checks.certify import CHUNK

    built = build(load_problem(PAPER, overrides=(*SMALL, NORMAL_PAYLOAD)))
    assert SAMPLES > 2 * CHUNK  # several chunks, so the two workers share the work
    serial = certify(built, control_points, SAMPLES, seed=7)
    with Runner(2, "loky") as runner:
        parallel = certify(built, control_points, SAMPLES, seed=7, runner=runner)
    serial, parallel = serial.as_section(), parallel.as_section()
    assert serial.keys() == parallel.keys()
    for key, value in serial.items():
        # identity: the same chunks on two processes against one process.
        np.testing.assert_array_equal(np.asarray(parallel[key]), np.asarray(value), err_msg=key)


def test_torque_rounding_is_not_a_broken_constraint():
    """The spline torque may pass a limit by rounding only (control points are clipped to
    the limits): an overshoot of 1e-13 N m must not count as breaking, one of 1e-3 must
    (every system then breaks). Before, a 1e-14 overshoot made every system of the
    paper's terminal-variance design 'break' (share 1 against 0.23 geometric)."""
    from motionuq.nlp.assemble import torque_bounds

    built = build(load_problem(PAPER.with_name("deterministic.yaml")))
    optimum = plan(built).result.control_points
    high = torque_bounds(built.problem)[1]
    # The effort optimum ends on joint 1's limit (to the rounding of SLSQP's scaling, a
    # division and a product on the 10 N m limit); a clamped spline's end value is its last
    # control point, so moving that point past the limit is an overshoot of that size (to
    # an ulp of the limit, 1.8e-15 N m) at t_f.
    assert optimum[-1, 1] == pytest.approx(high[1], abs=rounding_tolerance(abs(high[1]), 2))
    for overshoot, broken in ((1e-13, False), (1e-3, True)):
        bumped = optimum.copy()
        bumped[-1, 1] = high[1] + overshoot
        result = certify(built, bumped, 10, seed=0)
        # 1e-13 N m is ~56 ulps of the limit: above the spline's end-value rounding.
        assert result.torque_violation > 0
        assert result.share_torque_exceeding == float(broken), overshoot
        # The optimum also touches an obstacle: its true clearance is ~0 (-6e-12 m here),
        # a sign set by the integration's error, not by the plan. So the torque's part is
        # asserted: not counted, a system breaks exactly when its geometry does (the same
        # mask); counted, every system breaks.
        expected = 1.0 if broken else result.share_geometric_violating
        assert result.share_violating == expected, overshoot


def test_the_box_is_named_for_what_the_design_used(control_points):
    """A sigma-mode design never used the coverage box: the table says 'what worst-case
    mode would cover'; a worst-case certificate (and an older file without the key) names
    it the worst case's coverage box."""
    result = _certify(control_points, samples=50)
    section = result.as_section()
    assert result.constraints_mode == "sigma"
    assert "central box (what worst-case mode would cover)" in certify_table(section)
    for worst_case in ({**section, "constraints_mode": "worst-case"},
                       {k: v for k, v in section.items() if k != "constraints_mode"}):
        assert "coverage box of the worst case" in certify_table(worst_case)
