"""`constraints.mode: chance`: the probability a user asks for is the probability certified.

The small paper problem at p = 0.95 (tests_support.SMALL): the solve certifies its plan on
the true dynamics (95 % Clopper-Pearson upper bound of the violating share <= 1 - p), and
an independent certification — another seed, 4,000 fresh random systems — finds a share
below 1 - p. The design is more conservative than the sigma design of the same problem.
The chance row's gradient is held to finite differences.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from tests_support import PAPER, SMALL

from motionuq.checks.certify import certify
from motionuq.nlp.assemble import build, planning_problem
from motionuq.planning.order import solve_record
from motionuq.spec import load_problem

P = 0.95


def _problem(*extra: str):
    return load_problem(PAPER, overrides=(*SMALL, *extra))


def test_a_chance_design_keeps_its_probability_on_the_true_dynamics() -> None:
    problem = _problem("constraints.mode=chance", f"constraints.probability={P}")
    record = solve_record(problem)
    assert record.status == "converged", record.message
    sigma = solve_record(_problem())
    assert record.objective["effort"] > sigma.objective["effort"]
    check = certify(build(problem), record.control_points, 4000, seed=12345)
    assert check.share_violating_random <= 1 - P, check.share_violating_random
    assert check.probability == P and check.share_violating_random_low <= 1 - P


def test_the_chance_row_gradient_matches_finite_differences() -> None:
    problem = _problem()
    problem = dataclasses.replace(
        problem, constraints=dataclasses.replace(problem.constraints, mode="chance")
    )
    nlp = planning_problem(build(problem))
    x = solve_record(_problem()).control_points
    evaluation = nlp.evaluate(x, with_gradient=True)
    assert evaluation.inequality.shape == (1,)
    gradient = evaluation.inequality_jacobian[0]
    h = 1e-6
    fd = np.empty_like(gradient)
    for d in range(len(gradient)):
        step = np.zeros(x.size)
        step[d] = h
        up = nlp.evaluate(x + step.reshape(x.shape)).inequality[0]
        down = nlp.evaluate(x - step.reshape(x.shape)).inequality[0]
        fd[d] = (up - down) / (2 * h)
    # Central differences of a piecewise-smooth function (the tail's membership is fixed
    # near x): measured 7.6e-10 against a gradient of size 1.8e-2; held at 2.5e-9.
    np.testing.assert_allclose(gradient, fd, rtol=0, atol=2.5e-9)
