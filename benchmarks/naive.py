"""The straightforward port that the benchmarks hold motionuq against.

What a direct translation of the paper's Matlab (ode45 per sample inside fmincon) looks
like in Python, written the obvious way and no worse:

- propagation: one `scipy.integrate.solve_ivp` call per collocation sample, each with its
  own right-hand side (one arm, `PlanarArm.state_derivative` on a batch of one), the
  torque B-spline evaluated by `scipy.interpolate.BSpline` inside every call, output at
  the task grid (`t_eval`); method and tolerances are an `Integration` (DEFAULT:
  solve_ivp's RK45 defaults; PORT: RK45 at rtol 1e-6, what the port optimises with;
  REFERENCE: DOP853 at rtol 1e-10);
- statistics: kinematics and wall / obstacle distances per sample
  (`motionuq.models.planar.kinematics`, `motionuq.models.planar.environment.Environment`),
  LSCM coefficients with motionuq's own fit matrix `built.gpc.fit.pseudo_inverse` (eq. 16),
  mean c_0 and std sqrt(sum_{j>=1} c_j^2);
- optimisation: scipy SLSQP on the raw control points [N m] with its own finite-difference
  gradients (no `jac`): the effort on the grid (eq. 5), mean - k std of every obstacle and
  wall distance after t = 0 (eqs. 23-24), the mean terminal state as equalities.

One courtesy the port gets that a literal translation would not have: the propagation
of the last `CACHE_SIZE` plans is memoised, so SLSQP's separate finite differences of
the objective, the inequalities and the equalities (which step to the same points) share
one propagation per point.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

from motionuq.errors import SimulationError
from motionuq.models.planar.dynamics import ArmParameters, PlanarArm
from motionuq.models.planar.kinematics import joint_positions
from motionuq.nlp.assemble import Built
from motionuq.planning.slsqp import FEASIBILITY_TOLERANCE

CACHE_SIZE = 64


@dataclass(frozen=True)
class Integration:
    """solve_ivp settings of the port: method, rtol, atol (scipy's names)."""

    method: str = "RK45"
    rtol: float = 1e-3  # solve_ivp's defaults (and ode45's: RelTol 1e-3, AbsTol 1e-6)
    atol: float = 1e-6

    def describe(self) -> str:
        return f"{self.method} rtol={self.rtol:g} atol={self.atol:g}"


DEFAULT = Integration()
# The port's integration. At the default tolerances the trajectory is off by ~0.06 rad
# and the finite-difference gradients are noisy (measured: SLSQP runs into its iteration
# cap at plans whose terminal state, in accurate dynamics, misses the target by up to
# 0.2 rad/s, though the port sees it met); at rtol 1e-6 it finds our optimum.
PORT = Integration("RK45", 1e-6, 1e-6)
REFERENCE = Integration("DOP853", 1e-10, 1e-12)


class NaivePropagation:
    """Per-sample solve_ivp propagation of torque plans for the problem's samples.

    deterministic: the nominal arm alone (one sample, std = 0); otherwise the n_cp
    collocation samples of `built.gpc`.
    """

    def __init__(
        self, built: Built, deterministic: bool = False, integration: Integration = DEFAULT
    ) -> None:
        self.built = built
        self.integration = integration
        uncertain = built.gpc is not None and not deterministic
        family = built.model.family  # the planar family (the naive port is planar)
        params, self.x0 = family.batch(built.gpc.theta) if uncertain else family.nominal()
        self.arms = [
            PlanarArm(
                ArmParameters(
                    **{f.name: getattr(params, f.name)[s : s + 1] for f in fields(params)}
                )
            )
            for s in range(params.n_samples)
        ]
        self.lengths = params.lengths  # (n_s, n)
        # c = A^# Q; the deterministic "fit" is the identity on the single sample.
        self.pseudo_inverse = built.gpc.fit.pseudo_inverse if uncertain else np.ones((1, 1))
        self.grid = built.grid
        self.environment = built.environment
        self.n_joints = family.n_joints

    @property
    def n_samples(self) -> int:
        return len(self.arms)

    def states(self, control_points: NDArray) -> NDArray:
        """Relative states [q, qd] (n_s, n_t, 2n) on the grid, one solve_ivp per sample."""
        spline = self.built.spline.spline(control_points)
        duration = float(self.grid[-1])
        out = np.empty((self.n_samples, len(self.grid), 2 * self.n_joints))
        for s, arm in enumerate(self.arms):

            def rhs(t: float, x: NDArray, arm: PlanarArm = arm) -> NDArray:
                return arm.state_derivative(x[None, :], spline(t)[None, :])[0]

            solution = solve_ivp(
                rhs,
                (0.0, duration),
                self.x0[s],
                method=self.integration.method,
                t_eval=self.grid,
                rtol=self.integration.rtol,
                atol=self.integration.atol,
            )
            if not solution.success:
                raise SimulationError(f"solve_ivp failed: {solution.message}", sample=s)
            out[s] = solution.y.T
        return out

    def statistics(self, states: NDArray) -> dict[str, tuple[NDArray, NDArray]]:
        """Mean and std (LSCM, eq. 16) of the states (n_t, 2n), tip (n_t, 2), wall
        distances (n_t, n) and obstacle distances (n_t, n, n_obs) of per-sample states."""
        joints = joint_positions(states[..., : self.n_joints], self.lengths[:, None, :])
        per_sample = {
            "states": states,
            "tip": joints[..., -1, :],
            "wall": self.environment.wall_distances(joints),
            "obstacles": self.environment.obstacle_distances(joints),
        }
        stats = {}
        for name, values in per_sample.items():
            coefficients = np.tensordot(self.pseudo_inverse, values, axes=(1, 0))
            stats[name] = (coefficients[0], np.sqrt(np.sum(coefficients[1:] ** 2, axis=0)))
        return stats

    def propagate(self, control_points: NDArray) -> dict[str, tuple[NDArray, NDArray]]:
        """One value-only uncertain propagation: states, then their statistics."""
        return self.statistics(self.states(control_points))


class TimeCapReached(Exception):
    """The port ran past its wall-clock cap (raised out of SLSQP's callbacks)."""


class PortProblem:
    """SLSQP's fun / ineq / eq of the port on flat control points x = P.ravel() [N m]."""

    def __init__(
        self,
        propagation: NaivePropagation,
        sigma_factor: float,
        q_target: NDArray,
        qd_target: NDArray,
        deadline: float = np.inf,
    ) -> None:
        self.propagation = propagation
        self.sigma_factor = float(sigma_factor)
        self.target = np.concatenate([q_target, qd_target])
        self.shape = (propagation.built.spline.n_ctrl, propagation.n_joints)
        self.deadline = deadline
        self._cache: OrderedDict[bytes, dict] = OrderedDict()
        self.propagations = 0

    def plan(self, x: NDArray) -> NDArray:
        return np.asarray(x, dtype=float).reshape(self.shape)

    def _stats(self, x: NDArray) -> dict:
        key = np.asarray(x, dtype=float).tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        if time.perf_counter() > self.deadline:
            raise TimeCapReached
        stats = self.propagation.propagate(self.plan(x))
        self.propagations += 1
        self._cache[key] = stats
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return stats

    def fun(self, x: NDArray) -> float:
        """Effort (eq. 5): sum over the grid of sum_i tau_i^2 [N^2 m^2]."""
        spline = self.propagation.built.spline.spline(self.plan(x))
        return float(np.sum(spline(self.propagation.grid) ** 2))

    def ineq(self, x: NDArray) -> NDArray:
        """mean - k std of every obstacle and wall distance at the grid times after 0."""
        stats = self._stats(x)
        parts = []
        for name in ("obstacles", "wall"):
            mean, std = stats[name]
            parts.append((mean - self.sigma_factor * std)[1:].ravel())
        return np.concatenate(parts)

    def eq(self, x: NDArray) -> NDArray:
        """Mean terminal state minus the target [rad, rad/s]."""
        mean, _ = self._stats(x)["states"]
        return mean[-1] - self.target


def solve_port(
    problem: PortProblem,
    x0: NDArray,
    lower: NDArray,
    upper: NDArray,
    max_iterations: int = 100,
    time_limit: float = 600.0,
) -> dict:
    """scipy SLSQP with finite-difference gradients from control points x0 (n_ctrl, n).

    Returns the plan, SLSQP's status and message, counters and the wall time; a run cut
    by the time cap returns the last iterate with status "time-cap".
    """
    start = time.perf_counter()
    problem.deadline = start + time_limit
    bounds = [
        (lo, hi) for _ in range(problem.shape[0]) for lo, hi in zip(lower, upper, strict=True)
    ]
    x_start = np.clip(np.asarray(x0, dtype=float), lower, upper).ravel()
    last = {"x": x_start, "iterations": 0}

    def callback(xk: NDArray) -> None:
        last["x"] = np.array(xk)
        last["iterations"] += 1

    try:
        result = minimize(
            problem.fun,
            x_start,
            method="SLSQP",
            bounds=bounds,
            constraints=[
                {"type": "ineq", "fun": problem.ineq},
                {"type": "eq", "fun": problem.eq},
            ],
            callback=callback,
            options={"maxiter": max_iterations},
        )
    except TimeCapReached:
        x, code, message = last["x"], None, f"stopped by the {time_limit:g} s time cap"
        iterations, nfev = last["iterations"], None
        status = "time-cap"
    except SimulationError as err:
        x, code, message = last["x"], None, f"the dynamics failed: {err}"
        iterations, nfev = last["iterations"], None
        status = "failed"
    else:
        x, code, message = result.x, int(result.status), str(result.message)
        iterations, nfev = int(result.nit), int(result.nfev)
        status = {0: "converged", 9: "iteration-limit"}.get(code, "stopped")
    seconds = time.perf_counter() - start
    x = np.clip(x, np.tile(lower, problem.shape[0]), np.tile(upper, problem.shape[0]))
    # Feasibility as the port itself sees it (its own integration), untimed.
    problem.deadline = np.inf
    try:
        own_violation = max(
            -float(np.min(problem.ineq(x))),
            float(np.max(np.abs(problem.eq(x)))) - FEASIBILITY_TOLERANCE,
        )
    except SimulationError:
        own_violation = float("nan")
    return {
        "control_points": problem.plan(x),
        "own_max_violation": own_violation,
        "status": status,
        "slsqp_status": code,
        "message": message,
        "iterations": iterations,
        "function_evaluations": nfev,
        "propagations": problem.propagations,
        "seconds": seconds,
        "hit_iteration_cap": code == 9,
        "hit_time_cap": status == "time-cap",
    }
