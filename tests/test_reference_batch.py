"""The compiled reference integrator (`motionuq.models.reference_kernel`: one adaptive
DOP853 per system, one call per chunk) held to scipy's `solve_ivp` (DOP853).

Cases: the paper arm open loop (200 systems, payload U[0.5, 1.5] kg, the default torque
guess, certify's 10x fine grid) and the upright three-link arm closed loop (its PD gains:
the stiff case, ~1,400 steps a system over its 2 s where the paper arm needs ~80; 200
systems over the first 0.5 s, since scipy's three runs of them take most of this module's
time), and the Panda (URDF: the compiled ABA, `motionuq.models.urdf.aba_kernel`) in
panda-table.yaml's stiff closed loop (100 payload masses over the first 0.4 s: scipy on
Pinocchio takes ~0.3 s a system over the whole 2 s at rtol 1e-10; its three runs here
~20 s). Issue 20 asks for a few hundred systems of each model: the Panda's 100 are what
the suite's time allows, and `make bench`'s certify compares 250 over the whole 2 s.

The bound (tests/README.md, an integration): every accepted step keeps its local error
estimate's RMS norm below 1 in units of atol + rtol |x|, so one component's local error is
at most sqrt(n_x) (rtol max|x| + atol); the global error is at most the sum over the
system's accepted steps when the flow does not amplify an earlier error (stated
assumption: the paper arm hangs and swings, the upright arm is held by its feedback),
plus the truth's distance to scipy's rtol-1e-13 run, bounded by its 10x looser twin
(`integration_bounds.tighter_run_error`), plus the rounding of the steps. The estimate
assumes a smooth right-hand side: a law that switches into saturation inside a step has
a kink there, which the error estimate of an embedded pair does not see (the upright
task shortened to 1 s saturates and broke the bound 1.4-fold when this was written);
the closed-loop case is checked not to saturate. Breaks it catches (paper-open, when
this was written): a dense-output stage row of A off by 1e-3 (346x the bound), the 5th-
order error estimate 10x too optimistic (7.4x the bound: the steps grow too long).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools

import numpy as np
import pytest
from integration_bounds import stepping_rounding, tighter_run_error
from scipy.integrate import solve_ivp

from motionuq.checks import replay
from motionuq.checks.montecarlo import sample_parameters
from motionuq.models.reference import (
    REFERENCE_ATOL,
    REFERENCE_RTOL,
    compiled_reference,
    reference_closed_loop,
    reference_trajectory,
)
from motionuq.models.urdf import aba_kernel
from motionuq.nlp import assemble
from motionuq.planning.starts import default_initial_guess
from motionuq.spec import load_problem

PANDA_LOOP = ("controller={kind: pd, kp: [600, 600, 600, 600, 250, 150, 50], "
              "kd: [50, 50, 50, 20, 20, 20, 10]}")  # panda-table.yaml's closed loop
CASES = {
    "paper-open": ("configs/paper/uncertain-effort.yaml", (), 200, 1.0),
    "upright-closed": ("configs/examples/upright-three-link.yaml", (), 200, 0.25),
    "panda-closed": ("configs/robots/panda-table.yaml", (PANDA_LOOP,), 100, 0.2),
}
"""name -> problem file, overrides, systems, share of the horizon checked (from t = 0)."""
N_STAGES = 16  # DOP853's 12 stages, the last one FSAL, and 3 of the dense output


@functools.cache
def case(name: str):
    """Built, plan, systems, fine grid, the law (callable and tabulated) of a case."""
    path, overrides, n_systems, share = CASES[name]
    built = assemble.build(load_problem(path, overrides))
    plan = default_initial_guess(built)
    theta = sample_parameters(built, n_systems, np.random.default_rng(7))
    systems = built.model.systems(theta)
    fine = np.linspace(0.0, built.duration, 10 * (len(built.grid) - 1) + 1)
    fine = fine[: round(share * (len(fine) - 1)) + 1]
    if built.is_closed_loop:
        law = replay.tracking_law(built, plan)
        return built, plan, systems, fine, law, law.breakpoints, law.tabulated()
    spline = built.spline.spline(plan)
    return (built, plan, systems, fine, lambda t, x: spline(t), spline.t,
            replay.open_loop_law(spline))  # fmt: skip


def theta_of(name: str) -> np.ndarray:
    """The case's parameter samples (n_s, 1)."""
    built = case(name)[0]
    return sample_parameters(built, CASES[name][2], np.random.default_rng(7))


