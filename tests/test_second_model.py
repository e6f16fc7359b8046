"""A second arm model written against `motionuq.models.base` runs through simulate, solve
and certify: nothing above `motionuq.models` depends on the planar implementation.

The toy is a point-mass pendulum on a torsion spring, written here from scratch (numpy
only, no planar code): m l^2 qdd + b qd + k q + m g l cos(q) = tau, with q from the +x
axis and gravity along -y; its geometry points are the pivot and the bob, and its own
environment measures the bob's distance to circles. The planar model would give other
numbers for the same problem file (a rod's inertia, no spring), and the planar model's
classes are made to raise while these tests run, so any path that bypassed the interface
would fail. Truths: exact Gauss-Legendre quadrature of an independent solve_ivp of the toy
ODE for the statistics of `simulate`, and the toy ODE for the plan found by `solve`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pytest
from integration_bounds import (
    RICHARDSON_SAFETY,
    TIGHTER_RUN_FACTOR,
    halved_knots,
    richardson_error,
    stepping_rounding,
)
from scipy.integrate import solve_ivp

from motionuq import models
from motionuq.commands import workflows
from motionuq.dual import Dual
from motionuq.models.base import Clearances
from motionuq.models.planar.model import PlanarModel
from motionuq.output import hdf5

SPRING = 3.0  # [N m / rad]
DAMPING = 0.4  # [N m s / rad]

PROBLEM = """
name: pendulum
system:
  gravity: 9.81
  links: [{length: 0.8, mass: 0.0001}]
  payload_mass: 1.0
uncertainty:
  order: 6
  parameters: {payload_mass: {distribution: uniform, low: 0.8, high: 1.2}}
task: {duration: 1.0, q0: [0.0], qf: [0.9], time_points: 51}
controls: {control_points: 8, torque_limits: [-30, 30]}
environment:
  obstacles: [{shape: circle, center: [0.35, 0.75], radius: 0.12}]
