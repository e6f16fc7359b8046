"""configs/examples/upright-three-link.yaml: an arm above the horizontal that open loop
cannot serve. Its inverse form (position control) solves in worst-case mode and certifies
on the true dynamics with no system breaking a constraint by more than 0.1 mm. (The
closed-loop form takes ~90 s, most of it certify's 2,400 closed-loop systems: measured in
the README, not here.)"""

from __future__ import annotations

from pathlib import Path

from motionuq.commands import workflows

ROOT = Path(__file__).resolve().parents[1]
UPRIGHT = ROOT / "configs" / "examples" / "upright-three-link.yaml"


def test_the_upright_arm_is_certified_in_the_inverse_form(tmp_path: Path) -> None:
    output = workflows.solve(UPRIGHT, tmp_path, ("controller=null",), figures=False)
    record = output.record
    assert record.status == "converged", record.message
    check = record.sections["certify"]  # the planner's final check (2,000 + 400 systems)
    assert check["systems"] == 2400
    assert check["share_violating_beyond_tolerance"] == 0.0
    assert check["worst_violation"] <= 1e-4
    assert check["share_torque_exceeding"] == 0.0