@functools.cache
def scipy_runs(name: str, rtol: float, atol: float) -> np.ndarray:
    """scipy's stacked solve_ivp of the case's systems (n_t, n_s, 2n)."""
    _, _, systems, fine, law, breaks, _ = case(name)
    return reference_closed_loop(systems, law, breaks, systems.x0, fine, rtol=rtol, atol=atol)


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_reference_is_within_its_error_bound_of_the_truth(name: str) -> None:
    _, _, systems, fine, _, _, table = case(name)
    states, steps = systems.reference_run(table, fine, REFERENCE_RTOL, REFERENCE_ATOL)
    tight = scipy_runs(name, 1e-13, 1e-13)
    truth_error = tighter_run_error(scipy_runs(name, 1e-12, 1e-12), tight)
    size = np.max(np.abs(tight), axis=0)  # (n_s, n_x) per system and state
    n_x = size.shape[1]
    local = np.sqrt(n_x) * (REFERENCE_RTOL * np.max(size, axis=1) + REFERENCE_ATOL)  # (n_s,)
    bound = (steps * local)[:, None] + truth_error + np.array(
        [[stepping_rounding(s, int(k), N_STAGES) for s in row] for row, k in zip(
            size, steps, strict=True)])  # fmt: skip
    error = np.max(np.abs(states - tight), axis=0)
    assert np.all(error <= bound), float(np.max(error / bound))
    law = case(name)[4]
    if isinstance(law, replay.TrackingLaw):  # the smoothness the bound assumes
        commanded = law.commanded(fine, np.moveaxis(tight, 1, 0))
        assert np.all((commanded > law.low) & (commanded < law.high))


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_reference_runs_scipys_algorithm_per_system(name: str) -> None:
    """Two systems alone through solve_ivp (per knot interval, as the kernel restarts):
    the same step rule and tableau, so within the two runs' error bounds (above) of each
    other; and a system of a chunk is integrated as if alone (its own steps)."""
    built, _, systems, fine, law, _, table = case(name)
    states, steps = systems.reference_run(table, fine, REFERENCE_RTOL, REFERENCE_ATOL)
    for s in (0, systems.n_samples - 1):
        one = built.model.systems(theta_of(name)[s : s + 1])
        x = systems.x0[s].copy()
        alone = np.empty((len(fine), len(x)))
        n_steps = 0
        ends = np.unique(np.append(table.breaks[table.breaks < fine[-1]], fine[-1]))
        for left, right in itertools.pairwise(ends):
            solution = solve_ivp(
                lambda t, y, one=one: one.state_derivative(y[None], law(t, y[None]))[0],
                (left, right),
                x, method="DOP853", rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL, dense_output=True,
            )  # fmt: skip
            inside = (fine >= left) & (fine <= right)
            alone[inside] = solution.sol(fine[inside]).T
            x = solution.y[:, -1]
            n_steps += len(solution.t) - 1
        size = np.max(np.abs(alone))
        local = np.sqrt(len(x)) * (REFERENCE_RTOL * size + REFERENCE_ATOL)
        bound = (steps[s] + n_steps) * local + 2 * stepping_rounding(size, n_steps, N_STAGES)
        assert np.max(np.abs(states[:, s] - alone)) <= bound


def test_reference_is_selectable_and_a_model_without_one_falls_back_to_scipy() -> None:
    built, plan, _, fine, _, _, table = case("paper-open")
    scipy_built = dataclasses.replace(built, problem=dataclasses.replace(
        built.problem, numerics=dataclasses.replace(built.problem.numerics, reference="scipy")))
    assert built.reference == "compiled"  # exact: the default
    theta = sample_parameters(built, 5, np.random.default_rng(7))
    compiled = replay.true_trajectories(built, plan, theta, fine).states
    stacked = replay.true_trajectories(scipy_built, plan, theta, fine).states
    systems = built.model.systems(theta)
    spline = built.spline.spline(plan)
    # identity: numerics.reference=scipy is today's stacked solve_ivp, the same call
    np.testing.assert_array_equal(stacked, np.moveaxis(reference_trajectory(  # identity: above
        systems, spline, systems.x0, fine), 1, 0))
    assert np.max(np.abs(compiled - stacked)) > 0.0  # two engines, not one
    # A model without a compiled reference integrates by scipy (None: no compiled one).
    assert compiled_reference(object(), table, fine) is None


def test_a_urdf_robot_outside_the_compiled_aba_falls_back_to_scipy(monkeypatch) -> None:
    """A robot whose joints the compiled ABA does not cover (`chain_arrays` None) has no
    compiled reference: certify's states then come from scipy on Pinocchio, the same call."""
    built, _, _, fine, law, breaks, table = case("panda-closed")
    few = built.model.systems(theta_of("panda-closed")[:2])
    short = fine[:11]
    monkeypatch.setattr(aba_kernel, "chain_arrays", lambda models: None)
    assert compiled_reference(few, table, short) is None
    states = replay.closed_loop_states(built, few, law, short)
    # identity: the fallback is scipy's stacked solve_ivp, the same call
    np.testing.assert_array_equal(states, reference_closed_loop(  # identity: above
        few, law, breaks, few.x0, short))
