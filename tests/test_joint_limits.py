"""Joint limits: a URDF's position and velocity limits as constraints of every plan.

The two-joint test robot (tests/data/urdf-problems/test-arm.yaml: limits [-3, 3] and
[-2.5, 2.5] rad, 2.0 and 2.5 rad/s) over 0.8 s instead of 1 s: the default rest-to-rest
path then peaks at 1.875 / 0.8 = 2.34 rad/s on the shoulder, over its 2.0 rad/s limit, so
the velocity rows bind. Eleven grid points and order 1 (n_b = 4, n_cp = 12) keep every
propagation a fraction of a second; the numbers checked are the machinery's, not the
robot's. Every row is checked against an independent computation from the per-sample
states (a least-squares fit by `numpy.linalg.lstsq`, the URDF read as XML, Pinocchio's own
forward kinematics, the joint-path spline differentiated by scipy).
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import pytest
from tests_support import PAPER, ROOT, SMALL

from motionuq.checks.certify import (
    FINE_FACTOR,
    JOINT_TOLERANCE,
    RESOLUTION,
    CertifyChunk,
    _check_chunk,
    certify,
)
from motionuq.checks.montecarlo import sample_parameters
from motionuq.checks.replay import true_trajectories
from motionuq.dual import Dual
from motionuq.models.urdf.model import UrdfModel
from motionuq.nlp.assemble import build, planning_problem
from motionuq.nlp.program import HULL_SLACK
from motionuq.output.report import certify_table
from motionuq.planning.planner import _verdict, plan
from motionuq.planning.record import plan_record
from motionuq.planning.slsqp import _Scaled
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
PANDA = ROOT / "tests" / "data" / "urdf-problems" / "panda.yaml"
FAST = ("task.duration=0.8", "task.time_points=11", "uncertainty.order=1")
INVERSE = ("formulation=inverse",)
DETERMINISTIC = ("uncertainty=null",)


def _built(*overrides: str, model=None):
    problem = load_problem(TEST_ARM, overrides=(*FAST, *overrides))
    return build(problem, model=model)


@dataclass(frozen=True, eq=False)
class Unlimited(UrdfModel):
    """The same robot with its joint limits ignored (for a plan the rows did not shape)."""

    @property
    def joint_limits(self) -> None:
        return None


def _urdf_limits(urdf: str, joints: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    """lower, upper [rad], velocity [rad/s] of the joints, read from the URDF's XML."""
    root = ET.parse(urdf).getroot()
    rows = []
    for name in joints:
        (joint,) = [j for j in root.iter("joint") if j.get("name") == name]
        limit = joint.find("limit")
        rows.append([float(limit.get(key)) for key in ("lower", "upper", "velocity")])
    lower, upper, velocity = np.array(rows).T
    return lower, upper, velocity


def _rows_by_hand(states: np.ndarray, lower, upper, velocity, statistic) -> np.ndarray:
    """The joint-limit rows from per-sample states (n_s, n_t, 2n): the statistic of each
    of q - lower, upper - q, qd + v, v - qd at t > 0, time-major, blocks in that order."""
    n = states.shape[-1] // 2
    q, qd = states[:, 1:, :n], states[:, 1:, n:]
    blocks = [q - lower, upper - q, qd + velocity, velocity - qd]
    return np.concatenate([statistic(block).reshape(-1) for block in blocks])


def _lstsq_coefficients(built, values: np.ndarray) -> np.ndarray:
    """gPC coefficients (n_b, ...) of per-sample values (n_cp, ...) by a weighted
    least-squares solve of their own (numpy's SVD-based lstsq), not the fit's
    pseudo-inverse."""
    gpc = built.gpc
    psi = gpc.basis.evaluate(gpc.nodes)  # (n_cp, n_b)
    weights = gpc.fit.weights if gpc.fit.weights is not None else np.ones(len(psi))
    root = np.sqrt(weights)[:, None]
    flat = values.reshape(len(values), -1)
    coefficients = np.linalg.lstsq(root * psi, root * flat, rcond=None)[0]
    return coefficients.reshape(-1, *values.shape[1:])


