"""The power term's expectation E|tau qd| (eq. 18): built lazily, and capped in size.

Before the cap every uncertain problem built a tensor Gauss rule of (order + 4)^n_p
points and the basis on it (1.9 GB at n_p = 7, docs/scaling.md finding 1), power term or
not. Now the rule is built on first use, and beyond MAX_POWER_POINTS it is a scrambled
Sobol set. These tests hold both halves: nothing is built for a problem that never asks
for the power term, and the capped rule's value is an accurate expectation.
"""

from __future__ import annotations

import numpy as np
import pytest
from tests_support import PAPER, rounding_tolerance

from motionuq.dual import Dual
from motionuq.nlp import assemble, program
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem_text
from motionuq.uq.collocation import sobol_standard_points

PARAMETERS = (
    "    payload_mass: {distribution: uniform, low: 0.5, high: 1.5}\n",
    "    links.1.length: {distribution: normal, mean: 1.0, std: 0.02}\n",
    "    q0.0: {distribution: uniform, low: 0.50, high: 0.55}\n",
    "    links.0.mass: {distribution: uniform, low: 0.8, high: 1.2}\n",
    "    links.1.mass: {distribution: uniform, low: 0.8, high: 1.2}\n",
    "    gravity: {distribution: uniform, low: 0.9, high: 1.1}\n",
    "    links.0.length: {distribution: uniform, low: 0.98, high: 1.02}\n",
)


def _problem_text(n_p: int, order: int) -> str:
    """The paper problem (small grid) with the first n_p PARAMETERS at `order`."""
    text = PAPER.read_text()
    old = "  order: 5\n  collocation: {factor: 3}\n  parameters:\n" + PARAMETERS[0]
    assert old in text, "configs/paper/uncertain-effort.yaml changed its layout"
    new = f"  order: {order}\n  collocation: {{factor: 3}}\n  parameters:\n" + "".join(
        PARAMETERS[:n_p]
    )
    text = text.replace(old, new)
    return text.replace("time_points: 101", "time_points: 41").replace(
        "control_points: 12", "control_points: 8"
    )


def test_power_rule_is_not_built_for_a_problem_without_the_power_term() -> None:
    # n_p = 7 at order 3: the old tensor rule had 7^7 = 823,543 points (790 MB of basis).
    built = assemble.build(load_problem_text(_problem_text(7, 3), "<n_p=7>"))
    planning = assemble.planning_problem(built)
    assert "power" not in planning.weights
    planning.evaluate(initial_plan(built))
    assert "_power_rule" not in vars(planning)  # cached_property: set on first use only


def test_capped_power_rule_is_an_accurate_expectation(monkeypatch: pytest.MonkeyPatch) -> None:
    """n_p = 5 at order 2: the tensor rule would have 6^5 = 7,776 > 4,096 points, so the
    capped rule is one scrambled Sobol set of 4,096 points. Its error is judged against
    the spread of independent scrambles (randomised QMC: each scramble is an unbiased
    estimate, so their spread is the capped rule's own error scale), not a guessed band."""
    built = assemble.build(load_problem_text(_problem_text(5, 2), "<n_p=5>"))
    planning = assemble.planning_problem(built, weights={"effort": 1.0, "power": 1.0})
    basis = built.gpc.basis
    assert (basis.order + 4) ** basis.n_p > program.MAX_POWER_POINTS
    plan = initial_plan(built)
    states = planning.formulation.outputs(plan).states

    def power_with(points: np.ndarray | None) -> float:
        vars(planning).pop("_power_rule", None)
        planning._power_points = points
        return planning._power(plan, Dual(states))[0]

    capped = power_with(None)
    _, weights = planning._power_rule
    assert len(weights) == program.MAX_POWER_POINTS
    scrambles = np.array(
        [
            power_with(
                sobol_standard_points(basis, program.MAX_POWER_POINTS, np.random.default_rng(seed))
            )
            for seed in range(1, 17)
        ]
    )
    reference, spread = scrambles.mean(), scrambles.std(ddof=1)
    # The capped rule is one more such estimate: within 4 spreads of the 16-scramble mean
    # (whose own error, spread / 4, is included).
    assert abs(capped - reference) <= 4.0 * spread * np.sqrt(1.0 + 1.0 / len(scrambles))
    # And the spread is small: one 4,096-point set gives E|tau qd| to better than 1e-3
    # relative: a claim about the capped rule (docs/method.md states the spread it has,
    # 2e-5), not a tolerance on rounding; the statistical check above is the derived one.
    assert spread / reference < 1e-3
    # The uncapped tensor Gauss rule (what was built before) agrees to the same level.
    monkeypatch.setattr(program, "MAX_POWER_POINTS", 10**5)
    tensor = power_with(None)
    assert len(planning._power_rule[1]) == 6**5
    assert abs(tensor - reference) / reference < 1e-3


def test_small_problems_keep_the_tensor_gauss_rule() -> None:
    """Under the cap the rule is unchanged: (order + 4)^n_p Gauss points and weights."""
    built = assemble.build(load_problem_text(_problem_text(2, 3), "<n_p=2>"))
    planning = assemble.planning_problem(built)
    psi, weights = planning._power_rule
    assert psi.shape == (7**2, built.gpc.basis.n_b)
    # rounding: tensor_gauss normalises the 49 products of 1-D weights by their sum (a sum
    # and a quotient each, on weights <= 1) and the test sums them again -> 3 operations
    # per weight.
    np.testing.assert_allclose(
        weights.sum(), 1.0, rtol=0, atol=rounding_tolerance(1.0, 3 * len(weights))
    )
    assert len(np.unique(weights)) > 1  # Gauss weights, not the equal weights of a Sobol set