solver: {max_iterations: 200}
"""


# ---------------------------------------------------------------------------- the toy model


class PendulumMotion:
    """States [q, qd] (n_s, n_t, 2, [n_dir]) and the pivot and bob positions, from the
    integrated y (n_t, n_s, 2, n_col)."""

    def __init__(self, y: np.ndarray, length: float) -> None:
        self.y = y
        self.length = length

    @cached_property
    def states(self) -> Dual:
        y = np.moveaxis(self.y, 1, 0)  # (n_s, n_t, 2, n_col)
        return Dual(y[..., 0], y[..., 1:] if y.shape[-1] > 1 else None)

    @cached_property
    def points(self) -> Dual:
        q = self.states.value[..., 0]
        value = np.zeros((*q.shape, 2, 2))
        value[..., 1, 0] = self.length * np.cos(q)
        value[..., 1, 1] = self.length * np.sin(q)
        if self.states.tangent is None:
            return Dual(value)
        dq = self.states.tangent[..., 0, :]  # (n_s, n_t, n_dir)
        tangent = np.zeros((*value.shape, dq.shape[-1]))
        tangent[..., 1, 0, :] = -self.length * np.sin(q)[..., None] * dq
        tangent[..., 1, 1, :] = self.length * np.cos(q)[..., None] * dq
        return Dual(value, tangent)

    @property
    def tip(self) -> Dual:
        return self.points[..., -1, :]


@dataclass(frozen=True)
class PendulumSystems:
    mass: np.ndarray  # (n_s,) [kg]
    length: float
    gravity: float
    x0: np.ndarray  # (n_s, 2)

    @property
    def n_samples(self) -> int:
        return len(self.mass)

    def _inertia(self) -> np.ndarray:
        return self.mass * self.length**2

    def state_derivative(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        q, qd = x[..., 0], x[..., 1]
        weight = self.mass * self.gravity * self.length
        tau = np.broadcast_to(tau, (*x.shape[:-1], 1))[..., 0]
        qdd = (tau - DAMPING * qd - SPRING * q - weight * np.cos(q)) / self._inertia()
        return np.stack([qd, qdd], axis=-1)

    def _with_tangents(self, y: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """d/dt of y (n_s, 2, n_col) under tau (1, n_col) and its tangents."""
        q, qd = y[:, 0, :], y[:, 1, :]
        weight = (self.mass * self.gravity * self.length)[:, None]
        inertia = self._inertia()[:, None]
        qdd = np.empty_like(q)
        qdd[:, 0] = (
            tau[:, 0] - DAMPING * qd[:, 0] - SPRING * q[:, 0] - weight[:, 0] * np.cos(q[:, 0])
        ) / inertia[:, 0]
        sin = np.sin(q[:, :1])
        qdd[:, 1:] = (
            tau[:, 1:] - DAMPING * qd[:, 1:] - SPRING * q[:, 1:] + weight * sin * q[:, 1:]
        ) / inertia
        return np.stack([qd, qdd], axis=1)

    def motion(self, integrator, torque: np.ndarray) -> PendulumMotion:
        y0 = np.zeros((self.n_samples, 2, torque.shape[-1]))
        y0[..., 0] = self.x0
        return PendulumMotion(integrator.integrate(self._with_tangents, y0, torque), self.length)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        weight = self.mass[:, None] * self.gravity * self.length
        inertia = self._inertia()[:, None]
        return inertia * qdd + DAMPING * qd + SPRING * q + weight * np.cos(q)

    def points(self, q: np.ndarray) -> np.ndarray:
        value = np.zeros((*q.shape[:-1], 2, 2))
        value[..., 1, 0] = self.length * np.cos(q[..., 0])
        value[..., 1, 1] = self.length * np.sin(q[..., 0])
        return value

    def tip(self, q: np.ndarray) -> np.ndarray:
        return self.points(q)[..., -1, :]


@dataclass(frozen=True)
class PendulumModel:
    mass: float
    length: float
    gravity: float
    q0: np.ndarray
    qd0: np.ndarray
    uncertain_paths: tuple[str, ...] = ("payload_mass",)
    n_joints: int = 1
    n_dim: int = 2

    @property
    def reach(self) -> float:
        return self.length

    def tip_at(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q)
        return self.length * np.stack([np.cos(q[..., 0]), np.sin(q[..., 0])], axis=-1)

    def systems(self, theta: np.ndarray) -> PendulumSystems:
        theta = np.atleast_2d(theta)
        x0 = np.tile(np.concatenate([self.q0, self.qd0]), (len(theta), 1))
        return PendulumSystems(theta[:, 0].copy(), self.length, self.gravity, x0)

    def nominal(self) -> PendulumSystems:
        return self.systems(np.array([[self.mass]]))


@dataclass(frozen=True)
class BobEnvironment:
    """Circles; the bob (the last point) must keep its distance to each."""

    centers: np.ndarray  # (n_obs, 2)
    radii: np.ndarray

    n_obstacles = property(lambda self: len(self.radii))
    has_wall = property(lambda self: False)

    def clearances(self, points: Dual) -> Clearances:
        bob = points.value[:, :, -1, :]  # (n_s, n_t, 2)
        gap = bob[:, :, None, :] - self.centers  # (n_s, n_t, n_obs, 2)
        norm = np.sqrt(np.sum(gap**2, axis=-1))
        distance = (norm - self.radii)[:, :, None, :]  # one body: (n_s, n_t, 1, n_obs)
        wall = np.zeros((*bob.shape[:2], 0))
        if points.tangent is None:
            return Clearances(Dual(wall), Dual(distance))
        dbob = points.tangent[:, :, -1]  # (n_s, n_t, 2, n_dir)
        unit = gap / norm[..., None]
        ddist = np.einsum("stox,stxd->stod", unit, dbob)[:, :, None]
        return Clearances(
            Dual(wall, np.zeros((*wall.shape, dbob.shape[-1]))), Dual(distance, ddist)
        )


def _pendulum_kind() -> models.ModelKind:
    def model(problem) -> PendulumModel:
        return PendulumModel(
            mass=float(problem.system.payload_mass),
            length=float(problem.system.links[0].length),
            gravity=float(problem.system.gravity),
            q0=np.array(problem.task.q0, dtype=float),
            qd0=np.array(problem.task.qd0, dtype=float),
        )

    def environment(problem) -> BobEnvironment:
        obstacles = problem.environment.obstacles
        return BobEnvironment(
            np.array([o.center for o in obstacles], dtype=float).reshape(-1, 2),
            np.array([o.radius for o in obstacles], dtype=float),
        )

    def parse_path(path: str) -> PendulumPath:
        if path != "payload_mass":
            raise ValueError(f"not a parameter path of the pendulum: {path!r}")
        return PendulumPath("payload_mass")

    def pose_clearances(system, environment_section, q) -> Clearances:
        bob = 0.8 * np.array([np.cos(q[0]), np.sin(q[0])])
        env = BobEnvironment(
            np.array([o.center for o in environment_section.obstacles], float).reshape(-1, 2),
            np.array([o.radius for o in environment_section.obstacles], float),
        )
        points = np.stack([np.zeros(2), bob])[None, None]  # (1, 1, 2, 2)
        clear = env.clearances(Dual(points))
        return Clearances(Dual(np.zeros(0)), Dual(clear.obstacles.value[0, 0]))

    return models.ModelKind(
        model=model,
        environment=environment,
        parse_path=parse_path,
        pose_clearances=pose_clearances,
    )


@dataclass(frozen=True)
class PendulumPath:
    """The pendulum's one uncertain parameter path (its bob's mass)."""

    key: str
    index: int | None = None
    is_link: bool = False


@pytest.fixture
def pendulum_kind(monkeypatch, tmp_path) -> Path:
    """The toy registered under the problem's kind; the planar model made unusable."""
    monkeypatch.setitem(models.MODEL_KINDS, "planar-serial", _pendulum_kind())

    def refuse(*args, **kwargs):
        raise AssertionError("the planar model was used behind the interface's back")

    monkeypatch.setattr(PlanarModel, "systems", refuse)
    monkeypatch.setattr(PlanarModel, "nominal", refuse)
    path = tmp_path / "pendulum.yaml"
    path.write_text(PROBLEM)
    return path


