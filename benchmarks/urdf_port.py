"""The straightforward port of the closed-loop URDF planner that `benchmarks.urdf` holds
motionuq against.

What a direct Python translation looks like, written the obvious way and no worse:

- propagation: one `scipy.integrate.solve_ivp` call per collocation sample (RK45 at
  rtol 1e-6, atol 1e-6, output at the task grid through `t_eval`), each with its own
  right-hand side: the planned path q_ref, qd_ref, qdd_ref from `scipy.interpolate.BSpline`
  at t, the feedforward tau_ff = `pin.rnea` of the nominal robot along it (plus its joint
  damping), the PD law tau = tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd), the sample's
  damping, and `pin.aba` of that sample's Pinocchio model;
- outputs: the sphere centres and the tip of every sample on the grid, their wall and
  obstacle distances and the realised torques, handed to motionuq's own statistics, so
  that the port solves exactly the NLP that motionuq solves (`PortFormulation` stands in
  for `ClosedLoopFormulation` inside a `PlanningProblem`): same objective, same constraint
  rows, same units;
- optimisation: scipy SLSQP on the interior joint-path control points [rad] (as motionuq:
  the end control points held by the end conditions) with its own finite-difference
  gradients (no `jac`: each gradient is n_x + 1 propagations), default `ftol`, the raw
  objective and rows (no scaling).

One courtesy a literal port would not have: the propagation of the last `CACHE_SIZE`
plans is memoised, so SLSQP's separate finite differences of the objective and the
inequalities (which step to the same points) share one propagation per point.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from motionuq.dual import Dual
from motionuq.errors import SimulationError
from motionuq.nlp.formulation import SampleOutputs
from motionuq.nlp.program import PlanningProblem

RTOL = 1e-6
ATOL = 1e-6
CACHE_SIZE = 64


class PortFormulation:
    """The closed loop propagated the straightforward way (module docstring): the
    `ClosedLoopFormulation` it wraps lends everything but the propagation (spline, end
    conditions, gains, samples, environment), values only."""

    def __init__(self, closed_loop, rtol: float = RTOL, atol: float = ATOL) -> None:
        self._inner = closed_loop
        self.rtol = rtol
        self.atol = atol
        self.right_hand_sides = 0  # calls of the per-sample right-hand side, summed
        systems = closed_loop.systems
        nominal = closed_loop._nominal
        self._nominal = (nominal.models[0], nominal.models[0].createData(), nominal.damping[0])
        self._samples = [
            (model, model.createData(), systems.damping[s], systems.x0[s])
            for s, model in enumerate(systems.models)
        ]

    def __getattr__(self, name: str):
        return getattr(self._inner, name)

    def outputs(self, control_points: NDArray, with_directions: bool = False) -> SampleOutputs:
        if with_directions:
            raise ValueError("the port has no forward sensitivities (finite differences only)")
        inner = self._inner
        path = inner.spline.spline(np.asarray(control_points, dtype=float))
        rate, acceleration = path.derivative(1), path.derivative(2)
        kp, kd = inner.feedback.kp, inner.feedback.kd
        model_0, data_0, damping_0 = self._nominal
        grid = inner.grid
        n = inner.n_joints

        def feedforward(t: float) -> tuple[NDArray, NDArray, NDArray]:
            q_ref, qd_ref = path(t), rate(t)
            tau_ff = pin.rnea(model_0, data_0, q_ref, qd_ref, acceleration(t)) + damping_0 * qd_ref
            return q_ref, qd_ref, tau_ff

        states = np.empty((len(self._samples), len(grid), 2 * n))
        for s, (model, data, damping, x0) in enumerate(self._samples):

            def rhs(t: float, x: NDArray, model=model, data=data, damping=damping) -> NDArray:
                q, qd = x[:n], x[n:]
                q_ref, qd_ref, tau_ff = feedforward(t)
                tau = tau_ff + kp * (q_ref - q) + kd * (qd_ref - qd)
                qdd = pin.aba(model, data, q, qd, tau - damping * qd)
                return np.concatenate([qd, qdd])

            solution = solve_ivp(
                rhs, (grid[0], grid[-1]), x0, method="RK45", t_eval=grid,
                rtol=self.rtol, atol=self.atol,
            )  # fmt: skip
            self.right_hand_sides += int(solution.nfev)
            if not solution.success or not np.all(np.isfinite(solution.y)):
                raise SimulationError(f"solve_ivp failed: {solution.message}", sample=s)
            states[s] = solution.y.T
        q, qd = states[..., :n], states[..., n:]
        systems = inner.systems
        points, tip = systems.points(q), systems.tip(q)
        clearances = inner.environment.clearances(Dual(points))
        reference = [feedforward(t) for t in grid]
        q_ref, qd_ref, tau_ff = (np.array([r[k] for r in reference]) for k in range(3))
        torque = tau_ff + kp * (q_ref - q) + kd * (qd_ref - qd)
        return SampleOutputs(
            states=states,
            points=points,
            tip=tip,
            wall=clearances.wall.value,
            obstacles=clearances.obstacles.value,
            torque=torque,
        )


class PortProblem:
    """SLSQP's fun / ineq of the port on the interior control points x [rad]: motionuq's
    `PlanningProblem` over a `PortFormulation`, values only, memoised per x."""

    def __init__(self, problem: PlanningProblem) -> None:
        self.problem = problem
        self.formulation = problem.formulation
        self._cache: OrderedDict[bytes, object] = OrderedDict()
        self.propagations = 0

    def plan(self, x: NDArray) -> NDArray:
        return self.formulation.plan_of(np.asarray(x, dtype=float))

    def evaluation(self, x: NDArray):
        key = np.asarray(x, dtype=float).tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        evaluation = self.problem.evaluate(self.plan(x))
        self.propagations += 1
        self._cache[key] = evaluation
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return evaluation

    def fun(self, x: NDArray) -> float:
        return float(self.evaluation(x).total)

    def ineq(self, x: NDArray) -> NDArray:
        return self.evaluation(x).inequality


def port_problem(problem: PlanningProblem, rtol: float = RTOL, atol: float = ATOL) -> PortProblem:
    """The port of a closed-loop `PlanningProblem` (`assemble.planning_problem`): its
    formulation swapped for the straightforward propagation."""
    problem.formulation = PortFormulation(problem.formulation, rtol, atol)
    return PortProblem(problem)


def finite_difference_gradient(port: PortProblem, x: NDArray) -> tuple[NDArray, NDArray, float]:
    """What SLSQP computes per gradient without `jac`: forward differences (scipy's
    `approx_derivative`, '2-point', its default relative step) of the objective and of the
    inequalities, n_x + 1 propagations. Returns (gradient, Jacobian, seconds)."""
    from scipy.optimize._numdiff import approx_derivative

    begin = time.perf_counter()
    x = np.asarray(x, dtype=float)
    gradient = approx_derivative(port.fun, x, method="2-point")
    jacobian = approx_derivative(port.ineq, x, method="2-point")
    return gradient, jacobian, time.perf_counter() - begin


def solve_port(port: PortProblem, x0: NDArray, max_iterations: int) -> dict:
    """scipy SLSQP with finite-difference gradients from the plan x0 (n_ctrl, n), capped at
    max_iterations: the plan, status, counters and wall time."""
    start = time.perf_counter()
    x_start = port.formulation.decision_of(np.asarray(x0, dtype=float))
    iterations = [0]

    def callback(_xk: NDArray) -> None:
        iterations[0] += 1

    try:
        result = minimize(
            port.fun,
            x_start,
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": port.ineq}],
            callback=callback,
            options={"maxiter": max_iterations},
        )
    except SimulationError as error:
        return {
            "status": "failed",
            "message": f"the dynamics failed: {error}",
            "iterations": iterations[0],
            "propagations": port.propagations,
            "seconds": time.perf_counter() - start,
        }
    return {
        "status": {0: "converged", 9: "iteration-limit"}.get(int(result.status), "stopped"),
        "message": str(result.message),
        "iterations": int(result.nit),
        "propagations": port.propagations,
        "seconds": time.perf_counter() - start,
        "objective": float(result.fun),
        "control_points": port.plan(result.x),
    }
