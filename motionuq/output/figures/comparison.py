"""Several plans side by side: the tip's mean +- k std over time, one band a plan (e.g.
the paper problem open loop, under PD tracking and in the inverse formulation)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from motionuq.output.figures.style import BAND_ALPHA, colors, figure, save
from motionuq.records import PlanRecord


def plot_tip_bands(
    records: Mapping[str, PlanRecord],
    out_path: str | os.PathLike[str],
    title: str,
    k: float = 1.0,
) -> Path:
    """One panel per tip coordinate (x, y[, z]) [m] against time [s]; a mean line and its
    +- k std band for each labelled plan."""
    first = next(iter(records.values()))
    n_dim = first.tip_mean.shape[1]
    fig = figure(4.2 * n_dim, 3.6)
    axes = fig.subplots(1, n_dim, sharex=True)
    for color, (label, record) in zip(colors(len(records)), records.items(), strict=True):
        for axis, dim in zip(axes, range(n_dim), strict=True):
            mean, std = record.tip_mean[:, dim], record.tip_std[:, dim]
            axis.plot(record.time, mean, color=color, label=label)
            axis.fill_between(record.time, mean - k * std, mean + k * std, color=color,
                              alpha=BAND_ALPHA, linewidth=0)
    for axis, name in zip(axes, "xyz", strict=False):
        axis.set_xlabel("t [s]")
        axis.set_ylabel(f"tip {name} [m]")
    axes[0].legend(fontsize="small")
    fig.suptitle(f"{title} (mean +- {k:g} std)")
    return save(fig, out_path)