# ---------------------------------------------------------------------------- truths


def _toy_final_states(
    control_points: np.ndarray, knots: np.ndarray, masses: np.ndarray, rtol: float = 1e-11
):
    """q, qd at t_f of the toy ODE (solve_ivp DOP853 at rtol) for each mass."""
    from scipy.interpolate import BSpline

    torque = BSpline(knots, control_points[:, 0], 3)
    length, gravity = 0.8, 9.81
    out = []
    for m in masses:

        def rhs(t, x, m=m):
            q, qd = x
            tau = torque(t)
            qdd = (tau - DAMPING * qd - SPRING * q - m * gravity * length * np.cos(q)) / (
                m * length**2
            )
            return [qd, qdd]

        solution = solve_ivp(
            rhs, (0.0, 1.0), [0.0, 0.0], method="DOP853", rtol=rtol, atol=rtol / 10
        )
        out.append(solution.y[:, -1])
    return np.array(out)  # (n_m, 2)


def _gauss_statistics(control_points, knots, points: int, rtol: float = 1e-12):
    """Mean, std (2,) of [q, qd](t_f) over mass ~ U[0.8, 1.2] by the `points`-point
    Gauss-Legendre rule, and the final states at its nodes (points, 2)."""
    nodes, weights = np.polynomial.legendre.leggauss(points)
    final = _toy_final_states(control_points, knots, 1.0 + 0.2 * nodes, rtol=rtol)
    weights = weights / 2.0
    mean = weights @ final
    return mean, np.sqrt(weights @ (final - mean) ** 2), final


REFERENCE_POINTS = 24


