"""The replay rule (docs/method.md, "The planner's own integration"): every plan record
replays its collocation systems on the reference integrator, and a converged plan whose
states differ from the planner's fixed-step ones by more than REPLAY_TOLERANCE (1e-4 rad
or rad/s), or that the reference cannot follow, is `inaccurate` (exit 1).

tests/test_forward_urdf.py covers an open-loop plan that differs. Here:

1. The "cannot follow" branch, for both reference engines: the true right-hand side made
   non-finite (scipy's: from t = 0.5 s on, as a model singular there would be; the
   compiled one's: a body of NaN mass), so the reference rejects every step and stops,
   while the planner's fixed-step propagation, which does not call it, converges. The
   record must say `inaccurate`, the command exit 1; the same solve without the
   singularity stays `converged` (exit 0).
2. A closed loop (the paper problem tracked by PD, kp 100, kd 20) on a coarse fixed step
   (classical RK4, one step per 0.075 s grid interval): SLSQP converges on the coarse
   discrete loop, which is not the robot's: `inaccurate`, exit 1, with the difference
   that our own solve_ivp of the same closed loop finds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from motionuq import cli
from motionuq.models import reference
from motionuq.models.urdf import reference_dynamics
from motionuq.nlp.assemble import build, planning_problem
from motionuq.output import hdf5
from motionuq.planning.record import REPLAY_TOLERANCE
from motionuq.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
TEST_ARM = ROOT / "tests" / "data" / "urdf-problems" / "test-arm.yaml"
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
SMALL = ("uncertainty=null", "task.time_points=11")  # open loop, one system, ~1 s
SINGULAR_AT = 0.5  # [s]
CLOSED = ("formulation=inverse", "controller.kind=pd", "controls.control_points=16",
          "task.time_points=21", "uncertainty.order=2")  # fmt: skip
COARSE = ("numerics.method=rk4", "numerics.max_step=0.25")  # the grid caps it at 0.075 s


def _solve(path: Path, overrides: tuple[str, ...], out: Path):
    args = ["solve", str(path), "-o", str(out), "--no-figures", "-q"]
    for override in overrides:
        args += ["--set", override]
    result = CliRunner().invoke(cli.app, args)
    return result, hdf5.read_plan(out / f"{load_problem(path, overrides).name}.h5")


@pytest.mark.parametrize("engine", ["scipy", "compiled"])
def test_a_plan_the_reference_cannot_follow_is_inaccurate(tmp_path: Path, monkeypatch,
                                                           engine: str) -> None:  # fmt: skip
    engine_set = (f"numerics.reference={engine}",)
    result, record = _solve(TEST_ARM, SMALL + engine_set, tmp_path / "regular")
    assert result.exit_code == 0, result.output
    assert record.status == "converged" and record.attrs["replay_state_error"] < 1e-8

    if engine == "scipy":
        class Singular(reference.DOP853):
            """scipy's DOP853 whose right-hand side is NaN from SINGULAR_AT on."""

            def __init__(self, fun, t0, y0, t_bound, **options):
                def rhs(t, y):
                    return fun(t, y) if t < SINGULAR_AT else np.full_like(y, np.nan)

                super().__init__(rhs, t0, y0, t_bound, **options)

        monkeypatch.setattr(reference, "DOP853", Singular)
    else:  # the compiled ABA on a body of NaN mass: every right-hand side NaN
        arrays_of = reference_dynamics.urdf_arrays

        def singular(models, damping):
            arrays = arrays_of(models, damping)
            arrays.inertia[:, -1, 0] = np.nan
            return arrays

        monkeypatch.setattr(reference_dynamics, "urdf_arrays", singular)
    result, record = _solve(TEST_ARM, SMALL + engine_set, tmp_path / "singular")
    assert result.exit_code == 1, result.output
    assert record.status == "inaccurate"
    assert record.attrs["replay_state_error"] == np.inf
    assert "replayed on the true dynamics" in record.message
    assert "could not follow the planned systems" in record.message
    assert "by up to inf" not in record.message
    starts = record.sections["starts"].values()
    assert [start["status"] for start in starts][-1] == "converged"  # SLSQP's own verdict


def _closed_loop_states(built, control_points: np.ndarray) -> np.ndarray:
    """The collocation systems' closed loop (n_s, n_t, 2n) on the task grid, integrated
    here in one piece by DOP853 (rtol 1e-11): tau = tau_ff + kp (q_ref - q) + kd (qd_ref -
    qd), unsaturated as planned, tau_ff the nominal arm's inverse dynamics of the path."""
    path = built.spline.spline(control_points)
    rate, acceleration = path.derivative(1), path.derivative(2)
    theta = built.gpc.theta
    systems, nominal = built.model.systems(theta), built.model.nominal()
    kp, kd = built.feedback.kp, built.feedback.kd
    n_s, n = len(theta), built.model.n_joints

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = y.reshape(n_s, 2 * n)
        q_ref, qd_ref, qdd_ref = path(t), rate(t), acceleration(t)
        ff = nominal.inverse_dynamics(q_ref[None, None], qd_ref[None, None],
                                      qdd_ref[None, None])[0, 0]  # fmt: skip
        tau = ff + kp * (q_ref - x[:, :n]) + kd * (qd_ref - x[:, n:])
        return systems.state_derivative(x, tau).ravel()

    solution = solve_ivp(rhs, (0.0, built.duration), systems.x0.ravel(), method="DOP853",
                         t_eval=built.grid, rtol=1e-11, atol=1e-12)  # fmt: skip
    assert solution.success
    return np.moveaxis(solution.y.T.reshape(len(built.grid), n_s, 2 * n), 1, 0)


def test_a_closed_loop_on_a_coarse_step_is_inaccurate(tmp_path: Path) -> None:
    overrides = (*CLOSED, *COARSE)
    result, record = _solve(PAPER, overrides, tmp_path)
    assert result.exit_code == 1, result.output
    assert record.status == "inaccurate", record.message
    assert "fixed-step propagation" in record.message
    # A closed-loop plan already is a joint path: no hint to change the formulation.
    assert "formulation: inverse" not in record.message
    assert [s["status"] for s in record.sections["starts"].values()][-1] == "converged"
    built = build(load_problem(PAPER, overrides))
    propagated = planning_problem(built).evaluate(record.control_points).outputs.states
    truth = _closed_loop_states(built, record.control_points)
    difference = float(np.max(np.abs(truth - propagated)))
    assert difference > 10 * REPLAY_TOLERANCE
    # Both references (the replay's DOP853 at rtol 1e-10 restarted at the knots, ours at
    # 1e-11 in one piece) are within ~1e-8 of the true loop: far inside 1e-6.
    assert record.attrs["replay_state_error"] == pytest.approx(difference, abs=1e-6)
    # The same plan on the default step (DOP853, duration / 200) is the robot's.
    default = build(load_problem(PAPER, CLOSED))
    states = planning_problem(default).evaluate(record.control_points).outputs.states
    assert np.max(np.abs(_closed_loop_states(default, record.control_points) - states)) < (
        REPLAY_TOLERANCE / 100)
