"""The spatial robot examples under configs/robots (SPEC "Spatial robots").

Every example loads and is what its comment says (a URDF robot of example-robot-data,
the inverse formulation, the URDF's torque limits, an uncertain payload, worst-case
constraints). The Panda example, solved: its deterministic optimum touches the box or
the table (the smallest clearance on the task grid at most 1 mm: the uncertainty
matters), and its worst-case design, solved at a reduced size (fewer grid times, an
order-1 gPC: the torques are affine in the payload mass, so order 1 is exact for them),
is converged and certified: no system breaks a constraint by more than certify's
tolerance (0.1 mm) on the true dynamics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motionuq.checks.certify import TOLERANCE, certify
from motionuq.commands import workflows
from motionuq.nlp.assemble import build
from motionuq.planning import planner
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "configs" / "robots"
EXAMPLES = sorted(ROBOTS.glob("*.yaml"))
PANDA = ROBOTS / "panda-table.yaml"
TOUCH = 1e-3  # [m] the deterministic optimum's smallest clearance is at most this
# 31 grid times: on 21 the hull-row path passes 2.4 cm into an obstacle between grid times
# and certify-and-tighten's re-solve with that margin ends infeasible.
REDUCED = ("task.time_points=31", "uncertainty.order=1")
CHECK_SAMPLES = 40  # random systems of the reduced design's checks (plus the support grid)


def test_the_examples_exist() -> None:
    names = {path.name for path in EXAMPLES}
    assert {"panda-table.yaml", "panda-table-com.yaml", "ur5-shelf.yaml"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_each_example_loads(path: Path) -> None:
    problem = load_problem(path)
    assert problem.name == path.stem
    assert problem.system.kind == "urdf" and problem.system.robot in {"panda", "ur5"}
    assert problem.formulation == "inverse" and problem.controller is None
    assert problem.constraints.mode == "worst-case"
    assert problem.uncertainty is not None
    paths = {p.path for p in problem.uncertainty.parameters}
    assert "payload.mass" in paths
    # torque_limits: urdf, resolved to the URDF's effort limits of the planned joints.
    efforts = problem.system.effort_limits
    assert problem.controls.torque_limits == tuple((-e, e) for e in efforts)
    assert problem.environment.obstacles  # something to stay clear of
    assert problem.task.duration > 0 and 10 <= problem.controls.control_points <= 14


def test_the_panda_examples_differ_by_the_payload_centre_of_mass() -> None:
    mass = load_problem(PANDA)
    com = load_problem(ROBOTS / "panda-table-com.yaml")
    assert com.uncertainty is not None and mass.uncertainty is not None
    assert {p.path for p in com.uncertainty.parameters} == {"payload.mass", "payload.com.2"}
    assert [p.path for p in mass.uncertainty.parameters] == ["payload.mass"]
    (low_high,) = [p.params for p in mass.uncertainty.parameters]
    assert low_high == {"low": 0.5, "high": 2.5}
    assert com.task == mass.task and com.environment == mass.environment
    assert com.system.joints == mass.system.joints and com.system.locked == mass.system.locked


def _smallest_clearance(constraints: dict) -> float:
    return min(constraints["min_obstacle_statistic"], constraints["min_wall_statistic"])


def test_the_panda_deterministic_optimum_touches_the_box_or_the_table(tmp_path: Path) -> None:
    problem = load_problem(PANDA, ("uncertainty=null",))
    output = workflows.solve(None, tmp_path, figures=False, problem=problem)
    record = output.record
    assert record.status == "converged", record.message
    clearance = _smallest_clearance(record.constraints)
    assert -1e-6 <= clearance <= TOUCH
    # The path it found keeps the URDF's joint limits on the grid.
    lower, upper = np.array(problem.system.position_limits).T
    assert np.all(record.q_mean >= lower - 1e-6) and np.all(record.q_mean <= upper + 1e-6)


def test_the_panda_worst_case_design_is_certified(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The planner's own checks (certify-and-tighten, then the final one) on fewer random
    # systems than `motionuq certify` draws by default, to keep the test short.
    monkeypatch.setattr(planner, "TIGHTEN_CHECK_SAMPLES", CHECK_SAMPLES)
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", CHECK_SAMPLES)
    problem = load_problem(PANDA, REDUCED)
    assert problem.constraints.mode == "worst-case"
    output = workflows.solve(None, tmp_path, figures=False, problem=problem)
    record = output.record
    assert record.status == "converged", record.message
    assert record.torque_mean is not None and np.max(record.torque_std) > 0.1
    check = certify(build(problem), record.control_points, CHECK_SAMPLES, seed=11)
    assert check.random_systems == CHECK_SAMPLES and check.support_grid_systems > 0
    assert check.share_violating_beyond_tolerance == 0.0
    assert check.worst_violation <= TOLERANCE
    assert check.share_torque_exceeding == 0.0
