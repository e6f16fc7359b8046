"""Exact gradients of `PlanningProblem.evaluate` against central finite differences.

The planner's derivatives (forward sensitivities through the fixed-step integrator, then
the complex step through kinematics, distances and gPC statistics) are checked against
central differences of the value-only evaluation, for every objective term, the weighted
total, every inequality row and every equality row, on four problems: the paper's 2-link
arm with an uncertain payload (constraints in `sigma` and in `worst-case` mode), the
paper's deterministic problem, and the 3-link example (two uncertain parameters, one of
them normal).

Error measure, per function f (one objective term, or one constraint row):
    max_d |g_d - fd_d| / max_d |fd_d|,
the largest error over the n_x = n_ctrl * n_joints directions relative to the largest
component of that function's gradient. Per function, because terms and rows have
unrelated units and magnitudes (N^2 m^2, m^2, m, rad/s); relative to the row's largest
component rather than entry by entry, because many entries are zero by structure (a
control point whose B-spline support starts after t cannot move the arm at t) and there
the difference quotient is pure rounding. The check is then
    max_d |g_d - fd_d| <= 1e-5 max_d |fd_d| + ROUNDING eps max(|f|, 1) / h,
the second term the rounding floor of a central difference (each evaluation of f carries
~eps |f| of rounding, amplified by the propagation; ROUNDING = 100 covers it). It only
matters for rows that hardly depend on the plan (e.g. a link whose closest point to the
obstacle is its fixed base for most samples: |grad| ~ 1e-6 with |f| ~ 0.6, rounding
~5e-11, i.e. 3e-5 "relative"); for every other function the relative term dominates by
orders of magnitude. A function whose gradient vanishes identically (the terminal
variance of a deterministic problem) is checked to be exactly zero.

Step: h = 1e-6 max|P| [N m]. Central differences err by ~h^2 |f'''| / 6 (truncation) plus
~eps |f| / h (rounding): for these O(1)-scaled smooth functions both are ~1e-10 relative,
five orders below the 1e-5 asked for. A larger step would meet the truncation term of
the strongly nonlinear arm dynamics, a smaller one the rounding term of the early-time
rows whose gradients are O(dt^2).

Plans: seeded random control points in [-3, 3] N m. The functions checked are smooth
except at a few kinks: the clamp of a link's projection onto the obstacle (the distance
is C1 there, its second derivative jumps), |tau qd| = 0 in the power term, and for
`worst-case` the switch of the minimiser over the surrogate's point set. A +-h step
across one of these would show as an error far above the tolerance in that one row;
at these plans none does, and for `worst-case` the test asserts outright that the
minimiser is the same at P and at every P +- h e_d (else the plan would be unfit).
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest
from tests_support import rounding_tolerance

from motionuq.nlp.assemble import Built, build, planning_problem, worst_case_points
from motionuq.nlp.program import OBJECTIVE_TERMS, PlanningProblem
from motionuq.spec import Problem, load_problem

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper"
EXAMPLE = ROOT / "configs" / "examples" / "three-link.yaml"

RTOL = 1e-5  # the requirement
RELATIVE_STEP = 1e-6
ROUNDING = 100.0  # allowance on the rounding floor eps |f| / h (module docstring)
# A random plan's 3-link arm over the example's full 2 s horizon falls and whirls at
# > 50 rad/s (open-loop, under gravity 9.81): its sensitivities are chaotic (~1e4) and
# the O(h^2) truncation of central differences reaches 5e-5 at any usable step. Over the
# first 0.6 s (30 grid intervals) the same arm, parameters, uncertainty, environment and
# plan family stay tame; the gradient code does not depend on the horizon.
THREE_LINK_DURATION = 0.6


def _with_mode(problem: Problem, mode: str) -> Problem:
    return dataclasses.replace(
        problem, constraints=dataclasses.replace(problem.constraints, mode=mode)
    )


def _three_link() -> Problem:
    problem = load_problem(EXAMPLE)
    assert problem.n_joints == 3
    distributions = [p.distribution for p in problem.uncertainty.parameters]
    assert len(distributions) == 2 and "normal" in distributions, distributions
    task = dataclasses.replace(problem.task, duration=THREE_LINK_DURATION, time_points=31)
    return dataclasses.replace(problem, task=task)


PROBLEMS = {
    "paper-sigma": lambda: _with_mode(load_problem(PAPER / "uncertain-effort.yaml"), "sigma"),
    "paper-worst-case": lambda: _with_mode(
        load_problem(PAPER / "uncertain-effort.yaml"), "worst-case"
    ),
    "deterministic": lambda: load_problem(PAPER / "deterministic.yaml"),
    # The example's mode when this was written (worst-case over the 0.999 box of the
    # normal input), and sigma.
    "three-link-worst-case": lambda: _with_mode(_three_link(), "worst-case"),
    "three-link-sigma": lambda: _with_mode(_three_link(), "sigma"),
}


@dataclasses.dataclass
class Check:
    """Exact derivatives at P and central differences, per function."""

    built: Built
    control_points: np.ndarray
    h: float
    total: float
    inequality: np.ndarray
    equality: np.ndarray
    exact_terms: dict[str, np.ndarray]
    fd_terms: dict[str, np.ndarray]
    values: dict[str, float]
    exact_total: np.ndarray
    fd_total: np.ndarray
    exact_inequality: np.ndarray
    fd_inequality: np.ndarray
    exact_equality: np.ndarray
    fd_equality: np.ndarray
    argmin_switches: int | None


def _worst_case_surrogates(problem: PlanningProblem, psi: np.ndarray, evaluation) -> np.ndarray:
    """The surrogate of every constraint entry at the worst-case point set, (n_set, m); psi
    (n_set, n_b): the basis at the point set."""
    outputs = evaluation.outputs
    surrogates = []
    for values in (outputs.obstacles, outputs.wall):
        if np.iscomplexobj(values):  # with directions: (n_cp, n_dir, ...), values at [:, 0]
            values = values[:, 0].real
        coefficients = problem.coefficients(values)
        surrogate = np.tensordot(psi, coefficients, axes=(1, 0))
        surrogates.append(surrogate.reshape(len(psi), -1))
    return np.concatenate(surrogates, axis=1)


def _switches(surrogates: np.ndarray, base_argmin: np.ndarray, n_b: int) -> int:
    """Entries whose minimiser at P is no longer a minimiser: its value exceeds the new
    minimum by more than rounding. An entry the uncertain input does not move is the same
    at every point up to rounding (its argmin is decided by the last bits, its value and
    derivative are not): that is no switch. Rounding: a sum of n_b products psi_j c_j on
    values of the entries' size, 4 ulps each."""
    minimum = surrogates.min(axis=0)
    at_base = surrogates[base_argmin, np.arange(surrogates.shape[1])]
    scale = float(np.max(np.abs(surrogates))) if surrogates.size else 1.0
    return int(np.sum(at_base > minimum + rounding_tolerance(scale, 2 * n_b)))


