"""End-effector position x(t), y(t) [, z(t)] [m]: mean, mean ± k·std dashed, the band.

The paper's Figures 3-4: one stacked panel a tip coordinate (two for a planar arm, three
for a spatial robot) sharing the time axis, the target tip position dotted; the title
gives the effort J and, for an uncertain record, σ_e(t_f).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from motionuq.models import build_model
from motionuq.output.figures.style import (
    BAND_ALPHA,
    TARGET_COLOR,
    TIP_COLOR,
    effort_text,
    figure,
    is_uncertain,
    k_text,
    std_text,
)
from motionuq.records import PlanRecord
from motionuq.spec import Problem


def tip_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    """The tip-position figure of `record`; bands of half-width k·std."""
    t = np.asarray(record.time, dtype=float)
    tip_mean = np.asarray(record.tip_mean, dtype=float)
    tip_std = np.asarray(record.tip_std, dtype=float)
    target = build_model(problem).tip_at(np.asarray(problem.task.qf, dtype=float))
    n_dim = tip_mean.shape[1]
    fig = figure(8.0, 3.0 * n_dim)
    axes = fig.subplots(n_dim, 1, sharex=True)
    kk = k_text(k)
    for c, (ax, name) in enumerate(zip(axes, "xyz"[:n_dim], strict=True)):
        m, s = tip_mean[:, c], tip_std[:, c]
        ax.plot(t, m, color=TIP_COLOR, lw=2, label=r"mean $\mu$")
        if np.any(s > 0):
            ax.fill_between(
                t,
                m - k * s,
                m + k * s,
                color=TIP_COLOR,
                alpha=BAND_ALPHA,
                lw=0,
                label=rf"$\mu \pm {kk}\sigma$ band",
            )
            ax.plot(t, m + k * s, "--", color=TIP_COLOR, lw=1.2, label=rf"$\mu + {kk}\sigma$")
            ax.plot(t, m - k * s, "-.", color=TIP_COLOR, lw=1.2, label=rf"$\mu - {kk}\sigma$")
        ax.axhline(target[c], color=TARGET_COLOR, ls=":", lw=1.4, label="target")
        ax.set_ylabel(f"tip {name} [m]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(t[0], t[-1])
    title = f"{problem.name}: end-effector position"
    details = [text for text in (effort_text(record.objective.get("effort")),) if text]
    if is_uncertain(record.terminal_error_std, tip_std):
        details.append(std_text(record.terminal_error_std))
    if details:
        title += "\n" + ",   ".join(details)
    fig.suptitle(title)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper")
    return fig
