"""Sobol' sensitivity indices [-]: first-order and total bars, per output and parameter.

Drawn from ``record.sections["sobol"]`` (layout in `motionuq.output.figures.plan.plot_plan`):
one group of bars an output, within it a solid first-order bar and a hatched total bar
a parameter; values are printed on the bars when there are at most twelve pairs.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from numpy.typing import NDArray

from motionuq.output.figures.style import colors, figure, tint
from motionuq.spec import Problem


def sobol_arrays(
    section: Mapping[str, Any], default_paths: tuple[str, ...]
) -> tuple[list[str], list[str], NDArray, NDArray]:
    """(outputs, paths, first, total) of a Sobol' section, first/total (n_o, n_p)."""
    try:
        first = np.asarray(section["first"], dtype=float)
        total = np.asarray(section["total"], dtype=float)
    except KeyError as missing:
        raise ValueError(f"sections['sobol']: missing {missing.args[0]!r}") from None
    if first.ndim == 1:
        first = first[np.newaxis]
    if total.ndim == 1:
        total = total[np.newaxis]
    if first.ndim != 2 or first.shape != total.shape:
        raise ValueError(
            f"sections['sobol']: first {first.shape} and total {total.shape} must both be "
            "(n_outputs, n_parameters)"
        )
    n_o, n_p = first.shape
    paths = [str(p) for p in section.get("paths", default_paths)]
    if not paths and n_p:
        paths = [f"parameter {i + 1}" for i in range(n_p)]
    outputs = [str(o) for o in section.get("outputs", [f"output {i + 1}" for i in range(n_o)])]
    if len(paths) != n_p or len(outputs) != n_o:
        raise ValueError(
            f"sections['sobol']: {len(outputs)} outputs and {len(paths)} paths do not match "
            f"first/total of shape {first.shape} (n_outputs, n_parameters)"
        )
    return outputs, paths, first, total


def sobol_figure(
    section: Mapping[str, Any], default_paths: tuple[str, ...], problem: Problem
) -> Figure:
    """The Sobol' figure of a section; `default_paths` name the parameters it omits."""
    outputs, paths, first, total = sobol_arrays(section, default_paths)
    n_o, n_p = first.shape
    fig = figure(float(np.clip(2.5 + 0.3 * n_o * max(2 * n_p, 1), 5.0, 12.0)) + 2.5, 4.8)
    ax = fig.add_subplot()
    centers = np.arange(n_o)
    bar = 0.8 / max(2 * n_p, 1)
    for p, (path, color) in enumerate(zip(paths, colors(max(n_p, 1)), strict=True)):
        offset = (2 * p - n_p + 0.5) * bar
        bars_first = ax.bar(
            centers + offset, first[:, p], bar, color=color, ec=color, label=f"{path}: first-order"
        )
        bars_total = ax.bar(
            centers + offset + bar,
            total[:, p],
            bar,
            color=tint(color, 0.6),
            ec=color,
            hatch="//",
            label=f"{path}: total",
        )
        if n_o * n_p <= 12:
            for bars in (bars_first, bars_total):
                ax.bar_label(bars, fmt="%.2f", fontsize=7, padding=2)
    ax.set_xticks(
        centers, outputs, rotation=0 if n_o <= 4 else 30, ha="center" if n_o <= 4 else "right"
    )
    top = float(np.nanmax(np.concatenate([first.ravel(), total.ravel(), [1.0]])))
    ax.set_ylim(0.0, 1.1 * top)
    ax.set_xlabel("output")
    ax.set_ylabel("Sobol' index [-]")
    ax.axhline(1.0, color="0.6", lw=0.8, ls=":")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title(f"{problem.name}: Sobol' sensitivity indices")
    fig.legend(loc="outside right upper", fontsize=9)
    return fig