MIXED_WEIGHTS = {"effort": 1e-4, "terminal_variance": 3.0, "terminal_mean_error": 0.5,
                 "power": 1e-3}  # fmt: skip


@functools.cache
def check(name: str, seed: int) -> Check:
    built = build(PROBLEMS[name]())
    shape = (built.spline.n_ctrl, built.model.n_joints)
    control_points = np.random.default_rng(seed).uniform(-3.0, 3.0, shape)
    exact_terms = {}
    for term in OBJECTIVE_TERMS:
        evaluation = planning_problem(built, weights={term: 1.0}).evaluate(
            control_points, with_gradient=True
        )
        exact_terms[term] = evaluation.total_gradient
    mixed = planning_problem(built, weights=MIXED_WEIGHTS)
    exact = mixed.evaluate(control_points, with_gradient=True, all_terms=True)
    worst_case = built.gpc is not None and built.problem.constraints.mode == "worst-case"
    psi = built.gpc.basis.evaluate(worst_case_points(built)) if worst_case else None
    base_argmin = (np.argmin(_worst_case_surrogates(mixed, psi, exact), axis=0)
                   if worst_case else None)  # fmt: skip
    switches = 0 if worst_case else None

    h = RELATIVE_STEP * float(np.max(np.abs(control_points)))
    n_x = control_points.size
    fd_terms = {term: np.zeros(n_x) for term in OBJECTIVE_TERMS}
    fd_total = np.zeros(n_x)
    fd_inequality = np.zeros((exact.inequality.size, n_x))
    fd_equality = np.zeros((exact.equality.size, n_x))
    for d in range(n_x):
        step = np.zeros(n_x)
        step[d] = h
        step = step.reshape(shape)
        plus = mixed.evaluate(control_points + step, all_terms=True)
        minus = mixed.evaluate(control_points - step, all_terms=True)
        for term in OBJECTIVE_TERMS:
            fd_terms[term][d] = (plus.terms[term] - minus.terms[term]) / (2 * h)
        fd_total[d] = (plus.total - minus.total) / (2 * h)
        fd_inequality[:, d] = (plus.inequality - minus.inequality) / (2 * h)
        fd_equality[:, d] = (plus.equality - minus.equality) / (2 * h)
        if worst_case:
            for side in (plus, minus):
                surrogates = _worst_case_surrogates(mixed, psi, side)
                switches += _switches(surrogates, base_argmin, psi.shape[1])
    return Check(
        built=built,
        control_points=control_points,
        h=h,
        total=exact.total,
        inequality=exact.inequality,
        equality=exact.equality,
        exact_terms=exact_terms,
        fd_terms=fd_terms,
        values=dict(exact.terms),
        exact_total=exact.total_gradient,
        fd_total=fd_total,
        exact_inequality=exact.inequality_jacobian,
        fd_inequality=fd_inequality,
        exact_equality=exact.equality_jacobian,
        fd_equality=fd_equality,
        argmin_switches=switches,
    )