def _exact_statistics(control_points, knots) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std of [q, qd](t_f) over mass ~ U[0.8, 1.2]: 24-point Gauss-Legendre of
    solve_ivp at rtol 1e-12."""
    mean, std, _ = _gauss_statistics(control_points, knots, REFERENCE_POINTS)
    return mean, std


def _reference_and_truncation_bounds(control_points, knots, order: int):
    """The reference mean and std (2,) of [q, qd](t_f) (as _exact_statistics), and bounds
    (2,) on |record - reference| of each but for the fixed-step integration: the
    reference's own error and the expansion's truncation.

    - solve_ivp: 2 |its rtol-1e-11 twin - it| at the nodes (tests/integration_bounds.
      tighter_run_error), carried into a mean or a std by at most its size (weights
      summing to one; a std is a weighted 2-norm);
    - the 24-point rule: 2 |it - the 12-point rule| (a rule of twice the points has at
      most 1/1.5 of the error: Gauss rules converge spectrally for this smooth map);
    - the order-`order` fit: 1-D gauss collocation at factor 3 is the discrete projection
      onto the orthonormal Legendre psi_k (the 3 (order + 1)-point rule integrates
      psi_j psi_k exactly), so its coefficients are exact to the aliasing of degrees
      >= 5 (order + 1) and its variance lacks T^2 = sum_(k > order) c_k^2: the std is
      low by T^2 / (std_fit + std) <= T^2 / std. c_k from the 24-point rule up to degree
      23 (x2 for the rest); the aliasing, and any degree the rules miss, is held at the
      sum of |c_k| from degree 12 to 23 (x2), far above the degrees >= 35 that alias.
    """
    mean, std, final = _gauss_statistics(control_points, knots, REFERENCE_POINTS)
    _, _, looser = _gauss_statistics(control_points, knots, REFERENCE_POINTS, rtol=1e-11)
    solve = TIGHTER_RUN_FACTOR * np.max(np.abs(looser - final), axis=0)
    mean_12, std_12, _ = _gauss_statistics(control_points, knots, 12)
    rule_mean = TIGHTER_RUN_FACTOR * np.abs(mean - mean_12)
    rule_std = TIGHTER_RUN_FACTOR * np.abs(std - std_12)
    nodes, weights = np.polynomial.legendre.leggauss(REFERENCE_POINTS)
    degrees = np.arange(REFERENCE_POINTS)
    psi = np.stack(
        [np.sqrt(2 * k + 1) * np.polynomial.legendre.Legendre.basis(k)(nodes) for k in degrees]
    )
    coefficients = (psi * weights / 2) @ final  # (k, 2), orthonormal basis
    missed = 2 * np.sum(np.abs(coefficients[12:]), axis=0)
    tail = 2 * np.sum(coefficients[order + 1 :] ** 2, axis=0)
    return mean, std, solve + rule_mean + missed, solve + rule_std + tail / std + missed


def _fixed_step_error(control_points, knots) -> float:
    """Bound on the product's fixed-step error at t_f (DOP853, steps <= duration / 200
    ending on the grid and the spline's knots) over the mass range: step doubling on the
    toy's own right-hand side at the reference's Gauss masses (tests/integration_bounds)."""
    from scipy.interpolate import BSpline

    from motionuq.models.integrate import FixedStepIntegrator

    nodes, _ = np.polynomial.legendre.leggauss(REFERENCE_POINTS)
    toy = PendulumSystems(1.0 + 0.2 * nodes, 0.8, 9.81, np.zeros((REFERENCE_POINTS, 2)))
    torque = BSpline(knots, control_points[:, 0], 3)
    grid = np.linspace(0.0, 1.0, 51)
    coarse = FixedStepIntegrator(grid, np.unique(knots), "dop853", 1.0 / 200)
    fine = FixedStepIntegrator(grid, halved_knots(coarse.nodes), "dop853", None)
    runs = [
        run.integrate(toy.state_derivative, toy.x0, torque(run.stage_times)[..., None])[-1]
        for run in (coarse, fine)
    ]
    truncation = richardson_error(*runs, coarse.tableau.order)
    scale = float(np.max(np.abs(runs[0])))
    return RICHARDSON_SAFETY * truncation + stepping_rounding(
        scale, coarse.n_steps, coarse.tableau.n_stages
    )


# ---------------------------------------------------------------------------- tests


def test_simulate_runs_the_toy_model_through_the_interface(pendulum_kind, tmp_path) -> None:
    out = workflows.simulate(pendulum_kind, tmp_path / "sim", monte_carlo_samples=400)
    record = out.record
    # Order 6 in one smooth input: the record's moments are off by the fixed-step
    # integration (carried into a mean or a std by at most its size), the expansion's
    # truncation and the reference's own error (_reference_and_truncation_bounds). The
    # planar rod model would differ at the 1e-1 level.
    integration = _fixed_step_error(record.control_points, record.knots)
    mean, std, mean_other, std_other = _reference_and_truncation_bounds(
        record.control_points, record.knots, 6
    )
    mean_bound, std_bound = integration + mean_other, integration + std_other
    got_mean = [record.q_mean[-1, 0], record.qd_mean[-1, 0]]
    got_std = [record.q_std[-1, 0], record.qd_std[-1, 0]]
    assert np.all(np.abs(np.subtract(got_mean, mean)) <= mean_bound), (got_mean, mean, mean_bound)
    assert np.all(np.abs(np.subtract(got_std, std)) <= std_bound), (got_std, std, std_bound)
    # The Monte Carlo check (true dynamics = the toy's state_derivative) agrees.
    assert record.sections["monte_carlo"]["tip_mean_max_error_in_se"] < 4.0
    assert out.result_path.exists() and out.figures


def test_solve_and_certify_the_toy_model(pendulum_kind, tmp_path) -> None:
    out = workflows.solve(pendulum_kind, tmp_path / "solve")
    record = out.record
    assert record.status == "converged", record.message
    assert out.ok and out.result_path.exists()
    # The terminal condition holds on the toy's own dynamics: mean q(t_f) = q_f = 0.9.
    mean, _ = _exact_statistics(record.control_points, record.knots)
    np.testing.assert_allclose(mean, [0.9, 0.0], rtol=0, atol=1e-5)
    # The obstacle constraint (mean - std of the bob's clearance) holds on the grid.
    assert record.constraints["min_obstacle_statistic"] >= -1e-6
    result = workflows.certify_result(out.result_path, samples=50)
    assert result.systems >= 50
    assert hdf5.read_plan(out.result_path).sections["certify"]["systems"] == result.systems
