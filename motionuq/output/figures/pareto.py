"""The effort / terminal tip-error std trade-off of a Pareto sweep.

x: effort J [(N m)²], y: the norm of the terminal tip-error std ||σ_e(t_f)|| [m]. The
non-dominated points are joined in order of effort, dominated ones grey, each point (or
cluster of close points) labelled with its effort weight w (or, for an epsilon sweep,
its bound ε); optional reference points (e.g. the paper's designs) get distinct markers
and a note that they are for reference; optional companion sweeps (the other method's
points) are drawn with their own markers and a legend entry.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from motionuq.output.figures.style import figure, save

PARETO_NOTE = (
    "Paper's designs are shown for reference; absolute efforts differ "
    "(grid and obstacle are our choices)"
)
LABEL_CLUSTER = 0.1  # points closer than this (axis-normalised) share one weight label
# Markers and colours of companion sweeps (the other method's points), in order.
COMPANION_STYLES = (("s", "tab:orange"), ("^", "tab:green"), ("v", "tab:purple"))


def _label_groups(
    effort: NDArray, std: NDArray, solved: NDArray, front: NDArray
) -> list[list[int]]:
    """Indices of solved points grouped so that each point lies within LABEL_CLUSTER of
    the group's previous one (coordinates scaled by their ranges), front and dominated
    points apart, in index order."""
    index = np.flatnonzero(solved)
    if index.size == 0:
        return []
    span_e = max(float(np.ptp(effort[index])), 1e-300)
    span_s = max(float(np.ptp(std[index])), 1e-300)
    groups: list[list[int]] = []
    for i in index:
        for group in groups:
            j = group[-1]
            close = np.hypot((effort[i] - effort[j]) / span_e, (std[i] - std[j]) / span_s)
            if front[i] == front[j] and close < LABEL_CLUSTER and group[-1] == i - 1:
                group.append(int(i))
                break
        else:
            groups.append([int(i)])
    return groups


def _std_norm(terminal_stds: ArrayLike) -> NDArray:
    """(n,) norms ||σ_e(t_f)|| [m] of (n,) norms or (n, n_dim) stds (σ_x, σ_y[, σ_z])."""
    std = np.asarray(terminal_stds, dtype=float)
    if std.ndim == 2:
        std = np.linalg.norm(std, axis=1)
    return std.reshape(-1)


def plot_pareto(
    efforts: ArrayLike,
    terminal_stds: ArrayLike,
    weights: ArrayLike,
    nondominated_mask: ArrayLike,
    out_path: str | os.PathLike[str],
    reference_points: Sequence[tuple[str, float, float]] | None = None,
    title: str = "",
    *,
    label_name: str = "w",
    series_name: str | None = None,
    companions: Sequence[tuple[str, ArrayLike, ArrayLike]] | None = None,
) -> list[Path]:
    """The effort / terminal-variance trade-off of a sweep; returns [out_path].

    efforts (n,) [(N m)²]; terminal_stds (n,) the norm ||σ_e(t_f)|| [m], or (n, n_dim) the
    std (σ_x, σ_y[, σ_z]) whose norm sqrt(σ_x² + σ_y² [+ σ_z²]) is plotted; weights (n,)
    each point's label value, shown as "{label_name}=value" (the effort weight w, or the
    bound ε [m] of an epsilon sweep); nondominated_mask (n,) bool. Non-dominated points
    are joined in order of effort; dominated ones are grey; points with a non-finite
    effort or std (not solved) are left out. reference_points: (label, effort, std norm)
    triples drawn as distinct markers, with a note under the axes that they are for
    reference only.
    series_name: prefixed to the sweep's legend entries (when companions are drawn);
    companions: (label, efforts (m,), stds (m,) or (m, n_dim)) of other sweeps of the same
    problem, drawn as hollow markers of their own (`COMPANION_STYLES`), unlabelled.
    """
    effort = np.asarray(efforts, dtype=float).reshape(-1)
    std = _std_norm(terminal_stds)
    weight = np.asarray(weights, dtype=float).reshape(-1)
    front = np.asarray(nondominated_mask, dtype=bool).reshape(-1)
    if not effort.shape == std.shape == weight.shape == front.shape:
        raise ValueError(
            f"efforts {effort.shape}, terminal_stds {std.shape}, weights {weight.shape} and "
            f"nondominated_mask {front.shape} must have one entry a point"
        )
    solved = np.isfinite(effort) & np.isfinite(std)

    prefix = f"{series_name}: " if series_name else ""
    fig = figure(8.5, 5.5)
    ax = fig.add_subplot()
    dominated = solved & ~front
    if np.any(dominated):
        ax.scatter(
            effort[dominated],
            std[dominated],
            s=36,
            color="0.65",
            zorder=3,
            label=f"{prefix}dominated",
        )
    on_front = np.flatnonzero(solved & front)
    on_front = on_front[np.argsort(effort[on_front], kind="stable")]
    if on_front.size:
        ax.plot(
            effort[on_front],
            std[on_front],
            "-o",
            color="tab:blue",
            lw=1.8,
            ms=7,
            zorder=4,
            label=f"{prefix}non-dominated (Pareto front)",
        )
    for j, (label, other_efforts, other_stds) in enumerate(companions or ()):
        other_effort = np.asarray(other_efforts, dtype=float).reshape(-1)
        other_std = _std_norm(other_stds)
        shown = np.isfinite(other_effort) & np.isfinite(other_std)
        marker, color = COMPANION_STYLES[j % len(COMPANION_STYLES)]
        ax.scatter(
            other_effort[shown],
            other_std[shown],
            marker=marker,
            s=54,
            facecolors="none",
            edgecolors=color,
            linewidths=1.5,
            zorder=5,
            label=str(label),
        )
    # Nothing lies below-left of the non-dominated points (that is what non-dominated
    # means), so their labels go there; dominated points are labelled above-right, away
    # from the front. Points closer than LABEL_CLUSTER (in axis-normalised units) share one
    # label "w=a…b", so that no two labels overlap.
    for group in _label_groups(effort, std, solved, front):
        first = group[0]
        text = (
            f"{label_name}={weight[first]:.3g}"
            if len(group) == 1
            else f"{label_name}={weight[group[0]]:.3g}…{weight[group[-1]]:.3g}"
        )
        dx, dy, ha, va = (-6, -6, "right", "top") if front[first] else (6, 6, "left", "bottom")
        ax.annotate(
            text,
            (effort[first], std[first]),
            xytext=(dx, dy),
            textcoords="offset points",
            ha=ha,
            va=va,
            fontsize=8,
            color="tab:blue" if front[first] else "0.45",
            zorder=6,
        )
    if reference_points:
        markers = ["*", "D", "P", "X", "^", "v", "s"]
        colors = [
            "tab:red",
            "tab:purple",
            "tab:green",
            "tab:brown",
            "tab:pink",
            "tab:olive",
            "tab:cyan",
        ]
        for j, (label, ref_effort, ref_std) in enumerate(reference_points):
            ax.scatter(
                [ref_effort],
                [ref_std],
                marker=markers[j % len(markers)],
                s=170 if markers[j % len(markers)] == "*" else 80,
                color=colors[j % len(colors)],
                ec="black",
                lw=0.6,
                zorder=5,
                label=str(label),
            )
        fig.supxlabel(PARETO_NOTE, fontsize=8, style="italic", color="0.3")
    ax.set_xlabel("effort J [(N m)²]")
    ax.set_ylabel(r"terminal tip-error std $\|\sigma_{e(t_f)}\|$ [m]")
    ax.grid(True, alpha=0.3)
    ax.margins(0.12)
    ax.set_title(title or "Pareto front: effort vs terminal tip-error std")
    if ax.get_legend_handles_labels()[0]:
        fig.legend(loc="outside right upper", fontsize=9)
    return [save(fig, out_path)]
