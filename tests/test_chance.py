"""`constraints.mode: chance`: the probability a user asks for is the probability certified.

The small paper problem at p = 0.95 (tests_support.SMALL): the solve certifies its plan on
the true dynamics (95 % Clopper-Pearson upper bound of the violating share <= 1 - p), and
an independent certification — another seed, 4,000 fresh random systems — finds a share
below 1 - p. The design is more conservative than the sigma design of the same problem.
The chance row's gradient is held to finite differences.

The interval and the verdict are held to a Clopper-Pearson bound computed here from its
definition (the binomial tail inverted by root finding, not the beta quantiles of
`motionuq.checks.binomial`): certify's interval ends and `probability_holds`; the
certify-and-tighten rounds of chance mode (`planning.planner._tighten`) with certify and
SLSQP replaced by stand-ins whose violating counts are chosen here — margins are added
until the upper end is at most 1 - p, a plan whose upper end stays above it (even with
a share below 1 - p) is `not-certified`, and the final check draws 100 / (1 - p) systems.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from integration_bounds import stepping_rounding
from scipy.optimize import brentq
from scipy.stats import binom
from tests_support import PAPER, SMALL, rounding_tolerance

from motionuq.checks.certify import TOLERANCE, certify
from motionuq.nlp.assemble import build, planning_problem
from motionuq.planning import planner
from motionuq.planning.order import solve_record
from motionuq.planning.slsqp import SolveResult
from motionuq.planning.starts import initial_plan
from motionuq.spec import load_problem

P = 0.95
# The two-sided 95 % interval: each tail 2.5 %.
TAIL = 0.025
# Root finding to xtol 1e-15 on binom.cdf (accurate to ~1e-14 relative, of slope
# n * pmf >= 1 near the root for these counts): the bound is off by < 1e-13; the beta
# quantiles of the code under test are accurate to a few ulps. 1e-10 relative holds both.
BOUND_RTOL = 1e-10


def _problem(*extra: str):
    return load_problem(PAPER, overrides=(*SMALL, *extra))


def upper_bound(k: int, n: int) -> float:
    """The 95 % Clopper-Pearson upper end for k of n, from its definition: the share u with
    P(X <= k | n, u) = 2.5 % (1 when k = n)."""
    if k == n:
        return 1.0
    return brentq(lambda u: binom.cdf(k, n, u) - TAIL, k / n, 1.0, xtol=1e-15)


def lower_bound(k: int, n: int) -> float:
    """The 95 % Clopper-Pearson lower end: the share u with P(X >= k | n, u) = 2.5 % (0 when
    k = 0)."""
    if k == 0:
        return 0.0
    return brentq(lambda u: binom.sf(k - 1, n, u) - TAIL, 0.0, k / n, xtol=1e-15)


def _assert_interval(check, probability: float) -> int:
    """certify's interval and probability verdict against the bound computed here; returns
    the violating count."""
    n = check.random_systems
    k = round(check.share_violating_random * n)
    # A count of systems, recovered from its share (k / n is off by an ulp at most).
    assert abs(check.share_violating_random * n - k) < 1e-9
    upper, lower = upper_bound(k, n), lower_bound(k, n)
    np.testing.assert_allclose(check.share_violating_random_high, upper, rtol=BOUND_RTOL)
    np.testing.assert_allclose(check.share_violating_random_low, lower, rtol=BOUND_RTOL,
                               atol=0)  # fmt: skip
    assert check.probability == probability
    assert check.probability_holds == (upper <= 1 - probability)
    return k


def test_a_chance_design_keeps_its_probability_on_the_true_dynamics() -> None:
    problem = _problem("constraints.mode=chance", f"constraints.probability={P}")
    record = solve_record(problem)
    assert record.status == "converged", record.message
    sigma = solve_record(_problem())
    assert record.objective["effort"] > sigma.objective["effort"]
    # The solve's own final check: 100 / (1 - p) = 2,000 random systems (the floor
    # CERTIFY_SAMPLES at p = 0.95; tests below hold the count at higher p), and p shown.
    final = record.sections["certify"]
    assert final["random_systems"] == 2000
    final_check = SimpleNamespace(**final)
    _assert_interval(final_check, P)
    assert final["probability_holds"] and final["share_violating_random_high"] <= 1 - P
    check = certify(build(problem), record.control_points, 4000, seed=12345)
    assert check.share_violating_random <= 1 - P, check.share_violating_random
    # A fresh certification shows p as well: its upper end, computed here, is <= 1 - p.
    k = _assert_interval(check, P)
    assert upper_bound(k, 4000) <= 1 - P and check.probability_holds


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
    # The step balances the two errors below: the row is smooth enough that the truncation
    # is ~1e-11 at this h, while the values' rounding bound falls as 1 / h.
    h = 3e-5
    central = {}
    for step in (h, 2 * h):
        fd = np.empty_like(gradient)
        for d in range(len(gradient)):
            shift = np.zeros(x.size)
            shift[d] = step
            up = nlp.evaluate(x + shift.reshape(x.shape)).inequality[0]
            down = nlp.evaluate(x - shift.reshape(x.shape)).inequality[0]
            fd[d] = (up - down) / (2 * step)
        central[step] = fd
    # Central differences of a piecewise-smooth function (the tail's membership is fixed
    # near x, so the row is smooth there). Their error is the truncation h^2 |f'''| / 6 plus
    # the values' rounding u_f |f| / h (as in test_slsqp_scaling). Truncation of the step-h
    # difference: (D(2h) - D(h)) / 3 to leading order (Richardson), safety 2. Rounding of
    # the row: distances of size <= the reach (the operands: positions and the obstacles'
    # coordinates), from n_steps Runge-Kutta steps of s + 2 rounded operations
    # (integration_bounds.stepping_rounding), then the surrogate's n_b-term sums at the M
    # chance points and the tail's mean (M more): two values over 2h.
    formulation = nlp.formulation
    integrator = formulation.integrator
    reach = formulation.model.reach
    n_b = nlp.gpc.basis.n_b
    noise = (
        stepping_rounding(reach, integrator.n_steps, integrator.tableau.n_stages)
        + rounding_tolerance(reach, 2 * n_b + len(nlp.settings.chance_points))
    ) / h
    truncation = float(np.max(np.abs(central[2 * h] - central[h]))) / 3
    assert np.max(np.abs(gradient)) > 1e-3  # a gradient to compare, not zero
    np.testing.assert_allclose(gradient, central[h], rtol=0, atol=2 * truncation + noise)


# --------------------------------------------------------------------------- the verdict
# certify-and-tighten in chance mode, with certify and SLSQP replaced by stand-ins: each
# re-solve returns a plan whose entries are the margin it was solved with, and certify
# reports a violating count chosen here for that margin and sample size.


class _StandIns:
    """certify and SLSQP stand-ins for `planner._tighten`; `counts(margin, n)` -> the number
    of the n random systems that break a constraint; every certify call is recorded as
    (n, margin)."""

    WORST = 4e-3  # [m] the worst violation reported while some system breaks a constraint

    def __init__(self, monkeypatch, counts) -> None:
        self.counts = counts
        self.calls: list[tuple[int, float]] = []
        monkeypatch.setattr(planner, "certify", self.certify)
        monkeypatch.setattr(planner, "planning_problem", lambda built, margin, **_: margin)
        monkeypatch.setattr(planner, "run_slsqp_as_configured", self.solve)

    def certify(self, built, control_points, n_samples, seed=0, runner=None):
        margin = float(control_points.flat[0])
        k = self.counts(margin, n_samples)
        self.calls.append((n_samples, margin))
        return SimpleNamespace(
            random_systems=n_samples, share_violating_random=k / n_samples,
            geometric_violation=self.WORST if k else -0.1, worst_violation=self.WORST if k else 0.0,
            torque_violation=-np.inf, joint_limit_violation=-np.inf,
        )  # fmt: skip

    @staticmethod
    def solve(built, margin, x0, progress=None, label=""):
        return SolveResult(np.full(np.shape(x0), margin), "converged", "re-solved", None)


def _tighten(probability: float):
    built = build(_problem("constraints.mode=chance", f"constraints.probability={probability}"))
    start = SolveResult(np.zeros((built.spline.n_ctrl, 2)), "converged", "solved", None)
    return planner._tighten(built, start, None, None)


def _count_between(n: int, probability: float) -> int:
    """A violating count whose share is below 1 - p but whose upper end is above it: p not
    shown although the share alone would suggest it."""
    allowed = 1 - probability
    k = math.floor(allowed * n) - 1
    while upper_bound(k, n) > allowed:
        k -= 1
    k += 1
    assert k / n < allowed < upper_bound(k, n)
    return k


def _count_shown(n: int, probability: float) -> int:
    """The largest violating count whose upper end is at most 1 - p."""
    k = _count_between(n, probability) - 1
    assert upper_bound(k, n) <= 1 - probability
    return k


@pytest.mark.parametrize("probability", [0.98, 0.99])
def test_margins_are_added_until_the_upper_end_is_within_1_minus_p(monkeypatch, probability):
    """Round 0 at margin 0: a share below 1 - p, its upper end above: not shown, a margin of
    half the worst violation is added; round 1: shown; the final check on 100 / (1 - p)
    random systems (5,000 at p = 0.98, 10,000 at p = 0.99) shows it too: converged."""
    n_round = planner.CERTIFY_SAMPLES
    n_final = round(100 / (1 - probability))
    stand = _StandIns(
        monkeypatch,
        lambda margin, n: _count_between(n, probability) if margin == 0 else _count_shown(
            n, probability),
    )  # fmt: skip
    result, rounds, margins, runs, final = _tighten(probability)
    increment = max(_StandIns.WORST / 2, TOLERANCE)
    assert result.status == "converged", result.message
    assert stand.calls == [(n_round, 0.0), (n_round, increment), (n_final, increment)]
    assert margins[0] == increment and len(runs) == 1
    assert [r.margin for r in rounds] == [0.0, increment]
    # Each round's verdict carries the upper end computed here.
    for row, k in zip(rounds, (_count_between(n_round, probability),
                               _count_shown(n_round, probability)), strict=True):  # fmt: skip
        # exact: the same integers divided once (IEEE division is correctly rounded).
        assert row.share_violating == k / n_round
        np.testing.assert_allclose(row.share_upper, upper_bound(k, n_round), rtol=BOUND_RTOL)
    assert final.random_systems == n_final


def test_a_plan_whose_upper_end_stays_above_1_minus_p_is_not_certified(monkeypatch):
    """Every round sees a share below 1 - p with an upper end above it: the margin grows
    by half the worst violation per round, and after MAX_TIGHTENING rounds the plan is
    `not-certified`, with no final check."""
    probability = 0.98
    stand = _StandIns(monkeypatch, lambda margin, n: _count_between(n, probability))
    result, rounds, margins, _, final = _tighten(probability)
    increment = max(_StandIns.WORST / 2, TOLERANCE)
    assert result.status == "not-certified"
    assert "Clopper-Pearson upper bound" in result.message
    assert f"after {planner.MAX_TIGHTENING} tightening rounds" in result.message
    expected = [increment * r for r in range(planner.MAX_TIGHTENING + 1)]
    np.testing.assert_allclose([m for _, m in stand.calls], expected, rtol=1e-13)
    assert [n for n, _ in stand.calls] == [planner.CERTIFY_SAMPLES] * len(expected)
    assert final is None and len(rounds) == len(expected)
    np.testing.assert_allclose(margins[0], expected[-1], rtol=1e-13)


def test_a_final_check_that_cannot_show_p_is_not_certified(monkeypatch):
    """The rounds show p on 2,000 systems, the final check on 10,000 (p = 0.99) does not:
    `not-certified`, found by the final check."""
    probability = 0.99
    n_final = 10_000
    stand = _StandIns(
        monkeypatch,
        lambda margin, n: _count_between(n, probability) if n == n_final else _count_shown(
            n, probability),
    )  # fmt: skip
    result, rounds, _, runs, final = _tighten(probability)
    assert stand.calls == [(planner.CERTIFY_SAMPLES, 0.0), (n_final, 0.0)]
    assert result.status == "not-certified"
    assert "found by the final check" in result.message
    assert not runs and len(rounds) == 1 and final.random_systems == n_final


def test_probability_holds_exactly_when_the_upper_end_is_within_1_minus_p() -> None:
    """certify's own verdict, on a plan that breaks constraints often (the inverse
    formulation's default path asks the payloads above about 1.1 kg for more torque than
    +-30 N m: no integration, so cheap): with 1 - p between the interval's ends p is not shown, with
    1 - p above the upper end it is (the bounds computed here)."""
    inverse = ("formulation=inverse", "controls.control_points=16", "constraints.mode=chance",
               "controls.torque_limits=[-30, 30]")  # fmt: skip

    def check(probability: float):
        built = build(load_problem(PAPER, (*inverse, f"constraints.probability={probability}")))
        plan = planning_problem(built).formulation.with_ends(initial_plan(built))
        return certify(built, plan, n_samples=300, seed=5)

    first = check(0.5)
    k = _assert_interval(first, 0.5)
    n = first.random_systems
    low, high = lower_bound(k, n), upper_bound(k, n)
    assert 0 < k < n and high < 0.99  # some systems break a constraint, not all
    between = 1 - (low + high) / 2  # lower end < 1 - p < upper end: not shown
    above = 1 - (high + 0.01)  # 1 - p above the upper end: shown
    for probability, holds in ((between, False), (above, True)):
        result = check(probability)
        assert round(result.share_violating_random * n) == k  # the same systems
        _assert_interval(result, probability)
        assert result.probability_holds is holds
