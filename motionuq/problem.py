"""The nonlinear programs (4) and (17): objective terms and constraints of a torque plan.

`PlanningProblem.evaluate(P, gradient)` runs ONE propagation of the collocation samples
(with forward sensitivities when a gradient is asked for) and returns every objective
term, every constraint and, on request, their exact derivatives with respect to the
control points P (n_ctrl, n_joints), flattened row-major (d = c * n_joints + j).

Statistics (eqs. 16, 21-23) come from the LSCM coefficients of each output: the mean is
c_0 and the std sqrt(sum_{j>=1} c_j^2) (SPEC's reading: the paper's std under (23) drops
the square). A deterministic problem is the same with one sample and std = 0.

Sign convention (one for everything): an inequality g >= 0 is satisfied; the violation
of g is max(0, -g).

Constraints, at every grid time after t = 0 (the initial pose is fixed by the problem,
not by the plan; it is checked when the problem is loaded):
- obstacle: for every link and circle, the signed distance d(t; xi) of the link to the
  circle, as `sigma`: mean(d) - k std(d) >= 0 (23)-(24) on the per-sample distance, or
  `worst-case`: min over a dense set of xi of the gPC surrogate of d >= 0 (22), the set
  holding the support's corners for bounded inputs, or the central `coverage` box;
- wall: the same statistic of the distance of every moving joint and the tip to the wall;
- terminal (equalities): mean(q(t_f)) = q_f, mean(qd(t_f)) = qd_f (exact in the
  deterministic problem, where the mean is the value).
Torque limits are bounds on the control points (see `motionuq.controls`).

Objective terms, each reported alone, weighted and summed:
- effort (5): sum over the grid of sum_i tau_i^2 [N^2 m^2];
- terminal_variance (20): sigma_x^2 + sigma_y^2 of the tip's terminal error [m^2];
- terminal_mean_error (19): || tip_ref - mean tip(t_f) || [m], tip_ref the tip at q_f
  with nominal parameters;
- power (18): sum over the grid of sum_i E|tau_i qd_i| [W], E by Gauss quadrature of the
  gPC surrogate of qd.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from motionuq.propagation import COMPLEX_STEP, Propagator, SampleOutputs
from motionuq.uq.basis import OrthonormalBasis
from motionuq.uq.lscm import LSCMFit

OBJECTIVE_TERMS = ("effort", "terminal_variance", "terminal_mean_error", "power")
_TINY_VARIANCE = 1e-28  # [units^2]; below it a std is taken as exactly 0 (no derivative)
MAX_POWER_POINTS = 4096  # largest point set of the power term's expectation (a power of 2)


@dataclass(frozen=True)
class GpcSetup:
    """The collocation behind an uncertain problem: basis, fit, samples in both variables.

    nodes (n_cp, n_p) standard points; theta (n_cp, n_p) the same in physical units.
    """

    basis: OrthonormalBasis
    fit: LSCMFit
    nodes: NDArray
    theta: NDArray
    paths: tuple[str, ...]


@dataclass(frozen=True)
class ConstraintSettings:
    """How statistics enter the constraints (see the module docstring)."""

    mode: str = "sigma"
    sigma_factor: float = 1.0
    terminal: str = "mean"
    worst_case_points: NDArray | None = None  # (n_set, n_p) standard points, worst-case mode
    margin: float = 0.0  # [m] subtracted from every geometric constraint (surrogate error)


@dataclass
class Evaluation:
    """Everything SLSQP and the reports need at one plan (physical units).

    terms: objective term -> value; total: the weighted sum; inequality (m,) >= 0 is
    feasible; equality (k,); *_gradient / *_jacobian: d/dP flattened (n_x,) / (m, n_x)
    when asked for, else None.
    """

    terms: dict[str, float]
    total: float
    inequality: NDArray
    equality: NDArray
    total_gradient: NDArray | None = None
    inequality_jacobian: NDArray | None = None
    equality_jacobian: NDArray | None = None
    outputs: SampleOutputs | None = field(default=None, repr=False)


def _split(z: NDArray, with_gradient: bool) -> tuple[NDArray, NDArray | None]:
    """(value, derivative) of a complex-step array whose direction axis is 0.

    value: z[0].real; derivative: Im(z) / h with the direction axis moved last.
    """
    if not with_gradient:
        return np.asarray(z).real, None
    return z[0].real, np.moveaxis(z.imag / COMPLEX_STEP, 0, -1)


class PlanningProblem:
    """Objective terms and constraints of plans for one problem.

    propagator: the collocation samples (n_cp arms; one for the deterministic problem);
    gpc: their LSCM fit (None: deterministic, the single sample is the mean); weights:
    term -> weight; q_target, qd_target (n,): terminal state; tip_target (2,): the tip at
    q_target for nominal parameters.
    """

    def __init__(
        self,
        propagator: Propagator,
        gpc: GpcSetup | None,
        weights: dict[str, float],
        constraints: ConstraintSettings,
        q_target: NDArray,
        qd_target: NDArray,
        tip_target: NDArray,
        power_points: NDArray | None = None,
    ) -> None:
        unknown = set(weights) - set(OBJECTIVE_TERMS)
        if unknown:
            raise ValueError(f"unknown objective terms {sorted(unknown)}; valid: {OBJECTIVE_TERMS}")
        self.propagator = propagator
        self.gpc = gpc
        self.weights = {k: float(v) for k, v in weights.items() if v}
        self.settings = constraints
        self.q_target = np.asarray(q_target, dtype=float)
        self.qd_target = np.asarray(qd_target, dtype=float)
        self.tip_target = np.asarray(tip_target, dtype=float)
        self.n_joints = propagator.n_joints
        self.n_x = propagator.torque.n_ctrl * self.n_joints
        self.grid_design = propagator.grid_design
        # Points of E|tau qd| of the power term: built on first use (`_power_rule`).
        self._power_points = power_points
        if gpc is not None and constraints.mode == "worst-case":
            if constraints.worst_case_points is None:
                raise ValueError("worst-case constraints need their standard points")
            self._worst_psi = gpc.basis.evaluate(constraints.worst_case_points)

    @cached_property
    def _power_rule(self) -> tuple[NDArray, NDArray]:
        """Basis matrix at the points and probability weights of E|tau qd| (power, eq. 18).

        The tensor Gauss rule with order + 4 points per variable while it has at most
        MAX_POWER_POINTS points, else MAX_POWER_POINTS scrambled Sobol points (fixed seed)
        through the inverse CDFs with equal weights: the tensor rule grows as
        (order + 4)^n_p (1.9 GB at n_p = 7, docs/scaling.md). Built on first use only.
        """
        from motionuq.uq.collocation import sobol_standard_points
        from motionuq.uq.quadrature import tensor_gauss

        basis = self.gpc.basis
        if self._power_points is not None:
            points = self._power_points
            weights = np.full(len(points), 1.0 / len(points))
        elif (basis.order + 4) ** basis.n_p <= MAX_POWER_POINTS:
            points, weights = tensor_gauss(basis.distribution, basis.order + 4)
        else:
            points = sobol_standard_points(basis, MAX_POWER_POINTS, np.random.default_rng(0))
            weights = np.full(len(points), 1.0 / len(points))
        return basis.evaluate(points), weights

    # ------------------------------------------------------------------ statistics
    def coefficients(self, values: NDArray) -> NDArray:
        """gPC coefficients (n_b, ...) of per-sample values (n_cp, ...) (eq. 16)."""
        if self.gpc is None:
            return values[None, 0]
        pinv = self.gpc.fit.pseudo_inverse
        flat = pinv @ values.reshape(values.shape[0], -1)
        return flat.reshape(pinv.shape[0], *values.shape[1:])

    @staticmethod
    def mean_std(coefficients: NDArray) -> tuple[NDArray, NDArray]:
        """Mean c_0 and std sqrt(sum_{j>=1} c_j^2) (complex-step safe, 0 below a floor)."""
        mean = coefficients[0]
        variance = np.sum(coefficients[1:] ** 2, axis=0)
        zero = variance.real <= _TINY_VARIANCE
        std = np.where(zero, 0.0, np.sqrt(np.where(zero, 1.0, variance)))
        return mean, std

    def statistic(self, values: NDArray) -> NDArray:
        """The constraint statistic of per-sample values (n_cp, [n_dir,] n_t, ...).

        Sigma mode: mean - k std (eq. 24); worst-case mode: the gPC surrogate's minimum
        over the worst-case point set. Before the margin; real unless values is complex.
        """
        coefficients = self.coefficients(values)
        if self.gpc is not None and self.settings.mode == "worst-case":
            # min over the point set: find the minimiser on the values (real, cheap), then
            # evaluate the surrogate there with its derivatives (Danskin: the derivative of
            # a min is the derivative at the minimiser, wherever that is unique).
            value = coefficients.real[:, 0] if np.iscomplexobj(coefficients) else coefficients
            surrogate = np.tensordot(self._worst_psi, value, axes=(1, 0))  # (n_set, n_t, ...)
            index = np.argmin(surrogate, axis=0)  # (n_t, ...)
            psi = self._worst_psi[index]  # (n_t, ..., n_b)
            if np.iscomplexobj(coefficients):
                return np.einsum("t...b,bdt...->dt...", psi, coefficients)
            return np.einsum("t...b,bt...->t...", psi, coefficients)
        mean, std = self.mean_std(coefficients)
        return mean - self.settings.sigma_factor * std

    def _power(
        self, control_points: NDArray, states: NDArray, with_gradient: bool
    ) -> tuple[float, NDArray | None]:
        """Expected absolute mechanical power summed over the grid, sum_t sum_i E|tau_i qd_i|."""
        n = self.n_joints
        torque = self.grid_design @ control_points  # (n_t, n)
        qd = states[..., n:]  # (n_cp, [n_dir,] n_t, n)
        if with_gradient:
            n_ctrl = control_points.shape[0]
            tangent = np.einsum("tc,jk->cjtk", self.grid_design, np.eye(n))
            torque = torque + 1j * COMPLEX_STEP * tangent.reshape(n_ctrl * n, *torque.shape)
        if self.gpc is None:
            samples, probabilities = qd, np.ones(1)
        else:
            psi, probabilities = self._power_rule
            samples = np.tensordot(psi, self.coefficients(qd), axes=(1, 0))
        power = samples * torque
        # |z| for a complex-step z: flip the sign where the value is negative (analytic
        # on either side; the kink at z = 0 has measure zero on the grid).
        absolute = np.where(power.real < 0.0, -power, power)
        expected = np.tensordot(probabilities, absolute, axes=(0, 0))  # ([n_dir,] n_t, n)
        total = np.sum(expected, axis=(-2, -1))
        value, derivative = _split(total, with_gradient)
        return float(value), derivative

    # ------------------------------------------------------------------ evaluation
    def evaluate(
        self, control_points: NDArray, with_gradient: bool = False, all_terms: bool = False
    ) -> Evaluation:
        """Objective terms and constraints of the plan P (n_ctrl, n) (see the module docstring)."""
        control_points = np.asarray(control_points, dtype=float)
        outputs = self.propagator.outputs(control_points, with_directions=with_gradient)
        # Per-sample arrays have the samples first and, with a gradient, the directions
        # second; a statistic (over the samples) then has the directions first.
        terms: dict[str, float] = {}
        grads: dict[str, NDArray] = {}

        torque = self.grid_design @ control_points
        terms["effort"] = float(np.sum(torque**2))
        grads["effort"] = (2.0 * self.grid_design.T @ torque).ravel()

        states = outputs.states  # (n_cp, [n_dir,] n_t, 2n)
        tip_final = outputs.joints[..., -1, -1, :]  # (n_cp, [n_dir,] 2)
        tip_coefficients = self.coefficients(tip_final)
        tip_mean = tip_coefficients[0]
        variance = np.sum(tip_coefficients[1:] ** 2, axis=(0, -1))
        terminal_error = self.tip_target - tip_mean
        mean_error = np.sqrt(np.sum(terminal_error**2, axis=-1))
        for name, z in (("terminal_variance", variance), ("terminal_mean_error", mean_error)):
            value, derivative = _split(z, with_gradient)
            terms[name] = float(value)
            if derivative is not None:
                grads[name] = derivative
        if "power" in self.weights or all_terms:
            terms["power"], grads["power"] = self._power(control_points, states, with_gradient)
        else:
            terms["power"] = float("nan")  # not needed by the objective: not computed

        total = sum(w * terms[k] for k, w in self.weights.items())

        # Constraints: (n_dir,) leading when with_gradient after the move below.
        pieces = []
        for values in (outputs.obstacles, outputs.wall):
            if values.size == 0:
                continue
            statistic = self.statistic(values)  # ([n_dir,] n_t, ...)
            if with_gradient:
                statistic = np.moveaxis(statistic, 0, -1)[1:]  # (n_t-1, ..., n_dir)
                pieces.append(statistic.reshape(-1, self.n_x))
            else:
                pieces.append(statistic[1:].reshape(-1))
        equalities = []
        if self.settings.terminal == "mean":
            final = self.coefficients(states[..., -1, :])[0]  # ([n_dir,] 2n)
            target = np.concatenate([self.q_target, self.qd_target])
            residual = final - target
            equalities.append(np.moveaxis(residual, 0, -1) if with_gradient else residual)

        def stack(parts: list[NDArray], width: int | None) -> NDArray:
            if not parts:
                return np.zeros((0, width)) if width else np.zeros(0)
            return np.concatenate(parts, axis=0)

        if with_gradient:
            ineq = stack(pieces, self.n_x)
            eq = stack(equalities, self.n_x)
            evaluation = Evaluation(
                terms=terms,
                total=float(total),
                inequality=ineq.real[:, 0] - self.settings.margin,
                equality=eq.real[:, 0],
                total_gradient=sum(w * grads[k] for k, w in self.weights.items()),
                inequality_jacobian=ineq.imag / COMPLEX_STEP,
                equality_jacobian=eq.imag / COMPLEX_STEP,
                outputs=outputs,
            )
        else:
            evaluation = Evaluation(
                terms=terms,
                total=float(total),
                inequality=stack(pieces, None) - self.settings.margin,
                equality=stack(equalities, None),
                outputs=outputs,
            )
        return evaluation
