"""The nonlinear programs (4) and (17): objective terms and constraints of a torque plan.

`PlanningProblem.evaluate(P, gradient)` runs ONE propagation of the collocation samples
(with forward sensitivities when a gradient is asked for) and returns every objective
term, every constraint and, on request, their exact derivatives with respect to the
control points P (n_ctrl, n_joints), flattened row-major (d = c * n_joints + j).

Statistics (eqs. 16, 21-23) come from the LSCM coefficients of each output: the mean is
c_0 and the std sqrt(sum_{j>=1} c_j^2) (SPEC's reading: the paper's std under (23) drops
the square). A deterministic problem is the same with one sample and std = 0.

Derivatives come from the propagation's real (value, tangent) pairs: a statistic s(c),
c = A# y (A# the LSCM pseudo-inverse, y the per-sample values), has ds = g . dy with one
adjoint vector g = A#^T ds/dc over the samples per output, so no tangent is fitted.

Sign convention (one for everything): an inequality g >= 0 is satisfied; the violation
of g is max(0, -g).

Constraints, at every grid time after t = 0 (the initial pose is fixed by the problem,
not by the plan; it is checked when the problem is loaded):
- obstacle: for every link and circle, the signed distance d(t; xi) of the link to the
  circle, as `sigma`: mean(d) - k std(d) >= 0 (23)-(24) on the per-sample distance, or
  `worst-case`: min over a dense set of xi of the gPC surrogate of d >= 0 (22), the set
  holding the support's corners for bounded inputs, or the central `coverage` box;
- wall: the same statistic of the distance of every moving joint and the tip to the wall;
- chance (`constraints.mode: chance`, probability p): ONE inequality for all obstacle and
  wall constraints over the whole task, -CVaR_p(L) >= 0 with L(xi) = max over constraints
  and times of -d(t; xi), the largest violation of a system, evaluated on the gPC
  surrogate at M quasi-random points (CHANCE_POINTS in `motionuq.nlp.assemble`):
  CVaR_p(L) is the mean of the ceil((1 - p) M) largest L. CVaR_p(L) <= 0 implies
  VaR_p(L) <= 0, i.e. P(every constraint holds over the task) >= p on the surrogate, so
  the approximation is conservative (its bias: it demands the mean of the worst (1 - p)
  tail be feasible, not only its edge). Its gradient is the mean of the tail's gradients,
  each at its own worst constraint and time (Danskin), in adjoint form;
- terminal (equalities): mean(q(t_f)) = q_f, mean(qd(t_f)) = qd_f (exact in the
  deterministic problem, where the mean is the value);
- terminal std (optional, `ConstraintSettings.max_terminal_std` = eps [m]): ONE inequality
  eps - sqrt(terminal_variance) >= 0, the norm of the terminal tip-error std
  ||(sigma_x, sigma_y[, sigma_z])|| at most eps (the epsilon-constraint Pareto sweep),
  the last row of the inequalities and without the geometric margin; gradient
  -d(terminal_variance) / (2 sqrt(terminal_variance)), 0 where the variance is 0.
Torque limits are bounds on the control points (see `motionuq.nlp.splines`).

A joint-path plan (the inverse formulation, `motionuq.nlp.inverse`, and the closed-loop
one, `motionuq.nlp.closedloop`): its end
conditions hold exactly, so there are no terminal equalities; the torques tau(t; xi) are
per-sample outputs, so the torque limits are statistical inequality rows at every grid
time, after the geometric rows and before the terminal std row, without the margin:
stat(tau - low) >= 0 and stat(high - tau) >= 0 with stat the constraint statistic
(`statistic_with_tangent`: mean - k std in sigma and chance mode, the surrogate's minimum
over the worst-case set in worst-case mode), only for finite limits
(`Evaluation.torque_rows` says where they are).

Joint limits (the model's `joint_limits`: a URDF's position and velocity limits of the
planned joints; none for a planar arm). A planned joint path (the inverse and closed-loop
formulations: `joint_limits_on_hull`) keeps them as linear rows on the path's convex
hull (`motionuq.nlp.joint_path`), exact at every instant of [0, t_f], not only at grid
times: P_c - lower and upper - P_c for the position control points c = 1 ... n_ctrl - 2,
V_i + v_max and v_max - V_i for the rate's control points i = 1 ... n_ctrl - 3 (P_0 = q0,
P_{n-1} = qf, V_0 = qd0 and V_{n-2} = qdf are checked when the problem is loaded; P_1
and P_{n-2} are constants fixed by the end conditions, rows with a zero gradient), each
block control-point-major (row c * n_finite + j), their Jacobian constant. Sufficient
but conservative: the curve may stay inside while a control point is outside. Where the
states are not the path (open loop; closed loop: the tracked motion, uncertain;
`joint_limits_on_grid`), after the hull rows and at every grid time after t = 0, the
statistic of q - lower, upper - q [rad], qd + v_max and v_max - qd [rad/s] (the same
statistics as the torque rows: mean - k std in sigma and chance mode, the surrogate's
minimum in worst-case mode); where the formulation gives the states on certify's check
grid (`SampleOutputs.limit_states`: the closed loop), the statistic at every check time
and row t the smallest over the check times of (t_{t-1}, t_t] (`_joint_rows`). Both only
for finite limits, after the torque rows, without the geometric margin but with their own
(`ConstraintSettings.joint_margin`, certify-and-tighten); `Evaluation.joint_rows` says
where they are. Inequality rows, in order: geometric (with the margin), torque limits,
joint limits, the terminal std bound.

Objective terms, each reported alone, weighted and summed:
- effort (5): sum over the grid of sum_i tau_i^2 [N^2 m^2]; in the inverse formulation
  E[sum_t sum_i tau_i^2] = sum over the grid of sum_i (mean^2 + variance), the sum of the
  squares of every gPC coefficient of tau (the power term is not available there);
- terminal_variance (20): sigma_x^2 + sigma_y^2 (+ sigma_z^2 for a spatial robot: the
  trace of the covariance) of the tip's terminal error [m^2];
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

from motionuq.dual import Dual
from motionuq.models.base import JointLimits
from motionuq.nlp.formulation import Formulation, SampleOutputs, SampleTangents
from motionuq.uq.basis import OrthonormalBasis
from motionuq.uq.lscm import LSCMFit

OBJECTIVE_TERMS = ("effort", "terminal_variance", "terminal_mean_error", "power")
_TINY_VARIANCE = 1e-28  # [units^2]; below it a std is taken as exactly 0 (no derivative)
MAX_POWER_POINTS = 4096  # largest point set of the power term's expectation (a power of 2)
# [rad, rad/s] how far inside a joint limit the hull rows hold a moved control point: a
# plan is `converged` with its rows met to FEASIBILITY_TOLERANCE (1e-6, planning/slsqp.py),
# and certify counts an excess from RESOLUTION (1e-9) on, so the slack exceeds their sum;
# far below any effort it costs (measured rows are met to 7e-10).
HULL_SLACK = 2e-6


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
    probability: float = 0.99  # chance mode: the share of systems that must keep every constraint
    chance_points: NDArray | None = None  # (M, n_p) standard points, chance mode
    margin: float = 0.0  # [m] subtracted from every geometric constraint (surrogate error)
    torque_margin: float = 0.0  # [N m] subtracted from every torque-limit row (the same)
    joint_margin: float = 0.0  # [rad, rad/s] subtracted from every joint-limit row (the same)
    max_terminal_std: float | None = None  # [m] eps of the row eps - ||terminal std|| >= 0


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
    outputs: SampleOutputs | SampleTangents | None = field(default=None, repr=False)
    torque_rows: slice | None = None  # the torque-limit rows of inequality [N m] (inverse)
    joint_rows: slice | None = None  # the joint-limit rows of inequality [rad, rad/s]
    # The geometric rows of inequality [m] (obstacles, wall or the chance row): the first
    # ones, before the torque, joint-limit and terminal std rows (None: every row).
    geometric_rows: slice | None = None


class PlanningProblem:
    """Objective terms and constraints of plans for one problem.

    formulation: what the plan means and its propagation through the collocation samples
    (n_cp arms; one for the deterministic problem);
    gpc: their LSCM fit (None: deterministic, the single sample is the mean); weights:
    term -> weight; q_target, qd_target (n,): terminal state; tip_target (n_dim,): the tip
    at q_target for nominal parameters; torque_limits (low, high) (n,) [N m] (statistical
    rows of a joint-path plan); joint_limits: the joints' position and velocity limits
    (rows of every plan; None: none).
    """

    def __init__(
        self,
        formulation: Formulation,
        gpc: GpcSetup | None,
        weights: dict[str, float],
        constraints: ConstraintSettings,
        q_target: NDArray,
        qd_target: NDArray,
        tip_target: NDArray,
        power_points: NDArray | None = None,
        torque_limits: tuple[NDArray, NDArray] | None = None,
        joint_limits: JointLimits | None = None,
    ) -> None:
        unknown = set(weights) - set(OBJECTIVE_TERMS)
        if unknown:
            raise ValueError(f"unknown objective terms {sorted(unknown)}; valid: {OBJECTIVE_TERMS}")
        self.formulation = formulation
        # A joint-path plan (inverse or closed-loop): torques per sample, ends held exactly.
        self.path_plan = formulation.plans_path
        if self.path_plan and "power" in {k for k, v in weights.items() if v}:
            raise ValueError("the power term is not available for joint-path plans")
        n = formulation.n_joints
        if torque_limits is None:
            torque_limits = (np.full(n, -np.inf), np.full(n, np.inf))
        self.torque_limits = tuple(np.asarray(v, dtype=float) for v in torque_limits)
        if joint_limits is not None and joint_limits.n_joints != n:
            raise ValueError(f"joint limits for {joint_limits.n_joints} joints, the plan has {n}")
        self.joint_limits = joint_limits
        # The limits as the path's convex-hull rows (exact at every instant: a joint path),
        # and as statistical rows on the grid (the states, where they are not the path).
        self.hull_limits = joint_limits is not None and bool(
            getattr(formulation, "joint_limits_on_hull", False)
        )
        self.grid_limits = joint_limits is not None and bool(
            getattr(formulation, "joint_limits_on_grid", True)
        )
        self.gpc = gpc
        self.weights = {k: float(v) for k, v in weights.items() if v}
        self.settings = constraints
        self.q_target = np.asarray(q_target, dtype=float)
        self.qd_target = np.asarray(qd_target, dtype=float)
        self.tip_target = np.asarray(tip_target, dtype=float)
        self.n_joints = formulation.n_joints
        self.n_x = formulation.n_directions
        self.grid_design = formulation.grid_design
        # Points of E|tau qd| of the power term: built on first use (`_power_rule`).
        self._power_points = power_points
        if gpc is not None and constraints.mode == "worst-case":
            if constraints.worst_case_points is None:
                raise ValueError("worst-case constraints need their standard points")
            self._worst_psi = gpc.basis.evaluate(constraints.worst_case_points)
        if gpc is not None and constraints.mode == "chance":
            if constraints.chance_points is None:
                raise ValueError("chance constraints need their standard points")
            self._chance_psi = gpc.basis.evaluate(constraints.chance_points)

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
    @cached_property
    def _fit_matrix(self) -> NDArray:
        """A# (n_b, n_cp), coefficients = A# @ per-sample values (eq. 16); (1, 1) identity
        for the deterministic problem."""
        return self.gpc.fit.pseudo_inverse if self.gpc is not None else np.ones((1, 1))

    @property
    def _worst_case(self) -> bool:
        return self.gpc is not None and self.settings.mode == "worst-case"

    @property
    def _chance(self) -> bool:
        return self.gpc is not None and self.settings.mode == "chance"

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

    def _minimiser_basis(self, coefficients: NDArray) -> NDArray:
        """The basis (n_t, ..., n_b) at the minimiser xi* over the worst-case point set of
        each output's surrogate; coefficients (n_b, [n_dir,] n_t, ...), found on the values."""
        value = coefficients.real[:, 0] if np.iscomplexobj(coefficients) else coefficients
        surrogate = np.tensordot(self._worst_psi, value, axes=(1, 0))  # (n_set, n_t, ...)
        return self._worst_psi[np.argmin(surrogate, axis=0)]

    def statistic(self, values: NDArray) -> NDArray:
        """The constraint statistic of per-sample values (n_cp, [n_dir,] n_t, ...).

        Sigma mode: mean - k std (eq. 24); worst-case mode: the gPC surrogate's minimum
        over the worst-case point set (eq. 22). Before the margin; real unless values is
        complex (complex-step form, directions second: the result has them first).
        """
        coefficients = self.coefficients(values)
        if self._chance and not np.iscomplexobj(coefficients):
            # For reports: each output's own (1 - p) lower quantile over the surrogate
            # points (the constraint itself is the joint CVaR row, `_chance_row`).
            surrogate = np.tensordot(self._chance_psi, coefficients, axes=(1, 0))
            return np.quantile(surrogate, 1.0 - self.settings.probability, axis=0)
        if self._worst_case:
            # Danskin: the derivative of a min is the derivative at the minimiser, wherever
            # that is unique.
            psi = self._minimiser_basis(coefficients)
            if np.iscomplexobj(coefficients):
                return np.einsum("t...b,bdt...->dt...", psi, coefficients)
            return np.einsum("t...b,bt...->t...", psi, coefficients)
        mean, std = self.mean_std(coefficients)
        return mean - self.settings.sigma_factor * std

    def statistic_with_tangent(self, values: Dual) -> Dual:
        """The constraint statistic (n_t, ...) of per-sample values (n_cp, n_t, ...) with its
        tangent (n_t, ..., n_dir) from theirs (n_cp, n_t, ..., n_dir), in adjoint form.

        d statistic = sum_s g_s dy_s with g = A#_0 - (k / std) sum_{j>=1} c_j A#_j in sigma
        mode (eq. 24; g = A#_0 where std = 0) and g = A#^T psi(xi*) in worst-case mode
        (eq. 22, at the minimiser): n_cp (n_b + n_dir) operations per output where fitting
        every tangent costs n_b n_cp n_dir. The value is `statistic(values.value)`.
        """
        coefficients = self.coefficients(values.value)
        fit = self._fit_matrix
        if self._worst_case:
            psi = self._minimiser_basis(coefficients)
            statistic = np.einsum("t...b,bt...->t...", psi, coefficients)
            adjoint = psi @ fit  # (n_t, ..., n_cp)
        else:
            k = self.settings.sigma_factor
            mean, std = self.mean_std(coefficients)
            statistic = mean - k * std
            positive = std > 0.0
            inverse = np.where(positive, 1.0 / np.where(positive, std, 1.0), 0.0)
            spread = np.tensordot(coefficients[1:], fit[1:], axes=(0, 0))  # (n_t, ..., n_cp)
            adjoint = fit[0] - (k * inverse)[..., None] * spread
        n_cp, n_dir = fit.shape[1], values.tangent.shape[-1]
        tangent = np.einsum(
            "ms,smd->md",
            adjoint.reshape(-1, n_cp),
            values.tangent.reshape(n_cp, -1, n_dir),
        )
        return Dual(statistic, tangent.reshape(*statistic.shape, n_dir))

    # ------------------------------------------------------------------ objective terms
    def _terminal_terms(self, tip: Dual) -> dict[str, tuple[float, NDArray | None]]:
        """terminal_variance (20) [m^2] and terminal_mean_error (19) [m] of the per-sample
        tip at t_f (n_cp, n_dim), each with its gradient (n_x,) when tip has tangents. The
        variance is the trace of the terminal error's covariance: the sum over every basis
        term j >= 1 and every workspace dimension of c_j^2."""
        coefficients = self.coefficients(tip.value)  # (n_b, n_dim)
        variance = np.sum(coefficients[1:] ** 2, axis=(0, -1))
        terminal_error = self.tip_target - coefficients[0]
        mean_error = np.sqrt(np.sum(terminal_error**2, axis=-1))
        if tip.tangent is None:
            return {
                "terminal_variance": (float(variance), None),
                "terminal_mean_error": (float(mean_error), None),
            }
        tangents = self.coefficients(tip.tangent)  # (n_b, n_dim, n_dir)
        d_variance = 2.0 * np.tensordot(coefficients[1:], tangents[1:], axes=([0, 1], [0, 1]))
        if mean_error > 0.0:
            d_mean_error = -(terminal_error @ tangents[0]) / mean_error
        else:
            d_mean_error = np.zeros(tangents.shape[-1])
        return {
            "terminal_variance": (float(variance), d_variance),
            "terminal_mean_error": (float(mean_error), d_mean_error),
        }

    def _power(self, control_points: NDArray, states: Dual) -> tuple[float, NDArray | None]:
        """Expected absolute mechanical power summed over the grid, sum_t sum_i E|tau_i qd_i|
        (eq. 18) [W], with its gradient (n_x,) when the per-sample states (n_cp, n_t, 2n)
        have tangents.

        E is a weighted sum over the points of `_power_rule` of the gPC surrogate of qd;
        d|z| = sign(z) dz (the kink at z = 0 has measure zero on the grid) with
        dz = qd dtau + tau dqd, the qd part by the adjoint over the samples.
        """
        torque = self.grid_design @ control_points  # (n_t, n)
        qd = states[..., self.n_joints :]
        if self.gpc is None:
            psi, probabilities = np.ones((1, 1)), np.ones(1)
            samples = qd.value
        else:
            psi, probabilities = self._power_rule
            samples = np.tensordot(psi, self.coefficients(qd.value), axes=(1, 0))
        power = samples * torque  # (n_points, n_t, n)
        absolute = np.where(power < 0.0, -power, power)
        expected = np.tensordot(probabilities, absolute, axes=(0, 0))  # (n_t, n)
        total = float(np.sum(expected, axis=(-2, -1)))
        if qd.tangent is None:
            return total, None
        weights = probabilities[:, None, None]
        weighted_sign = np.where(power < 0.0, -weights, weights)  # (n_points, n_t, n)
        # Through the torque: d tau_ti / d P_cj = B_tc delta_ij (B the grid design matrix).
        along_torque = self.grid_design.T @ np.sum(weighted_sign * samples, axis=0)
        # Through qd: sum_s g_sti dqd_sti with g = tau * A#^T psi^T (w sign).
        basis_weights = np.tensordot(psi, weighted_sign, axes=(0, 0))  # (n_b, n_t, n)
        adjoint = np.tensordot(self._fit_matrix, basis_weights, axes=(0, 0)) * torque
        along_qd = np.einsum("sti,stid->d", adjoint, qd.tangent)
        return total, along_torque.ravel() + along_qd

    def _expected_effort(self, torque: Dual) -> tuple[float, NDArray | None]:
        """E[sum_t sum_i tau_i^2] [N^2 m^2] of the per-sample torques (n_cp, n_t, n) (the
        inverse formulation): sum over times and joints of mean^2 + variance, i.e. of every
        squared gPC coefficient; gradient 2 sum_b c_b dc_b with dc = A# dtau (adjoint)."""
        coefficients = self.coefficients(torque.value)  # (n_b, n_t, n)
        value = float(np.sum(coefficients**2))
        if torque.tangent is None:
            return value, None
        adjoint = 2.0 * np.tensordot(self._fit_matrix, coefficients, axes=(0, 0))
        return value, np.einsum("sti,stid->d", adjoint, torque.tangent)

    def torque_row_scale(self) -> NDArray:
        """A typical size [N m] of every torque-limit row (the joint's larger finite limit
        magnitude, else 1), in the order of `_torque_rows`; for scaling."""
        low, high = self.torque_limits
        size = np.fmax(np.where(np.isfinite(low), np.abs(low), np.nan),
                       np.where(np.isfinite(high), np.abs(high), np.nan))
        size = np.where(np.isfinite(size) & (size > 0), size, 1.0)
        n_t = len(self.formulation.grid)
        blocks = [np.tile(size[np.isfinite(b)], n_t) for b in (low, high)]
        return np.concatenate(blocks)

    def _torque_rows(self, torque: Dual) -> Dual:
        """Statistical torque limits (inverse formulation) at every grid time, (m,) [N m]
        with the Jacobian (m, n_x) when torque (n_cp, n_t, n) has tangents: the statistic
        (`statistic_with_tangent`) of tau - low (mean - k std >= low in sigma mode, the
        surrogate's minimum over the worst-case set in worst-case mode), then of high - tau;
        only the joints with a finite limit. Chance mode takes the sigma rows (as
        `statistic_with_tangent` does)."""
        low, high = self.torque_limits
        blocks = [(np.flatnonzero(np.isfinite(bound)), sign, bound)
                  for sign, bound in ((1.0, low), (-1.0, high))]  # fmt: skip
        return self._limit_rows(torque, blocks)

    def _limit_rows(
        self, quantity: Dual, blocks: list[tuple[NDArray, float, NDArray]], pool: int = 1
    ) -> Dual:
        """The statistic (`statistic_with_tangent`) of sign * (quantity[..., columns] -
        bound[finite]) for every block (columns (k,) the finite entries of bound, sign,
        bound) of a per-sample quantity (n_cp, n_t, m) [with tangents (..., n_dir)], block
        after block, each time-major: (rows,) with the Jacobian (rows, n_x) when quantity
        has tangents. Blocks without a column are left out. pool > 1: one row per pool
        consecutive times (n_t a multiple of pool), the smallest of their statistics, with
        its tangent (Danskin, as the worst-case minimum)."""
        values, jacobians = [], []
        for columns, sign, bound in blocks:
            if not columns.size:
                continue
            finite = bound[np.isfinite(bound)]
            value = sign * (quantity.value[..., columns] - finite)
            if quantity.tangent is None:
                tangent = np.zeros((*value.shape, 1))  # a placeholder direction
            else:
                tangent = sign * quantity.tangent[..., columns, :]
            statistic = self.statistic_with_tangent(Dual(value, tangent))
            if pool > 1:
                statistic = _pool_minimum(statistic, pool)
            values.append(statistic.value.reshape(-1))
            jacobians.append(statistic.tangent.reshape(values[-1].size, -1))
        if not values:
            return Dual(np.zeros(0),
                        None if quantity.tangent is None else np.zeros((0, self.n_x)))  # fmt: skip
        value = np.concatenate(values)
        if quantity.tangent is None:
            return Dual(value)
        return Dual(value, np.concatenate(jacobians, axis=0))

    def _joint_bounds(self) -> list[tuple[int, float, NDArray]]:
        """The joint-limit blocks in row order: (state offset 0 for q or n for qd, sign,
        bound (n,)), each row sign * (x - bound) >= 0 where the bound is finite."""
        limits = self.joint_limits
        if limits is None:
            return []
        n = self.n_joints
        return [(0, 1.0, limits.lower), (0, -1.0, limits.upper),
                (n, 1.0, -limits.velocity), (n, -1.0, limits.velocity)]  # fmt: skip

    def joint_row_scale(self) -> NDArray:
        """A typical size of every joint-limit row, in row order (the hull rows, then the
        grid rows): 1 rad for the position rows, the joint's velocity limit [rad/s] for the
        velocity rows; for scaling."""
        blocks = []
        for hull in [True] * self.hull_limits + [False] * self.grid_limits:
            for offset, _, bound in self._joint_bounds():
                finite = np.isfinite(bound)
                size = np.abs(bound[finite]) if offset else np.ones(int(finite.sum()))
                count = self._joint_row_count(offset, hull)
                blocks.append(np.tile(np.where(size > 0, size, 1.0), count))
        return np.concatenate(blocks) if blocks else np.zeros(0)

    def _joint_row_count(self, offset: int, hull: bool) -> int:
        """How many control points (hull rows) or times (grid rows) a joint-limit block of
        the position (offset 0) or rate (offset n) has per joint."""
        if not hull:
            return len(self.formulation.grid) - 1  # the times after t = 0
        n_ctrl = self.formulation.spline.n_ctrl
        return n_ctrl - 3 if offset else n_ctrl - 2

    def _hull_rows(self, control_points: NDArray, with_gradient: bool) -> Dual:
        """The joint limits on the path's convex hull (module docstring), (m,) [rad,
        rad/s] with the constant Jacobian (m, n_x) when asked for: sign * (P_c - bound)
        over c = 1 ... n_ctrl - 2, then sign * (V_i - bound) over i = 1 ... n_ctrl - 3,
        blocks in `_joint_bounds` order, only finite limits."""
        path = self.formulation.joint_path
        hull = path.hull(control_points)  # P (n_ctrl, n), V (n_ctrl - 1, n)
        values, jacobians = [], []
        for offset, sign, bound in self._joint_bounds():
            columns = np.flatnonzero(np.isfinite(bound))
            if not columns.size:
                continue
            which = 1 if offset else 0
            inner = hull[which][1:-1, columns]  # (k, n_finite)
            tangent = path.hull_tangents[which][1:-1, columns]  # (k, n_finite, n_x)
            # HULL_SLACK (and the joint margin) inside the limit where the plan moves the
            # point: SLSQP meets a row to its feasibility only, and certify counts an excess
            # from RESOLUTION on. The points the boundary conditions fix (no tangent) keep the
            # limit itself: no plan can move them.
            moved = np.any(tangent != 0.0, axis=-1).reshape(-1)
            inside = HULL_SLACK + self.settings.joint_margin
            values.append((sign * (inner - bound[columns])).reshape(-1) - inside * moved)
            if with_gradient:
                jacobians.append(sign * tangent.reshape(-1, self.n_x))
        value = np.concatenate(values) if values else np.zeros(0)
        if not with_gradient:
            return Dual(value)
        return Dual(value, _stack(jacobians, self.n_x))

    def _joint_rows(self, states: Dual, limit_states: Dual | None = None) -> Dual:
        """Statistical joint limits at every grid time after t = 0, (m,) [rad, rad/s] with
        the Jacobian (m, n_x) when the per-sample states (n_cp, n_t, 2n) have tangents: the
        statistic (`statistic_with_tangent`) of q - lower, upper - q, qd + v_max, v_max -
        qd, each block time-major (row t * n_finite + j), only finite limits. Chance mode
        takes the sigma rows (as `statistic_with_tangent` does). With the states on the
        check grid (limit_states (n_cp, n_f, 2n), n_f - 1 = F (n_t - 1): the closed loop's
        tracked motion), the statistic at every check time after t = 0 and row t the
        smallest over the F check times of (t_{t-1}, t_t]: the same rows, none of the
        check grid's times left out."""
        if limit_states is not None:
            states = limit_states
        after_start = Dual(states.value[:, 1:],
                           None if states.tangent is None else states.tangent[:, 1:])  # fmt: skip
        pool = (states.value.shape[1] - 1) // (len(self.formulation.grid) - 1)
        blocks = [(offset + np.flatnonzero(np.isfinite(bound)), sign, bound)
                  for offset, sign, bound in self._joint_bounds()]  # fmt: skip
        return self._limit_rows(after_start, blocks, pool)

    # ------------------------------------------------------------------ constraints
    def _constraint_rows(self, values: Dual) -> Dual:
        """The constraint statistic of per-sample values (n_cp, n_t, ...) at every grid time
        after t = 0, flattened (m,), with its Jacobian (m, n_x) when values has tangents."""
        if values.tangent is None:
            return Dual(self.statistic(values.value)[1:].reshape(-1))
        statistic = self.statistic_with_tangent(values)
        return Dual(statistic.value[1:].reshape(-1), statistic.tangent[1:].reshape(-1, self.n_x))

    def _chance_row(self, groups: list[Dual]) -> Dual:
        """The chance constraint -CVaR_p(L) (1,) [m] of the per-sample distances of every
        group (n_cp, n_t, ...) at the grid times after t = 0, with its Jacobian (1, n_x)
        when they have tangents (see the module docstring)."""
        n_cp = self._fit_matrix.shape[1]
        values = np.concatenate([g.value[:, 1:].reshape(n_cp, -1) for g in groups], axis=1)
        coefficients = self._fit_matrix @ values  # (n_b, m)
        surrogate = self._chance_psi @ coefficients  # (M, m): distances of M systems
        n_points = surrogate.shape[0]
        worst = np.argmin(surrogate, axis=1)  # each system's worst constraint and time
        loss = -surrogate[np.arange(n_points), worst]  # (M,) its largest violation
        n_tail = max(1, int(np.ceil((1.0 - self.settings.probability) * n_points - 1e-9)))
        tail = np.argpartition(loss, n_points - n_tail)[n_points - n_tail :]
        value = np.array([-np.mean(loss[tail])])
        if any(g.tangent is None for g in groups):
            return Dual(value)
        tangents = np.concatenate(
            [g.tangent[:, 1:].reshape(n_cp, -1, self.n_x) for g in groups], axis=1
        )  # (n_cp, m, n_x)
        # d value = (1 / n_tail) sum over the tail of psi(xi_m) A# dy[:, j_m]: one adjoint
        # vector over the samples per tail system, at its own worst constraint j_m.
        adjoint = (self._chance_psi[tail] @ self._fit_matrix) / n_tail  # (n_tail, n_cp)
        gradient = np.einsum("ms,smd->d", adjoint, tangents[:, worst[tail], :])
        return Dual(value, gradient[None, :])

    def _terminal_std_row(self, variance: float, d_variance: NDArray | None) -> Dual:
        """eps - sqrt(terminal_variance) (1,) [m] with its Jacobian (1, n_x) when the
        variance's gradient d_variance (n_x,) is given (module docstring)."""
        eps = float(self.settings.max_terminal_std)
        std = float(np.sqrt(variance)) if variance > _TINY_VARIANCE else 0.0
        value = np.array([eps - std])
        if d_variance is None:
            return Dual(value)
        if std > 0.0:
            gradient = -np.asarray(d_variance, dtype=float) / (2.0 * std)
        else:
            gradient = np.zeros(self.n_x)
        return Dual(value, gradient[None, :])

    def _terminal_residual(self, final: Dual) -> Dual:
        """mean(x(t_f)) - [q_f, qd_f] (2n,) [rad, rad/s] of the per-sample final states
        (n_cp, 2n), with its Jacobian (2n, n_x) when final has tangents."""
        target = np.concatenate([self.q_target, self.qd_target])
        residual = self.coefficients(final.value)[0] - target
        if final.tangent is None:
            return Dual(residual)
        return Dual(residual, np.tensordot(self._fit_matrix[0], final.tangent, axes=(0, 0)))

    # ------------------------------------------------------------------ evaluation
    def evaluate(
        self, control_points: NDArray, with_gradient: bool = False, all_terms: bool = False
    ) -> Evaluation:
        """Objective terms and constraints of the plan P (n_ctrl, n) (see the module docstring)."""
        control_points = np.asarray(control_points, dtype=float)
        outputs = self.formulation.outputs(control_points, with_directions=with_gradient)
        # Per-sample (value, tangent) pairs, tangents None without a gradient.
        if with_gradient:
            states, tip = outputs.states_dual, outputs.tip_dual
            wall, obstacles = outputs.wall_dual, outputs.obstacles_dual
        else:
            states, tip = Dual(outputs.states), Dual(outputs.tip)
            wall, obstacles = Dual(outputs.wall), Dual(outputs.obstacles)
        terms: dict[str, float] = {}
        grads: dict[str, NDArray | None] = {}

        if self.path_plan:
            torque_samples = outputs.torque_dual if with_gradient else Dual(outputs.torque)
            terms["effort"], grads["effort"] = self._expected_effort(torque_samples)
        else:
            torque = self.grid_design @ control_points
            terms["effort"] = float(np.sum(torque**2))
            grads["effort"] = (2.0 * self.grid_design.T @ torque).ravel()
        for name, (value, gradient) in self._terminal_terms(tip[:, -1]).items():
            terms[name], grads[name] = value, gradient
        if ("power" in self.weights or all_terms) and not self.path_plan:
            terms["power"], grads["power"] = self._power(control_points, states)
        else:
            terms["power"] = float("nan")  # not needed by the objective: not computed
        total = float(sum(w * terms[k] for k, w in self.weights.items()))

        groups = [v for v in (obstacles, wall) if v.value.size]
        if self._chance and groups:
            rows = [self._chance_row(groups)]
        else:
            rows = [self._constraint_rows(v) for v in groups]
        if self.settings.terminal == "mean" and not self.path_plan:
            equalities = [self._terminal_residual(states[:, -1])]
        else:
            equalities = []
        inequality = np.concatenate([r.value for r in rows]) if rows else np.zeros(0)
        inequality = inequality - self.settings.margin
        geometric_rows = slice(0, inequality.size)
        torque_rows = None
        if self.path_plan:
            # After the margin: torque limits are not geometric constraints.
            row = self._torque_rows(torque_samples)
            row = Dual(row.value - self.settings.torque_margin, row.tangent)
            if row.value.size:
                torque_rows = slice(inequality.size, inequality.size + row.value.size)
                rows.append(row)
                inequality = np.concatenate([inequality, row.value])
        joint_rows = None
        if self.joint_limits is not None:
            # After the margin, with their own: joint limits are not geometric constraints.
            parts = []
            if self.hull_limits:
                parts.append(self._hull_rows(control_points, with_gradient))  # margin inside
            if self.grid_limits:
                limit_states = (outputs.limit_states_dual if with_gradient
                                else outputs.limit_states)  # fmt: skip
                if limit_states is not None and not with_gradient:
                    limit_states = Dual(limit_states)
                grid = self._joint_rows(states, limit_states)
                parts.append(Dual(grid.value - self.settings.joint_margin, grid.tangent))
            row = _concatenate(parts, self.n_x, with_gradient)
            if row.value.size:
                joint_rows = slice(inequality.size, inequality.size + row.value.size)
                rows.append(row)
                inequality = np.concatenate([inequality, row.value])
        if self.settings.max_terminal_std is not None:
            # After the margin: the terminal std bound is not a geometric constraint.
            row = self._terminal_std_row(terms["terminal_variance"], grads["terminal_variance"])
            rows.append(row)
            inequality = np.concatenate([inequality, row.value])
        equality = np.concatenate([e.value for e in equalities]) if equalities else np.zeros(0)
        evaluation = Evaluation(
            terms=terms,
            total=total,
            inequality=inequality,
            equality=equality,
            outputs=outputs,
            torque_rows=torque_rows,
            joint_rows=joint_rows,
            geometric_rows=geometric_rows,
        )
        if with_gradient:
            evaluation.total_gradient = sum(w * grads[k] for k, w in self.weights.items())
            evaluation.inequality_jacobian = _stack([r.tangent for r in rows], self.n_x)
            evaluation.equality_jacobian = _stack([e.tangent for e in equalities], self.n_x)
        return evaluation


