"""A planar arm written as a URDF gives the planar kind's numbers (SPEC "Spatial robots").

The paper's 2-link arm (configs/paper: 1 m / 1 kg uniform rods, a 1 kg point payload at
the tip, gravity 1 m/s^2) as tests/data/urdf/paper_2link.urdf, turned into the vertical
x-z plane (planar x is world x, planar y is world z), and its problem file
tests/data/urdf-problems/paper-2link.yaml (kind: urdf) against the paper's own problem
(kind: planar-serial) without the wall and the obstacle, which have no exact spatial
counterpart (a circle against a link segment is not a sphere against collision spheres):
the same plan propagated through both kinds gives the same torques, states and tip
statistics (the tip mapped to the plane) to 1e-9, and solving gives the same effort to
1e-6 relative, deterministic and uncertain, in both formulations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from motionuq.checks import certify as certify_module
from motionuq.nlp.assemble import build
from motionuq.planning import planner
from motionuq.planning.planner import plan
from motionuq.planning.record import plan_record
from motionuq.planning.starts import initial_plan
from motionuq.spec import Problem, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
URDF_PROBLEM = ROOT / "tests" / "data" / "urdf-problems" / "paper-2link.yaml"
NO_ENVIRONMENT = ("environment.obstacles=[]", "environment.wall=null")
DETERMINISTIC = ("uncertainty=null",)
ATOL = 1e-9  # [rad, rad/s, m, N m] relative to each quantity's own size (at least 1)
EFFORT_RTOL = 1e-6
# The paper's 10 N m bound leaves no uncertain joint-path design (inverse formulation):
# SLSQP ends infeasible (max violation ~0.23 N m) in both kinds, with the same effort
# (9933.9 planar, 9933.6 urdf); 15 N m is feasible, for both kinds alike.
INVERSE_LIMITS = ("controls.torque_limits=[-15, 15]",)


def _pair(*overrides: str) -> tuple[Problem, Problem]:
    """The planar problem (wall and obstacle removed) and the urdf one, same overrides."""
    planar = load_problem(PAPER, (*NO_ENVIRONMENT, *overrides))
    urdf = load_problem(URDF_PROBLEM, overrides)
    return planar, urdf


def _close(planar: np.ndarray, urdf: np.ndarray, what: str) -> None:
    planar, urdf = np.asarray(planar), np.asarray(urdf)
    assert planar.shape == urdf.shape, what
    scale = max(1.0, float(np.max(np.abs(planar))))
    error = float(np.max(np.abs(planar - urdf))) if planar.size else 0.0
    assert error <= ATOL * scale, f"{what}: differs by {error:.3g} (scale {scale:.3g})"


def _plane(tip: np.ndarray) -> np.ndarray:
    """A spatial tip quantity (..., 3) in the planar x-y coordinates: (x, z); y must be 0."""
    tip = np.asarray(tip)
    assert np.max(np.abs(tip[..., 1])) <= ATOL, "the tip leaves the vertical plane"
    return tip[..., [0, 2]]


def test_the_urdf_problem_is_the_paper_problem() -> None:
    planar, urdf = _pair()
    system = urdf.system
    assert system.kind == "urdf" and system.joints == ("joint1", "joint2")
    assert {k: m for k, m in system.link_masses if m} == {"link1": 1.0, "link2": 1.0}
    assert system.payload.mass == planar.system.payload_mass == 1.0
    assert system.gravity == (0.0, 0.0, -planar.system.gravity)
    assert urdf.task == planar.task
    assert urdf.controls == planar.controls  # torque_limits: urdf resolves to the paper's
    assert urdf.objective == planar.objective and urdf.constraints == planar.constraints
    assert urdf.uncertainty is not None and planar.uncertainty is not None
    assert urdf.uncertainty.order == planar.uncertainty.order
    (p_parameter,), (u_parameter,) = planar.uncertainty.parameters, urdf.uncertainty.parameters
    assert (u_parameter.path, p_parameter.path) == ("payload.mass", "payload_mass")
    assert u_parameter.distribution == p_parameter.distribution
    assert u_parameter.params == p_parameter.params
    # The joint limits are wide: none can bind on the task.
    for lower, upper in system.position_limits:
        assert lower <= -2 * np.pi + 1e-9 and upper >= 2 * np.pi - 1e-9
    assert min(system.velocity_limits) >= 100.0


@pytest.mark.parametrize("q", [(np.pi / 6, np.pi / 6), (-0.4, 1.3), (2.0, -2.5)])
def test_the_tip_is_the_planar_tip_in_the_vertical_plane(q: tuple[float, float]) -> None:
    planar, urdf = _pair(*DETERMINISTIC)
    planar_tip = build(planar).model.tip_at(np.array(q))
    urdf_tip = build(urdf).model.tip_at(np.array(q))
    expected = [np.cos(q[0]) + np.cos(q[0] + q[1]), np.sin(q[0]) + np.sin(q[0] + q[1])]
    _close(planar_tip, expected, "planar tip")
    _close(_plane(urdf_tip), expected, "urdf tip")


@pytest.mark.parametrize("formulation", ["forward", "inverse"])
@pytest.mark.parametrize("uncertain", [False, True], ids=["deterministic", "uncertain"])
def test_the_same_plan_gives_the_same_numbers(formulation: str, uncertain: bool) -> None:
    # forward: a torque plan [N m] integrated through the arms; inverse: a joint path
    # [rad] through their inverse dynamics. The default guess, perturbed so that nothing
    # is symmetric or at rest.
    overrides = (f"formulation={formulation}", *(() if uncertain else DETERMINISTIC))
    planar, urdf = (build(problem) for problem in _pair(*overrides))
    guess = initial_plan(planar)
    _close(guess, initial_plan(urdf), "default initial guess")
    rng = np.random.default_rng(7)
    spread = 0.5 if formulation == "forward" else 0.05  # [N m] or [rad]
    control_points = guess + rng.normal(0.0, spread, guess.shape)
    if formulation == "inverse":  # keep the ends the ones the end conditions fix
        control_points[:2], control_points[-2:] = guess[:2], guess[-2:]
    p = plan_record(planar, control_points, "simulated", "planar")
    u = plan_record(urdf, control_points, "simulated", "urdf")
    for name in ("torque", "q_mean", "q_std", "qd_mean", "qd_std"):
        _close(getattr(p, name), getattr(u, name), name)
    if formulation == "inverse" and uncertain:
        assert p.torque_mean is not None and u.torque_mean is not None
        _close(p.torque_mean, u.torque_mean, "torque mean")
        _close(p.torque_std, u.torque_std, "torque std")
        assert np.max(p.torque_std) > 0.1  # the payload really moves the torques
    if formulation == "forward" and uncertain:
        assert np.max(p.q_std) > 0.1  # the payload really moves the states
    _close(p.tip_mean, _plane(u.tip_mean), "tip mean")
    _close(p.tip_std, _plane(u.tip_std), "tip std")
    _close(p.terminal_error_mean, _plane(u.terminal_error_mean), "terminal error mean")
    _close(p.terminal_error_std, _plane(u.terminal_error_std), "terminal error std")
    for term in ("effort", "terminal_variance", "terminal_mean_error"):
        _close(p.objective[term], u.objective[term], term)


@pytest.mark.parametrize(
    "overrides",
    [("formulation=inverse", *INVERSE_LIMITS), ("formulation=forward",)],
    ids=["inverse", "forward"],
)
def test_both_kinds_solve_to_the_same_effort(overrides: tuple[str, ...], monkeypatch) -> None:
    # One plan() per kind: the deterministic warm start (the paper's Table 6.2) is the
    # deterministic design, then the uncertain design (sigma mode, 5th-order gPC). The URDF
    # arm has joint limits, so its converged open-loop plan is certified once for them
    # (`planner.hard_limit_check`) on 2,000 random systems and the support grid: 40 s of
    # replays this comparison of efforts does not need; 10 and 8 instead.
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", 10)
    monkeypatch.setattr(certify_module, "SUPPORT_GRID_TOTAL", 8)
    efforts = {}
    for kind, problem in zip(("planar", "urdf"), _pair(*overrides), strict=True):
        outcome = plan(build(problem))
        assert outcome.deterministic is not None
        for phase, result in (("deterministic", outcome.deterministic),
                              ("uncertain", outcome.result)):  # fmt: skip
            assert result.status == "converged", (kind, phase, result.message)
            assert result.evaluation is not None
            efforts[kind, phase] = result.evaluation.terms["effort"]
    for phase in ("deterministic", "uncertain"):
        planar, urdf = efforts["planar", phase], efforts["urdf", phase]
        assert abs(urdf - planar) <= EFFORT_RTOL * planar, (phase, planar, urdf)
    assert efforts["planar", "uncertain"] > efforts["planar", "deterministic"]
