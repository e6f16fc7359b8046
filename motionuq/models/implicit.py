"""A linearly implicit (Rosenbrock W-method) fixed-step integrator for the PD closed loop.

Why: a joint PD loop is stiff only in its velocity-dependent terms. The damping kd + b
acts through M(q)^-1 and reaches 1,356 1/s where the Panda's shoulder is singular, so an
explicit method's step is set by that mode's stability (RK4 at 0.8 of its limit: 1.63 ms),
not by the smooth motion. As MuJoCo's `implicitfast` and Drake's implicit PD do, this
scheme treats the loop's linear feedback and damping terms implicitly.

The scheme. The closed loop (`motionuq.models.base.JointFeedback`) is

    q' = v,    M(q) v' = u(t) - phi(q, v) - D v - Kp q,    D = diag(b + kd), Kp = diag(kp),

phi the Coriolis, centrifugal and gravity terms. A W-method with s stages on x = [q, v]
takes the step

    (I - h gamma T_i) k_i = f(t_n + c_i h, X_i) + h T_i g_i,   X_i = x_n + h sum_{j<i} alpha_ij k_j,
    g_i = sum_{j<i} gamma_ij k_j,    x_{n+1} = x_n + h sum_i b_i k_i,

with T_i = [[0, I], [-M(q_i)^-1 Kp, -M(q_i)^-1 D]] the Jacobian of the feedback and damping
terms at the stage's joint angles q_i. Its velocity block solves in closed form: with
w_i = v_i + h gv_i and p_i = q_i + h gq_i + h gamma w_i,

    kv_i = (M(q_i) + A)^-1 (u_i - phi(q_i, v_i) - D w_i - Kp p_i),   kq_i = w_i + h gamma kv_i,
    A = h gamma D + (h gamma)^2 Kp,                                             (1)

that is, one forward-dynamics call (Pinocchio's ABA, or the planar kernel's Cholesky solve)
with the constant diagonal A added to the mass matrix as an armature: no Newton iteration,
no extra factorisation. A is the same for every state and every decision, so the step is
a smooth function of the state and drive with the exact derivative

    d kv_i = dABA/dq dq_i + dABA/dv dv_i + (M + A)^-1 (du_i - D dw_i - Kp dp_i),

which the model integrates along every decision direction with the same factorisation
(Pinocchio's ddq_dq, ddq_dv and Minv of the armatured model): the tangents are the exact
derivatives of the discrete map (tests/test_implicit.py holds them to finite differences).

The drive is time-dependent, and its stiff part Kp q_ref + Kd qd_ref moves the fast
mode's equilibrium: a W-method that ignores df/dt there loses an order on stiff problems
(y' = lambda (y - r(t)) + r'(t): first order with an error constant that does not shrink
as lambda grows). So T has a time column too, M(q_i)^-1 (Kp qd_ref + Kd qdd_ref)(t_i),
the stiff part of df/dt at the step's start t_n (the same for every stage, as T's other
columns would be in a W-method: taken at the stage time, ROS34PW2 drops to second order
on y' = -(y - sin t) + cos t), which enters the stage as h gamma_i times it (gamma_i =
gamma + sum_j gamma_ij): the model receives the stage drive

    u_i = drive(t_n + c_i h) + h gamma_i (Kp qd_ref + Kd qdd_ref)(t_n)             (2)

(`LinearlyImplicitIntegrator.rate_weights`, `motionuq.nlp.closedloop`), which is linear
in the path, so its tangents are too. With it the scalar test problem is second order
uniformly in lambda (tests/test_implicit.py).

The tableaus (`W_TABLEAUS`): ROS34PW2 (Rang, Angermann 2005, BIT 45; the closed loop's,
DEFAULT_W_METHOD): four stages, third order for any T, L-stable, stiffly accurate; and
ROS2 (Verwer, Spee, Blom, Hundsdorfer 1999, SIAM J. Sci. Comput. 20): two stages, second
order, L-stable, kept for comparison (on the Panda at 1.25 ms it still misses the rates by
5e-5 rad/s: second order is too coarse for a path with 18 rad/s^2 of acceleration). T_i
changes with the stage (it must: the ABA of (1) runs at q_i), by O(h); on stiff problems
both keep at least second order (tests/test_implicit.py), ROS34PW2 with error constants
~1e2 smaller on the test problem.

The step (`accurate_step`): set by accuracy, not stiffness, from the smoothest part of the
problem the closed loop cannot change: the reference path is a spline whose knot interval
dt_knot the planner chooses, and the loop follows it: STEPS_PER_KNOT steps per knot
interval, at most the problem's max_step. One more place sets the step: the start. Every
arm but the nominal one starts on the path with a drive that is not its own (the path
starts with its largest acceleration, 18 rad/s^2 on the Panda's optimum), which excites
the loop's mid-fast modes (|lambda| h ~ 1..10 at the regular step); so the steps from t = 0
grow geometrically, by GRADING_RATIO, from the step over 2^GRADED_START until they reach
it (a span of ~10 steps, ~35 more steps). Measured on the Panda (benchmarks/urdf.py, 15
robots, 2 s, kp 100 / kd 20 on the large joints, 337 steps of at most 7.1 ms, graded start):
the joint rates within 1.7e-5 rad/s of DOP853 at rtol 1e-10 on the deterministic optimum
(without the graded start 8.9e-5, all at t = 0.04 s; RK4 at 1.63 ms: 2.0e-5), six times
inside the replay rule's 1e-4, which every plan record checks again on the true dynamics
(`motionuq.planning.record`). The knot rule knows the path, not the arm: on the upright
three-link arm of configs/examples/ (tests/test_upright.py's reduced closed loop) the same
7.1 ms steps leave the rates 1.7e-4 rad/s off (80 per knot interval: 2.9e-5), and the
replay rule makes that plan `inaccurate`. So `accurate_step` is only where the step rule
starts: `motionuq.nlp.steprule` fixes the step of a solve by step doubling on the
problem's own systems along the solve's start (the upright loop: 961 steps, replayed
within 7.7e-6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motionuq.models.integrate import FixedStepIntegrator, step_nodes

DEFAULT_W_METHOD = "ros34pw2"
"""The W-method of the closed loop (`W_TABLEAUS`)."""
GRADED_START = 6
"""Halvings of the first step toward t = 0 (`LinearlyImplicitIntegrator`; module docstring)."""
GRADING_RATIO = 1.1
"""Growth of the graded steps at the start (`LinearlyImplicitIntegrator`)."""
STEPS_PER_KNOT = 40
"""Steps per knot interval of the reference path (`accurate_step`; module docstring)."""


@dataclass(frozen=True)
class WTableau:
    """A Rosenbrock W-method: alpha (s, s) and gamma_off (s, s) strictly lower triangular
    (the stage state's and the stage Jacobian terms' weights), the diagonal gamma, the
    weights b (s,) and the order."""

    alpha: NDArray
    gamma_off: NDArray
    gamma: float
    b: NDArray
    order: int

    @property
    def n_stages(self) -> int:
        return len(self.b)

    @property
    def c(self) -> NDArray:
        """Stage times as fractions of the step (s,): the rows of alpha summed."""
        return self.alpha.sum(axis=1)


_GAMMA_ROS2 = 1.0 + 1.0 / math.sqrt(2.0)

W_TABLEAUS: dict[str, WTableau] = {
    "ros2": WTableau(
        alpha=np.array([[0.0, 0.0], [1.0, 0.0]]),
        gamma_off=np.array([[0.0, 0.0], [-2.0 * _GAMMA_ROS2, 0.0]]),
        gamma=_GAMMA_ROS2,
        b=np.array([0.5, 0.5]),
        order=2,
    ),
    # ROS34PW2 (Rang, Angermann 2005, BIT 45): third order for any T, L-stable, stiffly
    # accurate (b is alpha's and gamma's last row).
    "ros34pw2": WTableau(
        alpha=np.array([
            [0.0, 0.0, 0.0, 0.0],
            [8.7173304301691801e-01, 0.0, 0.0, 0.0],
            [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]),
        gamma_off=np.array([
            [0.0, 0.0, 0.0, 0.0],
            [-8.7173304301691801e-01, 0.0, 0.0, 0.0],
            [-9.0338057013044082e-01, 5.4180672388095326e-02, 0.0, 0.0],
            [2.4212380706095346e-01, -1.2232505839045147e00, 5.4526025533510214e-01, 0.0],
        ]),
        gamma=4.3586652150845900e-01,
        b=np.array([2.4212380706095346e-01, -1.2232505839045147e00, 1.5452602553351020e00,
                    4.3586652150845900e-01]),
        order=3,
    ),
}


def w_stability_function(tableau: WTableau, z: complex) -> complex:
    """R(z) of the W-method on y' = lambda y with T = lambda, z = h lambda: the stages
    k_i = (z y_i + z sum_j gamma_ij k_j) / (1 - gamma z) with y_i = 1 + sum_j alpha_ij k_j
    (h k written k), R = 1 + sum_i b_i k_i."""
    s = tableau.n_stages
    k = np.zeros(s, dtype=complex)
    for i in range(s):
        stage = 1.0 + tableau.alpha[i, :i] @ k[:i]
        k[i] = (z * stage + z * (tableau.gamma_off[i, :i] @ k[:i])) / (1.0 - tableau.gamma * z)
    return complex(1.0 + tableau.b @ k)


def accurate_step(breakpoints: NDArray, duration: float, max_step: float | None) -> float:
    """The step [s]: the shortest knot interval of the reference path's spline (its
    breakpoints [s], the ends included or not) over STEPS_PER_KNOT, at most max_step."""
    knots = np.unique(np.concatenate([[0.0, duration], np.asarray(breakpoints, float)]))
    knots = knots[(knots >= 0.0) & (knots <= duration)]
    gaps = np.diff(knots)
    gaps = gaps[gaps > 1e-9 * duration]
    step = float(gaps.min()) / STEPS_PER_KNOT
    return step if max_step is None else min(step, float(max_step))


class LinearlyImplicitIntegrator:
    """The W-method's steps on the grid merged with the breakpoints (`step_nodes`), each
    at most max_step, and its stage times; the models run the scheme (module docstring),
    a model without it raises TypeError.

    Shapes as `FixedStepIntegrator`: nodes (n_steps + 1,), steps (n_steps,), stage_times
    (n_steps, n_stages) [s], grid_index (n_t,)."""

    def __init__(
        self,
        grid: NDArray,
        breakpoints: NDArray | None = None,
        method: str = "ros2",
        max_step: float | None = None,
        graded_start: int = 0,
    ) -> None:
        if method not in W_TABLEAUS:
            raise ValueError(f"unknown W-method {method!r}; valid: {sorted(W_TABLEAUS)}")
        self.tableau = W_TABLEAUS[method]
        self.method = method
        self.grid = np.asarray(grid, dtype=float)
        nodes, _ = step_nodes(
            self.grid, np.empty(0) if breakpoints is None else breakpoints, max_step
        )
        if graded_start > 0 and len(nodes) > 1:
            kept, _ = step_nodes(
                self.grid, np.empty(0) if breakpoints is None else breakpoints, None
            )
            nodes = _graded(nodes, kept, graded_start)
        self.nodes = nodes
        self.grid_index = np.clip(np.searchsorted(nodes, self.grid), 0, len(nodes) - 1)
        self.steps = np.diff(self.nodes)
        self.stage_times = self.nodes[:-1, None] + self.steps[:, None] * self.tableau.c[None, :]

    @property
    def n_steps(self) -> int:
        return len(self.steps)

    @property
    def rate_weights(self) -> NDArray:
        """h gamma_i (n_steps, n_stages) [s], gamma_i = gamma + sum_j gamma_ij: the weights of
        the drive's time derivative in the stage drives (module docstring, eq. 2)."""
        tableau = self.tableau
        return self.steps[:, None] * (tableau.gamma + tableau.gamma_off.sum(axis=1))[None, :]

    def integrate(self, *args, **kwargs):
        raise TypeError(
            "the linearly implicit closed-loop integrator needs the model's own stepper "
            "(the URDF and planar models have one)"
        )

    def raise_non_finite(self, out: NDArray) -> None:
        """`FixedStepIntegrator.raise_non_finite` on this grid."""
        FixedStepIntegrator.raise_non_finite(self, out)  # type: ignore[arg-type]


def _graded(nodes: NDArray, kept: NDArray, halvings: int) -> NDArray:
    """The step nodes (m,) with the steps from nodes[0] growing geometrically, by
    GRADING_RATIO a step, from the largest step over 2^halvings until they reach it (a
    span of about largest / (GRADING_RATIO - 1)): the graded nodes replace the regular
    ones inside the span; the grid times and knots there (kept) stay nodes."""
    largest = float(np.diff(nodes).max())
    sizes = [largest * 2.0**-halvings]
    while sizes[-1] * GRADING_RATIO < largest:
        sizes.append(sizes[-1] * GRADING_RATIO)
    graded = nodes[0] + np.cumsum(sizes)
    end = graded[-1]
    if end >= nodes[-1]:
        return nodes
    inside = kept[(kept > nodes[0]) & (kept < end)]
    return np.unique(np.concatenate([nodes[(nodes <= nodes[0]) | (nodes >= end)], graded,
                                     inside]))  # fmt: skip


def is_linearly_implicit(integrator: object) -> bool:
    """Whether a model must run the W-method of `LinearlyImplicitIntegrator`."""
    return isinstance(integrator, LinearlyImplicitIntegrator)