# ---------------------------------------------------------------------------- the limits


@pytest.mark.parametrize("path", [TEST_ARM, PANDA], ids=["test-arm", "panda"])
def test_the_limits_are_the_urdfs(path):
    """The model's limits are the planned joints' <limit> elements of the URDF, exactly
    (Pinocchio parses the same decimal text into the same doubles)."""
    problem = load_problem(path)
    limits = build(problem).joint_limits
    lower, upper, velocity = _urdf_limits(problem.system.urdf, problem.system.joints)
    # exact: the same decimal text, each parsed to the nearest double (all three).
    np.testing.assert_array_equal(limits.lower, lower)  # exact, above
    np.testing.assert_array_equal(limits.upper, upper)  # exact, above
    np.testing.assert_array_equal(limits.velocity, velocity)  # exact, above


def test_a_planar_arm_has_no_joint_limits():
    built = build(load_problem(PAPER, overrides=SMALL))
    assert built.model.joint_limits is None and built.joint_limits is None
    problem = planning_problem(built)
    evaluation = problem.evaluate(initial_plan(built))
    assert evaluation.joint_rows is None
    # Every row is geometric: the (n_t - 1) later times of every link-obstacle distance
    # and joint-wall distance.
    outputs = evaluation.outputs
    n_geometric = outputs.obstacles[0, 1:].size + outputs.wall[0, 1:].size
    assert evaluation.inequality.size == n_geometric
    assert evaluation.geometric_rows == slice(0, n_geometric)


