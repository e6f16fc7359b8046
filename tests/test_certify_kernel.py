"""certify's compiled geometry check of planar arms (`motionuq.models.planar.check_kernel`,
`PlanarSystems.worst_clearance`) against the numpy composition it replaces: the points
placed by `kinematics.joint_positions`, the clearances of `Environment.clearances`, the
largest violation over every time and constraint, the tip at the last time.

The kernel repeats the numpy arithmetic operation by operation in the same order (no
fused multiply-add, no fast-math; cos, sin and sqrt the same libm results), so the check
is exact: every number the same bits (`# exact:` below). Cases: random states of a
three-link arm (angles over several turns, strided as certify hands them) in a nominal
environment with a wall and two circles, in a sampled one (moved wall, per-system
circles, several systems sharing a robot row), and with nothing to check (-inf); then
certify itself, by the compiled check and by the numpy path, on the uncertain-obstacle
chance example (distinct robots handed to their systems), every field of the result.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motionuq.checks import certify as certify_module
from motionuq.checks.certify import certify
from motionuq.checks.montecarlo import sample_parameters
from motionuq.dual import Dual
from motionuq.models.planar.environment import Environment
from motionuq.models.world import take_rows
from motionuq.nlp import assemble
from motionuq.planning.starts import default_initial_guess
from motionuq.spec import load_problem

pytest.importorskip("numba")


def _numpy_check(systems, states, env: Environment, robot: np.ndarray):
    """worst violation (m,) and last tip (m, 2) the numpy way (certify's `_check_chunk`)."""
    n = systems.n_joints
    q = np.ascontiguousarray(states[..., :n])
    points = take_rows(systems.points(q), robot)
    tip = take_rows(systems.tip(q), robot)[:, -1, :]
    clearances = env.clearances(Dual(points))
    m = len(robot)
    violations = []
    if env.has_wall:
        violations.append(-clearances.wall.value.reshape(m, -1))
    if env.n_obstacles:
        violations.append(-clearances.obstacles.value.reshape(m, -1))
    if not violations:
        return np.full(m, -np.inf), tip
    return np.max(np.concatenate(violations, axis=1), axis=1), tip


@pytest.fixture(scope="module")
def arms():
    """Twelve three-link arms (the example's uncertain link length drawn: each its own
    lengths) and random strided states (12, 41, 6) of them."""
    built = assemble.build(load_problem("configs/examples/three-link.yaml"))
    rng = np.random.default_rng(3)
    systems = built.model.systems(sample_parameters(built, 12, rng))
    assert np.ptp(systems.params.lengths[:, 1]) > 0.0  # per-system lengths
    layout = rng.uniform(-4 * np.pi, 4 * np.pi, size=(41, systems.n_samples, 6))
    return systems, np.moveaxis(layout, 1, 0)  # (n_r, n_t, 2n), not contiguous


def _assert_same(found, expected) -> None:
    for mine, theirs in zip(found, expected, strict=True):
        # exact: the same operations in the same order (module docstring)
        assert mine.tobytes() == np.ascontiguousarray(theirs).tobytes()


def test_nominal_environment_gives_the_numpy_bits(arms) -> None:
    systems, states = arms
    env = Environment(np.array([0.2, 0.0]), np.array([0.6, 0.8]),
                      np.array([[0.75, 0.95], [-1.0, 0.3]]), np.array([0.23, 0.5]))
    robot = np.arange(systems.n_samples)
    found = systems.worst_clearance(states, env, robot)
    expected = _numpy_check(systems, states, env, robot)
    _assert_same(found, expected)
    assert np.all(np.isfinite(found[0])) and np.ptp(found[0]) > 0.1  # not a constant


def test_sampled_environment_and_shared_robots_give_the_numpy_bits(arms) -> None:
    systems, states = arms
    rng = np.random.default_rng(4)
    robot = rng.integers(0, systems.n_samples, size=30)
    nominal = Environment(np.array([0.0, 0.0]), np.array([1.0, 0.0]),
                          np.array([[0.75, 0.95], [0.5, -0.5]]), np.array([0.23, 0.4]))
    env = Environment(nominal.wall_point, nominal.wall_normal,
                      nominal.centers + rng.normal(0.0, 0.3, size=(30, 2, 2)),
                      nominal.radii * rng.uniform(0.5, 1.5, size=(30, 2)),
                      rng.normal(0.0, 0.2, size=30))
    expected = _numpy_check(systems, states, env, robot)
    _assert_same(systems.worst_clearance(states, env, robot), expected)


def test_nothing_to_check_is_minus_infinity(arms) -> None:
    systems, states = arms
    env = Environment(None, None, np.zeros((0, 2)), np.zeros(0))
    robot = np.arange(systems.n_samples)
    worst, tip = systems.worst_clearance(states, env, robot)
    assert np.all(worst == -np.inf)  # exact: no constraint, nothing raised it
    _assert_same((tip,), (_numpy_check(systems, states, env, robot)[1],))


def test_certify_by_the_compiled_check_is_certify_by_numpy(monkeypatch) -> None:
    built = assemble.build(load_problem("configs/examples/paper-obstacle-chance.yaml"))
    plan = default_initial_guess(built)
    compiled = certify(built, plan, 40, seed=5)
    monkeypatch.setattr(certify_module, "_compiled_check", lambda *args: None)
    numpy_path = certify(built, plan, 40, seed=5)
    assert compiled.share_geometric_violating > 0.0  # the guess collides: a real check
    for field in dataclasses.fields(compiled):
        mine, theirs = getattr(compiled, field.name), getattr(numpy_path, field.name)
        if isinstance(mine, dict):
            mine, theirs = list(mine.items()), list(theirs.items())
        # exact: the same systems, the same bits per system (tests above)
        assert np.asarray(mine).tobytes() == np.asarray(theirs).tobytes(), field.name
