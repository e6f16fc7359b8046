"""Joint torques tau_i(t) [N m] with the finite torque limits dashed.

Limits shared by every joint are drawn once in grey, per-joint limits in the joint's
colour; joints that share a pair of limits with other joints (but not with all: a robot
with a few drive sizes) are drawn once a pair, in a shade of grey, named by the joints
("tau_5-tau_7 limits"). A limit far outside the torques (over 3x their largest
magnitude) is kept out of view, so it does not squash the curves, and named in a note
under the axes, one entry a pair.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from motionuq.output.figures.style import colors, figure, title
from motionuq.records import PlanRecord
from motionuq.spec import Problem


def torques_figure(record: PlanRecord, problem: Problem) -> Figure:
    """The torque figure of `record`, with the limits of `problem`'s controls."""
    t = np.asarray(record.time, dtype=float)
    tau = np.asarray(record.torque, dtype=float)
    n = tau.shape[1]
    joint_colors = colors(n)
    fig = figure(8.0, 4.5)
    ax = fig.add_subplot()
    for i, color in enumerate(joint_colors):
        ax.plot(t, tau[:, i], color=color, lw=2, label=rf"$\tau_{{{i + 1}}}$")

    limits = [tuple(map(float, pair)) for pair in problem.controls.torque_limits][:n]
    groups: dict[tuple[float, float], list[int]] = {}
    for i, pair in enumerate(limits):
        groups.setdefault(pair, []).append(i)
    shared = len(groups) == 1
    greys = iter(("0.4", "0.55", "0.25", "0.65", "0.15"))
    scale = max(float(np.max(np.abs(tau))) if tau.size else 0.0, 1e-12)
    shown = [0.0]
    off_scale: list[str] = []
    for (lo, hi), joints in groups.items():
        if shared:
            color, who = "0.4", "torque limits"
        elif len(joints) == 1:
            color, who = joint_colors[joints[0]], rf"$\tau_{{{joints[0] + 1}}}$ limits"
        else:
            color, who = next(greys, "0.4"), f"{_joint_names(joints)} limits"
        finite = [v for v in (lo, hi) if math.isfinite(v)]
        in_view = [v for v in finite if abs(v) <= 3 * scale]
        for j, value in enumerate(in_view):
            label = f"{who} [{lo:g}, {hi:g}] N m" if j == 0 else None
            ax.axhline(value, color=color, ls="--", lw=1.3, label=label)
        shown += in_view
        hidden = [(side, value) for side, value in (("lower", lo), ("upper", hi))
                  if math.isfinite(value) and value not in in_view]  # fmt: skip
        if len(hidden) == 2 and len(joints) > 1:  # one entry for the pair
            off_scale.append(f"{who} [{lo:g}, {hi:g}] N m")
        else:
            off_scale += [f"{who.replace('limits', side)} limit {value:g} N m"
                          for side, value in hidden]  # fmt: skip
    ax.axhline(0.0, color="0.7", lw=0.8, zorder=0)
    data_low, data_high = (float(tau.min()), float(tau.max())) if tau.size else (0.0, 0.0)
    low, high = min(data_low, *shown), max(data_high, *shown)
    margin = 0.08 * max(high - low, 1e-9)
    ax.set_ylim(low - margin, high + margin)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"torque $\tau$ [N m]")
    ax.grid(True, alpha=0.3)
    ax.set_title(title(problem, "joint torques", record))
    if off_scale:
        fig.supxlabel(
            "; ".join(off_scale) + " (off scale)", fontsize=8, style="italic", color="0.3"
        )
    fig.legend(loc="outside right upper")
    return fig


def _joint_names(joints: list[int]) -> str:
    """'tau_1-tau_4' for consecutive joints (0-based indices), else 'tau_1, tau_3, ...'."""
    names = [rf"$\tau_{{{j + 1}}}$" for j in joints]
    if joints == list(range(joints[0], joints[-1] + 1)):
        return f"{names[0]}–{names[-1]}"
    return ", ".join(names)
