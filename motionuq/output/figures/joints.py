"""Joint angles q_i(t) [rad] (right axis in deg): mean, mean ± k·std bands, targets q_f.

The paper's Figure 2. Bands are drawn only where std > 0; each target q_f,i is a dotted
line with a ring at t_f. Joints are numbered from 1 (q_1, q_2, ...).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from motionuq.output.figures.style import BAND_ALPHA, colors, figure, is_uncertain, k_text, title
from motionuq.records import PlanRecord
from motionuq.spec import Problem


def joints_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    """The joint-angle figure of `record`; bands of half-width k·std."""
    t = np.asarray(record.time, dtype=float)
    q_mean = np.asarray(record.q_mean, dtype=float)
    q_std = np.asarray(record.q_std, dtype=float)
    n = q_mean.shape[1]
    fig = figure(8.0, 4.5)
    ax = fig.add_subplot()
    for i, color in enumerate(colors(n)):
        name = f"$q_{{{i + 1}}}$"
        ax.plot(
            t,
            q_mean[:, i],
            color=color,
            lw=2,
            label=f"{name} mean" if is_uncertain(q_std) else name,
        )
        if np.any(q_std[:, i] > 0):
            ax.fill_between(
                t,
                q_mean[:, i] - k * q_std[:, i],
                q_mean[:, i] + k * q_std[:, i],
                color=color,
                alpha=BAND_ALPHA,
                lw=0,
                label=rf"{name} mean $\pm {k_text(k)}\sigma$",
            )
        if i < len(problem.task.qf):
            ax.axhline(problem.task.qf[i], color=color, ls=":", lw=1.4)
            ax.plot(
                t[-1],
                problem.task.qf[i],
                "o",
                color=color,
                mfc="white",
                ms=7,
                mew=1.5,
                clip_on=False,
                zorder=5,
            )
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.3", ls=":", lw=1.4, marker="o", mfc="white"))
    labels.append("target $q_f$")
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("joint angle q [rad]")
    secondary = ax.secondary_yaxis("right", functions=(np.degrees, np.radians))
    secondary.set_ylabel("[deg]")
    ax.grid(True, alpha=0.3)
    ax.set_title(title(problem, "joint angles", record))
    fig.legend(handles, labels, loc="outside right upper")
    return fig
