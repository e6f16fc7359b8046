"""The status and the exit code are part of the numbers: never `converged` (exit 0) when the
plan is known to break a constraint, or when its statistics rest on a surrogate that its
own error estimate rejects.

1. An upright, lightly damped 2-link arm in worst-case mode (the defect of issue 13,
   reduced to run in seconds): SLSQP converges on the order-2 surrogate, round 0 of
   certify-and-tighten finds a system breaking a constraint on the true dynamics by about
   0.4 m and the tightened re-solve ends infeasible. Before, the untightened plan came back
   `converged` with exit 0; now it is `not-certified`, exit 1, the worst violation in its
   message, and `motionuq certify` on the file agrees that a system breaks a constraint.
2. The paper problem at order 1: SLSQP converges, but the surrogate's pooled
   leave-one-out error is far above `uncertainty.max_loo_error` (0.1): `inaccurate`, exit 1.
   At the paper's order 5 (LOO 0.03) the same solve is `converged` (tests/test_solve.py).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from motionuq import cli
from motionuq.checks.certify import TOLERANCE
from motionuq.output import hdf5

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"

UPRIGHT = """
name: upright-two-link
system:
  gravity: 9.81
  links:
    - {length: 0.6, mass: 1.0}
    - {length: 0.5, mass: 0.8}
  payload_mass: 0.5
  joint_damping: [0.2, 0.1]
uncertainty:
  order: 2
  parameters:
    payload_mass: {distribution: uniform, low: 0.2, high: 0.8}
task:
  duration: 1.0
  q0: [pi/3, -pi/6]
  qf: [2*pi/3, pi/6]
  time_points: 41
controls:
  control_points: 8
  torque_limits: [[-40, 40], [-20, 20]]
environment:
  wall: {point: [0, 0], normal: [0, 1]}
  obstacles:
    - {shape: circle, center: [-0.15, 1.0], radius: 0.1}
constraints:
  mode: worst-case
solver:
  tolerance: 1.0e-6
numerics:
  max_step: 0.02
"""

runner = CliRunner()


def invoke(*args: object):
    return runner.invoke(cli.app, [str(a) for a in args])


@pytest.mark.slow
def test_worst_case_plan_breaking_a_constraint_is_never_converged(tmp_path) -> None:
    problem = tmp_path / "upright.yaml"
    problem.write_text(UPRIGHT)
    solved = invoke("solve", problem, "-o", tmp_path, "-q", "--no-figures")
    record = hdf5.read_plan(tmp_path / "upright-two-link.h5")
    rounds = record.sections["tightening"]
    # The case is the defect's: round 0 was a converged plan that breaks a constraint on
    # the true dynamics by far more than the tolerance, and the re-solve failed.
    assert rounds["00"]["status"] == "converged"
    assert rounds["00"]["worst_violation"] > 100 * TOLERANCE
    assert rounds["01"]["status"] != "converged"
    # The verdict: not converged, exit 1, the violation named, the margin the plan's own.
    assert record.status == "not-certified"
    assert solved.exit_code == 1, solved.output
    assert "breaks a constraint on the true dynamics by" in record.message
    assert record.constraints["margin"] == 0.0
    # And certify on the file agrees that the plan breaks a constraint.
    certified = invoke("certify", tmp_path / "upright-two-link.h5", "--json")
    assert certified.exit_code == 0, certified.output
    section = hdf5.read_plan(tmp_path / "upright-two-link.h5").sections["certify"]
    assert section["worst_violation"] > TOLERANCE
    assert section["share_violating_beyond_tolerance"] > 0.0


def test_a_rejected_surrogate_is_inaccurate_not_converged(tmp_path) -> None:
    solved = invoke(
        "solve", PAPER, "-o", tmp_path, "-q", "--no-figures", "--set", "uncertainty.order=1"
    )
    record = hdf5.read_plan(tmp_path / "paper-uncertain-effort.h5")
    # SLSQP itself converged (its start records say so) ...
    uncertain = [s for s in record.sections["starts"].values() if s["phase"] == "uncertain"]
    assert any(s["status"] == "converged" for s in uncertain)
    # ... but the surrogate's own error estimate rejects it.
    assert record.attrs["max_loo_error_outputs"] > 0.1
    assert record.status == "inaccurate"
    assert solved.exit_code == 1, solved.output
    assert "uncertainty.max_loo_error" in record.message
