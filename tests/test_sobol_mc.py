"""Sobol indices from the gPC coefficients against a Saltelli Monte Carlo of the true model."""

from __future__ import annotations

import numpy as np
from tests_support import PAPER

from motionuq.checks.montecarlo import true_trajectories
from motionuq.nlp.assemble import build, joint_distribution
from motionuq.planning.record import plan_record
from motionuq.spec import load_problem_text

N_SALTELLI = 4000
N_BOOTSTRAP = 200


def two_parameter_problem():
    text = PAPER.read_text().replace(
        "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}",
        "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}\n"
        "    links.1.length: {distribution: normal, mean: 1.0, std: 0.02}",
    )
    assert "links.1.length" in text
    return load_problem_text(text, source="two-parameter paper problem")


def saltelli(built, plan, rng):
    """First-order and total indices of the terminal tip x and y by Saltelli (2010)'s
    estimators on the true dynamics, with bootstrap standard errors."""
    joint = joint_distribution(built.problem)
    a = joint.sample_standard(rng, N_SALTELLI)
    b = joint.sample_standard(rng, N_SALTELLI)
    blocks = [a, b] + [np.where(np.arange(2) == i, b, a) for i in range(2)]  # A, B, AB_0, AB_1
    theta = joint.to_physical(np.concatenate(blocks))
    motion = true_trajectories(built, plan, theta, built.grid[[0, -1]])
    tip = motion.tip[:, -1, :].reshape(4, N_SALTELLI, 2)  # (block, sample, xy)
    f_a, f_b, f_ab = tip[0], tip[1], tip[2:]

    def estimate(rows):
        fa, fb, fab = f_a[rows], f_b[rows], f_ab[:, rows]
        variance = np.var(np.concatenate([fa, fb]), axis=0)
        first = np.mean(fb * (fab - fa), axis=1) / variance
        total = 0.5 * np.mean((fa - fab) ** 2, axis=1) / variance
        return first, total  # (n_p, 2) each

    first, total = estimate(np.arange(N_SALTELLI))
    boot = [estimate(rng.integers(0, N_SALTELLI, N_SALTELLI)) for _ in range(N_BOOTSTRAP)]
    first_se = np.std([f for f, _ in boot], axis=0)
    total_se = np.std([t for _, t in boot], axis=0)
    return first, total, first_se, total_se


def test_gpc_sobol_indices_match_saltelli_monte_carlo():
    problem = two_parameter_problem()
    built = build(problem)
    # A constant torque lifting the arm: both the payload and the link length then matter.
    plan = np.tile([4.0, 1.5], (built.spline.n_ctrl, 1))
    record = plan_record(built, plan, "simulated", "Sobol check")
    sobol = record.sections["sobol"]
    assert list(sobol["outputs"][:2]) == ["terminal_error_x", "terminal_error_y"]
    gpc_first = np.asarray(sobol["first"])[:2].T  # (n_p, 2)
    gpc_total = np.asarray(sobol["total"])[:2].T
    first, total, first_se, total_se = saltelli(built, plan, np.random.default_rng(7))
    # Both inputs matter here (otherwise the check would be trivial).
    assert np.all(gpc_total > 0.02)
    # The gPC indices (order 5, error far below the MC noise) must lie within 4 bootstrap
    # standard errors of the Saltelli estimate (4 SE: a 6e-5 chance per comparison of a
    # false alarm for a normal estimator; 8 comparisons).
    np.testing.assert_array_less(np.abs(gpc_first - first), 4 * first_se + 1e-12)
    np.testing.assert_array_less(np.abs(gpc_total - total), 4 * total_se + 1e-12)
