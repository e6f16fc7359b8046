"""The planned joint path of the inverse and closed-loop formulations: a clamped B-spline
whose four end control points are fixed by the end conditions.

The decision spline is the joint path q(t) = sum_c B_c(t) P_c, P (n_ctrl, n_joints) [rad]
on the same clamped B-spline (`motionuq.nlp.splines.ClampedSpline`). For a clamped spline
of degree p with knots t_0 = ... = t_p = 0 and t_{n_ctrl} = ... = t_{n_ctrl+p} = t_f,

    q(0)  = P_0,            qd(0)  = p (P_1 - P_0) / (t_{p+1} - t_1),
    q(t_f) = P_{n-1},       qd(t_f) = p (P_{n-1} - P_{n-2}) / (t_{n+p-1} - t_{n-1})

(n = n_ctrl; the derivative of a B-spline is the B-spline of degree p - 1 on the inner
knots with control points p (P_{i+1} - P_i) / (t_{i+p+1} - t_{i+1}), and a clamped spline
takes its first and last control point at the ends). So the first two and the last two
control points are fixed by (q0, qd0) and (qf, qdf): the end conditions hold exactly for
every plan, and only the n_ctrl - 4 interior control points are decision variables
(n_dir = (n_ctrl - 4) n_joints, d = c * n_joints + j over the interior rows c).

A plan is still the full control points (n_ctrl, n_joints) (the result file's /solution);
`decision_of` and `plan_of` map it to and from the decision vector x (n_dir,).

The convex hull (`JointPath.hull`): B_c(t) >= 0 and sum_c B_c(t) = 1, so q(t) lies in the
convex hull of the P_c at every t in [0, t_f], and qd(t), the spline of degree p - 1 with
control points V_i = p (P_{i+1} - P_i) / (t_{i+p+1} - t_{i+1}) (i = 0 ... n - 2), in that
of the V_i. Bounds on P and V therefore bound the path and its rate at every instant, not
only on a grid (Drake's KinematicTrajectoryOptimization bounds them so). Both are linear
in x: the tangents are constant. P_0 = q0, P_{n-1} = qf, V_0 = qd0 and V_{n-2} = qdf are
the end conditions; P_1 and P_{n-2} are fixed by them too, and V_1, V_{n-3} move with x.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from motionuq.dual import Dual
from motionuq.nlp.splines import ClampedSpline

N_FIXED = 4  # control points fixed by the end conditions: two at each end


def velocity_map(spline: ClampedSpline) -> NDArray:
    """D (n_ctrl - 1, n_ctrl) [1/s]: the control points of the rate qd of a path with
    control points P are D @ P, V_i = p (P_{i+1} - P_i) / (t_{i+p+1} - t_{i+1}) (the
    derivative spline's, of degree p - 1 on the knots t_1 ... t_{n_ctrl+p-1})."""
    p, n, t = spline.degree, spline.n_ctrl, spline.knots
    scale = p / (t[p + 1 : n + p] - t[1:n])  # (n - 1,): every span is > 0 (clamped, p >= 1)
    rows = np.arange(n - 1)
    out = np.zeros((n - 1, n))
    out[rows, rows] = -scale
    out[rows, rows + 1] = scale
    return out


def end_control_points(
    spline: ClampedSpline, q0: NDArray, qd0: NDArray, qf: NDArray, qdf: NDArray
) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """P_0, P_1, P_{n-2}, P_{n-1} (each (n_joints,)) of the path with q(0) = q0, qd(0) = qd0,
    q(t_f) = qf and qd(t_f) = qdf (see the module docstring)."""
    p, n, t = spline.degree, spline.n_ctrl, spline.knots
    first = (t[p + 1] - t[1]) / p
    last = (t[n + p - 1] - t[n - 1]) / p
    q0, qd0, qf, qdf = (np.asarray(v, dtype=float) for v in (q0, qd0, qf, qdf))
    return q0, q0 + qd0 * first, qf - qdf * last, qf


class JointPath:
    """The path spline with its fixed ends: plan <-> decision vector, and q, qd, qdd with
    their tangents along the n_dir interior control-point directions at given times."""

    def __init__(
        self, spline: ClampedSpline, q0: NDArray, qd0: NDArray, qf: NDArray, qdf: NDArray
    ) -> None:
        if spline.n_ctrl <= N_FIXED or spline.degree < 2:
            raise ValueError("a planned joint path needs degree >= 2 and >= 5 control points")
        self.spline = spline
        self.n_joints = len(np.atleast_1d(q0))
        self.ends = end_control_points(spline, q0, qd0, qf, qdf)
        self._curve = spline.spline(np.eye(spline.n_ctrl))

    @property
    def n_free(self) -> int:
        """Interior (free) control points per joint."""
        return self.spline.n_ctrl - N_FIXED

    @property
    def n_directions(self) -> int:
        return self.n_free * self.n_joints

    def plan_of(self, x: NDArray) -> NDArray:
        """The full control points (n_ctrl, n) [rad] of the decision vector x (n_dir,)."""
        p0, p1, pm, pn = self.ends
        free = np.asarray(x, dtype=float).reshape(self.n_free, self.n_joints)
        return np.concatenate([p0[None], p1[None], free, pm[None], pn[None]])

    def decision_of(self, control_points: NDArray) -> NDArray:
        """The decision vector x (n_dir,) of a plan (n_ctrl, n): its interior rows."""
        return np.asarray(control_points, dtype=float)[2:-2].ravel()

    def with_ends(self, control_points: NDArray) -> NDArray:
        """The plan with its four end control points replaced by the fixed ones."""
        return self.plan_of(self.decision_of(control_points))

    def designs(self, times: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Design matrices of q, qd, qdd at times [s] of any shape, each (..., n_ctrl)."""
        times = np.asarray(times, dtype=float)
        flat = np.clip(times.ravel(), 0.0, self.spline.duration)
        return tuple(
            np.asarray(self._curve.derivative(k)(flat) if k else self._curve(flat)).reshape(
                *times.shape, self.spline.n_ctrl
            )
            for k in range(3)
        )

    def tangents(self, designs: tuple[NDArray, ...]) -> tuple[NDArray, ...]:
        """d(q, qd, qdd)/dx (..., n, n_dir) of `designs`: the free design columns times unit
        joints, direction d = c * n + j over the interior rows c."""
        eye = np.eye(self.n_joints)
        out = []
        for design in designs:
            free = design[..., 2:-2]  # (..., n_free)
            tangent = np.einsum("...c,jk->...kcj", free, eye)  # (..., n, n_free, n)
            out.append(tangent.reshape(*design.shape[:-1], self.n_joints, self.n_directions))
        return tuple(out)

    def hull(self, control_points: NDArray) -> tuple[NDArray, NDArray]:
        """The control points of q (n_ctrl, n) [rad] and of qd (n_ctrl - 1, n) [rad/s] of
        a plan (n_ctrl, n): q(t) and qd(t) lie in their convex hulls at every t."""
        p = np.asarray(control_points, dtype=float)
        return p, self.velocity_map @ p

    @cached_property
    def velocity_map(self) -> NDArray:
        """`velocity_map` of the path's spline (n_ctrl - 1, n_ctrl) [1/s]."""
        return velocity_map(self.spline)

    @cached_property
    def hull_tangents(self) -> tuple[NDArray, NDArray]:
        """d(P, V)/dx of `hull`, (n_ctrl, n, n_dir) and (n_ctrl - 1, n, n_dir): constant
        (both are linear in the interior control points)."""
        return self.tangents((np.eye(self.spline.n_ctrl), self.velocity_map))

    def at(
        self, control_points: NDArray, designs: tuple[NDArray, ...], tangents: tuple | None
    ) -> tuple[Dual, Dual, Dual]:
        """q, qd, qdd (..., n) of a plan (n_ctrl, n) at the times of `designs`, with the
        `tangents` (`JointPath.tangents` of the same designs) or none."""
        p = np.asarray(control_points, dtype=float)
        if tangents is None:
            return tuple(Dual(design @ p) for design in designs)
        return tuple(Dual(d @ p, t) for d, t in zip(designs, tangents, strict=True))


class PathPlanFormulation:
    """What every joint-path formulation (inverse, closed-loop) shares: the plan <-> x map
    of its `joint_path` and the batch sizes of its `systems` and `model`."""

    joint_path: JointPath
    plans_path = True
    # The joint limits of every joint path: its linear convex-hull rows (`JointPath.hull`),
    # exact at every instant (`PlanningProblem`).
    joint_limits_on_hull = True
    # Whether the states differ from the path (a tracked motion, uncertain), so that the
    # limits also get statistical rows on the grid; not where the states are the path.
    joint_limits_on_grid = True

    @property
    def n_samples(self) -> int:
        return self.systems.n_samples  # type: ignore[attr-defined]

    @property
    def n_joints(self) -> int:
        return self.model.n_joints  # type: ignore[attr-defined]

    @property
    def n_directions(self) -> int:
        return self.joint_path.n_directions

    def plan_of(self, x: NDArray) -> NDArray:
        """The full control points (n_ctrl, n) [rad] of the decision vector x (n_dir,)."""
        return self.joint_path.plan_of(x)

    def decision_of(self, control_points: NDArray) -> NDArray:
        """The decision vector x (n_dir,) of a plan (n_ctrl, n): its interior rows."""
        return self.joint_path.decision_of(control_points)

    def with_ends(self, control_points: NDArray) -> NDArray:
        """The plan with its four end control points replaced by the fixed ones."""
        return self.joint_path.with_ends(control_points)