def test_joint_origins_are_pinocchios_forward_kinematics():
    """`joint_origins` (the chain's numpy kinematics) against Pinocchio's forward
    kinematics of the reduced model: every joint's origin, then the end-effector frame's
    placement applied to its offset. 1e-12 m: both are double-precision products of
    seven rigid transforms of metre-sized translations (rounding ~1e-15 m)."""
    problem = load_problem(PANDA)
    model = build(problem).model
    limits = model.joint_limits
    q = np.random.default_rng(3).uniform(limits.lower, limits.upper, (4, 7))
    origins = model.joint_origins(q)
    assert origins.shape == (4, 8, 3)
    reduced = model.robot.model
    data = reduced.createData()
    frame = reduced.getFrameId(problem.system.end_effector.frame)
    offset = np.asarray(problem.system.end_effector.offset, dtype=float)
    for pose, found in zip(q, origins, strict=True):
        pin.forwardKinematics(reduced, data, pose)
        pin.updateFramePlacements(reduced, data)
        expected = [data.oMi[j].translation for j in range(1, 8)]
        placement = data.oMf[frame]
        expected.append(placement.translation + placement.rotation @ offset)
        np.testing.assert_allclose(found, np.array(expected), rtol=0, atol=1e-12)
    np.testing.assert_allclose(origins[:, -1], model.tip_at(q), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------- the rows


@pytest.mark.parametrize("mode", ["sigma", "worst-case", "chance"])
def test_rows_are_the_statistics_of_the_sample_states(mode):
    """Open loop (uncertain states): each joint-limit row is mean - k std (sigma; chance
    mode takes the same rows, as the torque rows do) or the surrogate's minimum over the
    worst-case points, of the per-sample bound residual, from coefficients fitted here
    by lstsq. rtol 1e-9: the pseudo-inverse and lstsq agree to the collocation matrix's
    condition number (O(1) here) times machine precision, on residuals of order 1."""
    built = _built(f"constraints.mode={mode}", "constraints.sigma_factor=2")
    problem = planning_problem(built)
    evaluation = problem.evaluate(initial_plan(built))
    states = evaluation.outputs.states  # (n_cp, n_t, 4)
    lower, upper, velocity = _urdf_limits(built.problem.system.urdf, built.problem.system.joints)

    if mode == "worst-case":
        psi = built.gpc.basis.evaluate(problem.settings.worst_case_points)

        def statistic(block):
            return np.min(np.tensordot(psi, _lstsq_coefficients(built, block), axes=(1, 0)), 0)
    else:

        def statistic(block):
            c = _lstsq_coefficients(built, block)
            return c[0] - 2.0 * np.sqrt(np.sum(c[1:] ** 2, axis=0))

    expected = _rows_by_hand(states, lower, upper, velocity, statistic)
    rows = evaluation.inequality[evaluation.joint_rows]
    assert rows.shape == (4 * 2 * 10,)  # 4 blocks x 2 joints x 10 times after t = 0
    np.testing.assert_allclose(rows, expected, rtol=1e-9, atol=1e-12)
    # The default path is too fast for the shoulder's 2 rad/s: some rows are violated.
    assert np.min(rows) < -0.1
    # Placed after every geometric row (and there is no torque row in open loop).
    assert evaluation.joint_rows == slice(evaluation.geometric_rows.stop, rows.size
                                          + evaluation.geometric_rows.stop)  # fmt: skip


@pytest.mark.parametrize("mode", ["sigma", "worst-case"])
def test_row_gradients_match_central_differences(mode):
    """The rows' Jacobian (adjoint form) against central differences along every
    decision direction. Step 1e-4 N m on torques of ~10 N m: truncation ~h^2 |f'''|
    (measured: 1.5e-7 of the largest entry at h = 1e-3, 1.5e-9 at 1e-4, falling as h^2)
    and rounding ~1e-16 |f| / h stay below 2e-8 of it (a minimiser switch in worst-case
    mode would show as an O(1) mismatch, not as noise)."""
    built = _built(f"constraints.mode={mode}")
    problem = planning_problem(built)
    cp = initial_plan(built)
    evaluation = problem.evaluate(cp, with_gradient=True)
    rows = evaluation.joint_rows
    jacobian = evaluation.inequality_jacobian[rows]
    h = 1e-4
    numeric = np.empty_like(jacobian)
    for d in range(problem.n_x):
        step = np.zeros(problem.n_x)
        step[d] = h
        plus = problem.evaluate(cp + step.reshape(cp.shape)).inequality[rows]
        minus = problem.evaluate(cp - step.reshape(cp.shape)).inequality[rows]
        numeric[:, d] = (plus - minus) / (2 * h)
    scale = np.max(np.abs(jacobian))
    assert scale > 0
    np.testing.assert_allclose(jacobian, numeric, rtol=0, atol=2e-8 * scale)


def test_rows_of_a_planned_path_are_its_convex_hull():
    """Inverse formulation: the states are the path, the same for every sample, so the
    rows are the bound residuals of its convex hull: of the control points P_1 ... P_{n-2}
    (scipy's spline's coefficients) and of the rate's V_1 ... V_{n-3} (the coefficients of
    scipy's derivative spline, padded by scipy to the parent's length), and they bound the
    path at every instant (scipy's evaluation at 10,000 times). 1e-12: each V_i is a
    difference of control points of ~3 rad times p / (knot spacing) = 3 / 0.16 /s, a few
    operations in either code (4u x 8 x 60 = 4e-13)."""
    built = _built(*INVERSE, "constraints.sigma_factor=3")
    problem = planning_problem(built)
    cp = initial_plan(built)
    evaluation = problem.evaluate(cp)
    spline = built.spline.spline(cp)
    rate = spline.derivative()
    points, rates = spline.c, rate.c[: len(rate.t) - rate.k - 1]
    lower, upper, velocity = _urdf_limits(built.problem.system.urdf, built.problem.system.joints)
    inner, inner_rates = points[1:-1], rates[1:-1]
    # HULL_SLACK inside the limits for the points the plan moves: every rate point, and
    # every position point but P_1 and P_{n-2} (q0, qd0, qf, qdf fix them).
    moved = np.ones_like(inner)
    moved[[0, -1]] = 0.0
    expected = np.concatenate([(inner - lower - HULL_SLACK * moved).ravel(),
                               (upper - inner - HULL_SLACK * moved).ravel(),
                               (inner_rates + velocity - HULL_SLACK).ravel(),
                               (velocity - inner_rates - HULL_SLACK).ravel()])  # fmt: skip
    rows = evaluation.inequality[evaluation.joint_rows]
    np.testing.assert_allclose(rows, expected, rtol=0, atol=1e-12)
    # The quintic rest-to-rest path (fitted onto the spline) peaks near 1.875 rad / 0.8 s
    # = 2.34 rad/s on the shoulder, past its 2 rad/s limit: its rate's hull further.
    blocks = np.split(rows, np.cumsum([inner.size, inner.size, inner_rates.size]))
    assert np.min(blocks[3]) < -0.3
    # The hull property: every instant's residual is at least the smallest residual of the
    # joint's control points, the rows' and the end ones (q0, qf, qd0, qdf, checked at
    # load), the path a convex combination of them.
    times = np.linspace(0.0, built.duration, 10_000)
    q, qd = spline(times), rate(times)
    for found, hull in ((q - lower, points - lower), (upper - q, upper - points),
                        (qd + velocity, rates + velocity), (velocity - qd, velocity - rates)):
        assert np.all(found.min(axis=0) >= hull.min(axis=0) - 1e-12)


def test_row_order_scale_and_record():
    """Rows in order geometric, torque, joint, terminal std; SLSQP scales the joint rows
    by 1 rad and by the joint's velocity limit; the record's constraint summary reads
    each block where it is."""
    built = _built(*INVERSE)
    problem = planning_problem(built, max_terminal_std=1.0)
    cp = initial_plan(built)
    evaluation = problem.evaluate(cp)
    outputs = evaluation.outputs
    n_geometric = outputs.obstacles[0, 1:].size + outputs.wall[0, 1:].size
    torque, joint = evaluation.torque_rows, evaluation.joint_rows
    assert evaluation.geometric_rows == slice(0, n_geometric)
    assert torque.start == n_geometric and joint.start == torque.stop
    assert joint.stop == evaluation.inequality.size - 1  # the terminal std row is last
    # The hull rows: P_1 ... P_6 (8 control points) and V_1 ... V_5 (7), 2 joints, 2 sides.
    assert joint.stop - joint.start == 2 * 2 * 6 + 2 * 2 * 5

    scaled = _Scaled(problem, np.ones(problem.n_x), 0.05, cp.shape)
    scale = scaled.row_scale(evaluation)
    # exact: the length scale given, copied into the rows.
    np.testing.assert_array_equal(scale[:n_geometric], 0.05)  # exact, above
    # identity: the problem's own torque row scale, copied into the rows.
    np.testing.assert_array_equal(scale[torque], problem.torque_row_scale())  # identity, above
    positions = np.ones(2 * 2 * 6)  # lower and upper rows, 2 joints, 6 points: 1 rad
    rates = np.tile([2.0, 2.5], 2 * 5)  # each joint's velocity limit [rad/s]
    # exact: ones and the URDF's limits 2.0 and 2.5 (dyadic), copied.
    np.testing.assert_array_equal(scale[joint], np.concatenate([positions, rates]))  # exact, above
    assert scale[-1] == 0.05  # the terminal std row [m]

    record = plan_record(built, cp, "converged", "", problem=problem)
    inequality = evaluation.inequality
    # Equal (identity): the record evaluates the same problem at the same control points
    # (the extra objective terms it asks for leave the rows alone), and a minimum and a
    # negation are exact.
    assert record.constraints["joint_violation"] == -np.min(inequality[joint])
    assert record.constraints["torque_violation"] == -np.min(inequality[torque])
    assert record.constraints["geometric_violation"] == -np.min(inequality[:n_geometric])
    assert record.constraints["max_violation"] >= record.constraints["joint_violation"]


# ---------------------------------------------------------------------------- solve


def test_a_solve_keeps_the_velocity_limit():
    """Deterministic inverse plans of the 0.8 s task: without the limits the least-effort
    path runs the shoulder past 2 rad/s; with them it stays within at every instant (10,000
    of them), on the limit. SLSQP's feasibility is 1e-6 of the row's scale (2 rad/s)."""
    free = plan(_built(*INVERSE, *DETERMINISTIC, model=_unlimited())).result
    limited = plan(_built(*INVERSE, *DETERMINISTIC)).result
    assert free.status == limited.status == "converged"
    assert free.evaluation.joint_rows is None

    def peak(result):
        spline = _built(*INVERSE, *DETERMINISTIC).spline.spline(result.control_points)
        times = np.linspace(0.0, 0.8, 10_000)
        return np.max(np.abs(spline.derivative()(times)), axis=0)

    assert peak(free)[0] > 2.05
    assert peak(limited)[0] <= 2.0 + 2e-6
    assert peak(limited)[0] >= 2.0 - 1e-3  # active: the limit shaped the plan
    assert limited.evaluation.terms["effort"] > free.evaluation.terms["effort"]


def _unlimited() -> Unlimited:
    model = _built(*INVERSE, *DETERMINISTIC).model
    return Unlimited(model.family)


# ---------------------------------------------------------------------------- certify


def _excess_by_hand(states: np.ndarray, built) -> np.ndarray:
    """Per-system largest excess over the limits from the spec's record of them."""
    system = built.problem.system
    lower, upper = np.array(system.position_limits).T
    velocity = np.array(system.velocity_limits)
    n = len(velocity)
    q, qd = states[..., :n], states[..., n:]
    excess = np.stack([lower - q, q - upper, np.abs(qd) - velocity])
    return np.max(excess, axis=(0, 2, 3))


def test_certify_checks_every_system_on_the_fine_grid():
    """Open loop, a handful of random systems: the joint-limit excess certify's chunk
    finds per system is the one computed here from the same systems' true motion on the
    fine grid (the spec's copy of the limits), exactly."""
    built = _built()
    cp = initial_plan(built)
    theta = sample_parameters(built, 6, np.random.default_rng(5))
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    worst, _, _, joints = _check_chunk(CertifyChunk(built, cp, theta, fine))
    states = true_trajectories(built, cp, theta, fine).states
    # identity: the same true_trajectories call on the same systems; each excess is one
    # correctly rounded subtraction of the same operands (lower - q, q - upper, |qd| - v)
    # and maxima, exact in any order.
    np.testing.assert_array_equal(joints, _excess_by_hand(states, built))  # identity, above
    assert np.all(joints > 0.1)  # every system runs the shoulder well past 2 rad/s
    assert np.all(worst < joints)  # and that, not a collision, is the worst it does


def test_certify_counts_a_path_past_its_limits():
    """Inverse formulation: every system follows the path, so a path past the velocity
    limit breaks it for all of them, by the path's own excess on the fine grid."""
    built = _built(*INVERSE)
    cp = initial_plan(built)
    result = certify(built, cp, n_samples=10, seed=1)
    fine = np.linspace(0.0, built.duration, FINE_FACTOR * (len(built.grid) - 1) + 1)
    spline = built.spline.spline(cp)
    states = np.concatenate([spline(fine), spline.derivative()(fine)], axis=-1)[None]
    excess = float(_excess_by_hand(states, built)[0])
    assert excess > 0.3
    # Two evaluations of the path's rate (certify's replay, scipy's derivative spline):
    # rounding of differences of control points of ~2 rad over knot spacings of ~0.1 s,
    # ~20 operations on terms of ~60 rad/s: rel 1e-12 of the 0.3 rad/s excess bounds it.
    assert result.joint_limit_violation == pytest.approx(excess, rel=1e-12)
    assert result.share_joint_limit_exceeding == 1.0
    assert result.share_violating == result.share_violating_beyond_tolerance == 1.0
    # exact: the worst violation is a maximum over the excesses, this one included.
    assert result.worst_violation >= result.joint_limit_violation
    section = result.as_section()
    assert section["joint_limit_violation"] == result.joint_limit_violation  # identity: a copy
    rows = dict(line.split("  ", 1) for line in certify_table(section).splitlines())
    # Printed to 6 significant digits: within half a unit of the 6th, rel 5e-6.
    assert float(rows["joint limit excess [rad or rad/s]"]) == pytest.approx(excess, rel=5e-6)
    assert float(rows["share beyond a hard (joint) limit"]) == 1.0
    assert "worst violation [m; rad or rad/s]" in rows


def test_the_verdict_holds_a_joint_limit_hard():
    """Worst-case mode, a joint limit is hard (SPEC): within certify's RESOLUTION
    certified; beyond it not certified and broken (however little: 4e-5 rad is below half
    the geometric-style tolerance, and still broken: a plan the final check finds so is
    `not-certified`, never `converged`); the next joint margin adds the excess and half the
    tolerance, and no geometric margin (a metre cannot move an angle). Chance mode: the
    same, whatever the share's interval says (a hard limit is not a chance constraint)."""
    built = _built(*INVERSE, "constraints.mode=worst-case")
    base = certify(built, initial_plan(built), n_samples=4, seed=2)
    clear = dataclasses.replace(base, geometric_violation=-1.0, torque_violation=-1.0)
    for excess, certified, broken in ((0.5e-9, True, False), (0.4e-4, False, True),
                                      (0.7e-4, False, True), (3e-4, False, True)):  # fmt: skip
        verdict = _verdict(built, dataclasses.replace(clear, joint_limit_violation=excess))
        assert (verdict.certified, verdict.broken) == (certified, broken), excess
        assert verdict.increment == 0.0 and verdict.torque_increment == 0.0
        expected = excess + JOINT_TOLERANCE / 2 if not certified else 0.0
        # rounding: one addition and a halving of positive terms, 1 ulp: the floor 1e-13.
        assert verdict.joint_increment == pytest.approx(expected, rel=1e-13)
        if not certified:
            assert "joint limit" in verdict.reason
    no_limits = dataclasses.replace(clear, joint_limit_violation=-math.inf)
    assert _verdict(built, no_limits).certified
    chance = _built(*INVERSE, "constraints.mode=chance", "constraints.probability=0.9")
    # 0 of 10,000 random systems breaking: the interval's upper end, 3.7e-4, is far below
    # 1 - p = 0.1, so only the hard limit can refuse the plan.
    quiet = dataclasses.replace(clear, random_systems=10_000, share_violating_random=0.0)
    for excess, certified in ((0.5e-9, True), (0.4e-4, False)):
        verdict = _verdict(chance, dataclasses.replace(quiet, joint_limit_violation=excess))
        assert (verdict.certified, verdict.broken) == (certified, not certified), excess
        assert (verdict.joint_increment > 0.0) == (not certified)


def test_worst_case_needs_no_joint_margin_on_the_hull():
    """Worst case on the 11-point grid, inverse formulation: the hull rows keep the
    shoulder's 2 rad/s at every instant (grid rows passed it between grid times and
    needed a certify-and-tighten joint margin of the excess), so the first plan is
    certified without a joint margin and no system leaves a joint limit on certify's fine
    grid beyond its resolution."""
    outcome = plan(_built(*INVERSE, "constraints.mode=worst-case"))
    assert outcome.result.status == "converged", outcome.result.message
    (first,) = outcome.tightening
    assert first.joint_margin == 0.0 == outcome.joint_margin
    assert outcome.certification.joint_limit_violation <= RESOLUTION
    assert outcome.certification.share_joint_limit_exceeding == 0.0


def test_a_dual_without_tangents_gives_value_rows():
    """The value-only rows (no gradient asked) equal the rows with tangents."""
    built = _built()
    problem = planning_problem(built)
    states = problem.evaluate(initial_plan(built), with_gradient=True).outputs.states_dual
    with_tangent = problem._joint_rows(states)
    alone = problem._joint_rows(Dual(states.value))
    assert alone.tangent is None
    # identity: both go through the same statistic_with_tangent on the same values (a
    # placeholder tangent without one); the value does not depend on the tangents.
    np.testing.assert_array_equal(alone.value, with_tangent.value)  # identity, above
