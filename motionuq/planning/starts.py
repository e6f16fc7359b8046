"""Every initial plan of a solve, in one place: the starts SLSQP is run from.

A start is control points (n_ctrl, n) of the decision spline: torques [N m] (the forward
formulation) or the joint path [rad] (the inverse and closed-loop formulations). The
list (`start_candidates`; `solver.starts: K` takes the first K, the planner's rescue the
next RESCUE_STARTS):

Torque plans:
1. `controls.initial` if given, else the default guess (`default_initial_guess`: nominal
   inverse-dynamics torque of a smooth rest-to-rest path, fitted and clipped);
2. zero torque (first, before 1, when the default guess had to be clipped: it is then the
   inverse dynamics of no path; measured on the paper problem, SLSQP ends infeasible from
   it after 0.36 s, while zero torque converges in 0.19 s to the same optimum);
3. the hold-pose torque (the nominal gravity torque at q0, constant in time);
4. two via-point paths (elbows flexed one way, then the other, at mid-time) whose
   inverse-dynamics torques are fitted and clipped, meant to pass obstacles on either side;
5. RESCUE_STARTS random control points drawn uniformly within half the torque limits
   (seeded by the problem).

Joint paths: the quintic rest-to-rest path, then the two via-point paths, each fitted
onto the spline with its end control points fixed by the end conditions.

`initial_plan` is the one plan `motionuq simulate` propagates without `--plan`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BPoly

from motionuq.nlp.assemble import Built, torque_bounds
from motionuq.nlp.inverse import end_control_points
from motionuq.nlp.splines import rest_to_rest_path

RESCUE_STARTS = 4
VIA_FLEX = 0.6  # [rad] flexion of the elbow joints at the via point


def default_initial_guess(built: Built) -> NDArray:
    """Control points (n_ctrl, n): the nominal inverse-dynamics torque of a smooth
    rest-to-rest joint path from q0 to qf (quintic, zero end accelerations), least-squares
    fitted onto the spline and clipped to the torque limits; in the inverse formulation the
    path itself (`path_control_points`)."""
    if built.is_inverse:
        task = built.problem.task
        model = built.model
        path = rest_to_rest_path(task.duration, model.q0, model.qd0, task.qf, task.qdf)
        return path_control_points(built, path)
    return np.clip(inverse_dynamics_fit(built), *torque_bounds(built.problem))


def inverse_dynamics_fit(built: Built) -> NDArray:
    """Unclipped control points (n_ctrl, n) of `default_initial_guess`."""
    task = built.problem.task
    model = built.model
    path = rest_to_rest_path(task.duration, model.q0, model.qd0, task.qf, task.qdf)
    times = np.linspace(0.0, task.duration, 4 * task.time_points)
    return built.spline.fit(times, path_torque(built, path, times))


def path_torque(built: Built, path: BPoly, times: NDArray) -> NDArray:
    """Joint torques (n_t, n) [N m] of the nominal arm following the joint path `path`
    (a twice-differentiable piecewise polynomial of time) at `times` [s]."""
    return built.model.nominal().inverse_dynamics(
        path(times)[:, None, :],
        path.derivative()(times)[:, None, :],
        path.derivative(2)(times)[:, None, :],
    )[:, 0, :]


def initial_plan(built: Built) -> NDArray:
    """The file's `controls.initial`, else `default_initial_guess`."""
    initial = built.problem.controls.initial
    if initial is not None:
        return np.array(initial, dtype=float)
    return default_initial_guess(built)


def path_control_points(built: Built, path: BPoly) -> NDArray:
    """Joint-path control points (n_ctrl, n) [rad] of the inverse formulation: the path
    least-squares fitted onto the spline, its first two and last two control points then
    the ones fixed by the end conditions (`motionuq.nlp.inverse.end_control_points`)."""
    task = built.problem.task
    times = np.linspace(0.0, task.duration, 4 * task.time_points)
    fitted = built.spline.fit(times, path(times))
    p0, p1, pm, pn = end_control_points(
        built.spline, built.model.q0, built.model.qd0, task.qf, task.qdf
    )
    fitted[0], fitted[1], fitted[-2], fitted[-1] = p0, p1, pm, pn
    return fitted


def start_candidates(built: Built) -> list[tuple[str, NDArray]]:
    """Labelled initial control points (n_ctrl, n) in the order of the module docstring."""
    if built.is_inverse:
        # Joint paths: the quintic rest-to-rest path, then the via-point paths.
        candidates = [("rest-to-rest", default_initial_guess(built))]
        for sign, label in ((1.0, "via-flexed+"), (-1.0, "via-flexed-")):
            candidates.append((label, path_control_points(built, via_point_path(built, sign))))
        return candidates
    low, high = built.torque_limits
    n_ctrl, n = built.spline.n_ctrl, built.model.n_joints
    fit = inverse_dynamics_fit(built)
    guess = ("inverse-dynamics", np.clip(fit, low, high))
    zero = ("zero-torque", np.zeros((n_ctrl, n)))
    if built.problem.controls.initial is not None:
        candidates = [("initial", initial_plan(built)), guess, zero]
    elif np.array_equal(guess[1], fit):
        candidates = [guess, zero]
    else:  # a clipped guess is the inverse dynamics of no path: zero torque goes first
        candidates = [zero, guess]
    nominal = built.model.nominal()
    x0 = nominal.x0
    hold = nominal.inverse_dynamics(x0[:, :n], np.zeros((1, n)), np.zeros((1, n)))[0]
    candidates.append(("hold-pose", np.clip(np.tile(hold, (n_ctrl, 1)), low, high)))
    for sign, label in ((1.0, "via-flexed+"), (-1.0, "via-flexed-")):
        candidates.append((label, _via_point_guess(built, sign)))
    rng = np.random.default_rng(built.seed)
    finite_low = np.where(np.isfinite(low), low, -10.0)
    finite_high = np.where(np.isfinite(high), high, 10.0)
    for k in range(RESCUE_STARTS):
        candidates.append(
            (f"random-{k}", rng.uniform(finite_low / 2, finite_high / 2, (n_ctrl, n)))
        )
    return candidates


def _via_point_guess(built: Built, sign: float) -> NDArray:
    """Inverse-dynamics torque of a path through a flexed via configuration at t_f / 2."""
    path = via_point_path(built, sign)
    times = np.linspace(0.0, built.duration, 4 * len(built.grid))
    tau = path_torque(built, path, times)
    low, high = built.torque_limits
    return np.clip(built.spline.fit(times, tau), low, high)


def via_point_path(built: Built, sign: float) -> BPoly:
    """A joint path from q0 to qf through a flexed via configuration at t_f / 2."""
    model = built.model
    q0, qf = model.q0, built.q_target
    via = (q0 + qf) / 2
    via[1:] += sign * VIA_FLEX
    duration = built.duration
    mid_rate = (qf - q0) / duration
    zero = np.zeros_like(q0)
    values = np.stack(
        [
            np.stack([q0, model.qd0, zero]),
            np.stack([via, mid_rate, zero]),
            np.stack([qf, built.qd_target, zero]),
        ]
    )
    return BPoly.from_derivatives([0.0, duration / 2, duration], values)