def _pool_minimum(statistic: Dual, pool: int) -> Dual:
    """The smallest of every pool consecutive times of a statistic (n_t, k) with its
    tangent (n_t, k, n_dir): (n_t / pool, k) and (n_t / pool, k, n_dir), the tangent the
    minimiser's (Danskin)."""
    value = statistic.value.reshape(-1, pool, *statistic.value.shape[1:])
    tangent = statistic.tangent.reshape(*value.shape, statistic.tangent.shape[-1])
    where = np.argmin(value, axis=1)[:, None]
    smallest = np.take_along_axis(value, where, axis=1)[:, 0]
    return Dual(smallest, np.take_along_axis(tangent, where[..., None], axis=1)[:, 0])


def _stack(jacobians: list[NDArray], n_x: int) -> NDArray:
    """Row blocks (m_i, n_x) stacked, (0, n_x) for none."""
    return np.concatenate(jacobians, axis=0) if jacobians else np.zeros((0, n_x))


def _concatenate(parts: list[Dual], n_x: int, with_gradient: bool) -> Dual:
    """Row blocks (m_i,) one after the other, with their Jacobians (m_i, n_x) stacked when
    asked for and every block has one."""
    value = np.concatenate([part.value for part in parts]) if parts else np.zeros(0)
    if not with_gradient or any(part.tangent is None for part in parts):
        return Dual(value)
    return Dual(value, _stack([part.tangent for part in parts], n_x))