def relative_errors(exact: np.ndarray, fd: np.ndarray) -> np.ndarray:
    """Per function (last axis: directions): max |exact - fd| / max |fd| (module docstring)."""
    exact, fd = np.atleast_2d(exact), np.atleast_2d(fd)
    assert exact.shape == fd.shape
    scale = np.max(np.abs(fd), axis=-1)
    error = np.max(np.abs(exact - fd), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(scale > 0, error / scale, np.where(error > 0, np.inf, 0.0))


def assert_gradients(exact: np.ndarray, fd: np.ndarray, values: np.ndarray, h: float,
                     what: str) -> None:  # fmt: skip
    """The module docstring's test for every function (row) at once."""
    exact, fd = np.atleast_2d(exact), np.atleast_2d(fd)
    values = np.atleast_1d(values)
    assert exact.shape == fd.shape and values.shape == exact.shape[:1]
    error = np.max(np.abs(exact - fd), axis=-1)
    floor = ROUNDING * np.finfo(float).eps * np.maximum(np.abs(values), 1.0) / h
    allowed = RTOL * np.max(np.abs(fd), axis=-1) + floor
    bad = np.flatnonzero(error > allowed)
    relative = relative_errors(exact, fd)
    assert bad.size == 0, (
        f"{what}: {bad.size} of {len(values)} functions off, first {bad[0]}: "
        f"|g - fd| = {error[bad[0]]:.3g} > {allowed[bad[0]]:.3g} allowed "
        f"(relative {relative[bad[0]]:.2e}, value {values[bad[0]]:.6g})"
    )


# Two random plans on the 2-link problems; one on the 3-link ones (each costs ~3 s).
CASES = [(name, seed) for name in PROBLEMS for seed in ((0,) if "three" in name else (0, 1))]
IDS = [f"{name}-seed{seed}" for name, seed in CASES]


@pytest.mark.parametrize(("name", "seed"), CASES, ids=IDS)
@pytest.mark.parametrize("term", OBJECTIVE_TERMS)
def test_objective_term_gradient(name, seed, term):
    c = check(name, seed)
    assert np.isfinite(c.values[term])
    if name == "deterministic" and term == "terminal_variance":
        return  # identically zero: test_deterministic_terminal_variance_is_exactly_flat
    assert_gradients(c.exact_terms[term], c.fd_terms[term], c.values[term], c.h, term)


def test_deterministic_terminal_variance_is_exactly_flat():
    """n_b = 1: the std is 0 for every plan, and so is its gradient (no rounding noise)."""
    c = check("deterministic", 0)
    # exact: with n_b = 1 the coefficients c_j, j >= 1, are an empty array, so the variance
    # and its gradient are sums over no terms, 0.0 with no rounding, and so is each
    # difference quotient (0 - 0) / 2h.
    assert c.values["terminal_variance"] == 0.0
    np.testing.assert_array_equal(c.exact_terms["terminal_variance"], 0.0)  # exact: see above
    np.testing.assert_array_equal(c.fd_terms["terminal_variance"], 0.0)  # exact: see above


@pytest.mark.parametrize(("name", "seed"), CASES, ids=IDS)
def test_weighted_total_gradient(name, seed):
    """The weighted sum of all four terms: the gradient is the same weighted sum."""
    c = check(name, seed)
    assert_gradients(c.exact_total, c.fd_total, c.total, c.h, "total")


@pytest.mark.parametrize(("name", "seed"), CASES, ids=IDS)
def test_inequality_jacobian(name, seed):
    c = check(name, seed)
    assert c.exact_inequality.shape == (c.fd_inequality.shape[0], c.control_points.size)
    assert c.exact_inequality.shape[0] > 0
    assert_gradients(c.exact_inequality, c.fd_inequality, c.inequality, c.h, "inequality")


@pytest.mark.parametrize(("name", "seed"), CASES, ids=IDS)
def test_equality_jacobian(name, seed):
    c = check(name, seed)
    n = c.built.model.n_joints
    assert c.exact_equality.shape == (2 * n, c.control_points.size)  # mean q(t_f), qd(t_f)
    assert_gradients(c.exact_equality, c.fd_equality, c.equality, c.h, "equality")


@pytest.mark.parametrize(("name", "seed"), [("paper-worst-case", 0), ("paper-worst-case", 1),
                                           ("three-link-worst-case", 0)])  # fmt: skip
def test_worst_case_minimiser_does_not_switch(name, seed):
    """Precondition of the worst-case checks above: the min over the point set is taken
    at the same point at P and at every P +- h e_d (else the difference quotient straddles
    a kink of the min and no exact derivative can match it)."""
    assert check(name, seed).argmin_switches == 0
