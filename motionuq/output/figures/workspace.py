"""The plane of the arm [m]: wall, obstacles, the tip path with its band, and the arm.

Drawn from the back: the reachable disc (faint), the wall (its forbidden side shaded,
a hatched strip along it), the obstacles, the tip's per-time ±k·std ellipses and its
mean path, the target pose q_f (dashed), then the arm along the mean joint trajectory at
`ARM_INSTANTS` times (the start pose in its own colour, later poses darker, each labelled
with its time) and the base joint. The equal-aspect view is cropped to what is drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Ellipse, Patch, Polygon
from numpy.typing import ArrayLike, NDArray

from motionuq.models import build_model
from motionuq.output.figures.style import (
    ARM_COLOR,
    OBSTACLE_COLOR,
    START_COLOR,
    TARGET_COLOR,
    TIP_COLOR,
    figure,
    is_uncertain,
    k_text,
    tint,
)
from motionuq.records import PlanRecord
from motionuq.spec import Environment, Problem, Wall

ARM_INSTANTS = 5  # arm poses drawn, start and end included

# (handle, label) pairs, in the order the legend lists them.
LegendEntries = list[tuple[Any, str]]


def arm_points(problem: Problem, q: ArrayLike) -> NDArray:
    """Positions [m] of the base, each joint and the tip of `problem`'s arm, (..., n + 1, 2).

    q: joint angles [rad], shape (..., n). The geometry points of the problem's nominal
    arm (its model's, `motionuq.models`); the base sits at the origin. Every arm
    position a figure draws comes from here.
    """
    return build_model(problem).nominal().points(np.asarray(q, dtype=float)[None])[0]


def workspace_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    """The workspace figure of `record`; tip ellipses of semi-axes k·std."""
    reach = float(np.array([link.length for link in problem.system.links], dtype=float).sum())
    t = np.asarray(record.time, dtype=float)
    poses = arm_points(problem, np.asarray(record.q_mean, dtype=float))  # (n_t, n + 1, 2)
    target_pose = arm_points(problem, np.asarray(problem.task.qf, dtype=float))
    tip_mean = np.asarray(record.tip_mean, dtype=float)
    tip_band = k * np.asarray(record.tip_std, dtype=float)
    environment = problem.environment

    drawn = [poses.reshape(-1, 2), target_pose, tip_mean - tip_band, tip_mean + tip_band]
    low, high = _view(drawn, environment, reach)
    span = high - low
    # The equal-aspect axes get the width their box needs at a 5 in height, the legend
    # (attached to the axes, so it follows them when the aspect narrows them) 4 in more;
    # the file is cropped to its content on saving.
    axes_width = float(np.clip(5.0 * span[0] / span[1], 3.0, 8.0))
    fig = figure(axes_width + 4.2, 6.0)
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])

    legend = _draw_reach(ax, reach)
    if environment.wall is not None:
        legend += _draw_wall(ax, environment.wall, span)
    legend += _draw_obstacles(ax, environment)
    legend += _draw_tip(ax, tip_mean, tip_band, k, band=is_uncertain(record.tip_std))
    legend += _draw_target(ax, target_pose)
    legend += _draw_arm(ax, t, poses)

    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{problem.name}: workspace")
    ax.legend(
        [handle for handle, _ in legend],
        [label for _, label in legend],
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        borderaxespad=0,
        fontsize=9,
    )
    return fig


def _view(
    drawn: list[NDArray], environment: Environment, reach: float
) -> tuple[NDArray, NDArray]:
    """The (low, high) corners [m] of the view.

    Everything drawn (the swept arm, the target, the tip band, the obstacles and the
    wall's anchor) padded by 15 % of the reach (room for the time labels), and never
    beyond the reachable disc plus the pad, so a far obstacle or wall point does not
    shrink the motion to a corner.
    """
    points = list(drawn)
    points += [
        np.array([c.center]) + np.array([[-c.radius, -c.radius], [c.radius, c.radius]])
        for c in environment.obstacles
    ]
    if environment.wall is not None:
        points.append(np.array([environment.wall.point]))
    cloud = np.concatenate(points)
    pad = 0.15 * reach
    low = np.maximum(np.nanmin(cloud, axis=0) - pad, -reach - pad)
    high = np.minimum(np.nanmax(cloud, axis=0) + pad, reach + pad)
    return low, high


def _draw_reach(ax: Axes, reach: float) -> LegendEntries:
    """The reachable disc, faint: context for where the arm could go at all."""
    ax.add_patch(Circle((0, 0), reach, fill=False, ls=(0, (2, 3)), lw=0.8, ec="0.65"))
    return [(Line2D([], [], ls=(0, (2, 3)), lw=0.8, color="0.65"), f"reach {reach:g} m")]


def _draw_wall(ax: Axes, wall: Wall, span: NDArray) -> LegendEntries:
    """A thick line for the wall, hatching on its forbidden side (normal . (x - p) < 0).

    `span` (2,) [m] is the view's width and height: the line crosses the whole view and
    the hatched strip along it is 6 % of the smaller side deep.
    """
    p = np.asarray(wall.point, dtype=float)
    n = np.asarray(wall.normal, dtype=float)
    n = n / np.hypot(*n)
    along = np.array([-n[1], n[0]])
    # Long enough to cross the whole view from any anchor inside it: the view's diagonal,
    # plus the anchor's distance from the view centre (the anchor may sit at an edge).
    centre = np.array([np.mean(ax.get_xlim()), np.mean(ax.get_ylim())])
    half = float(np.hypot(*span)) + float(np.hypot(*(p - centre)))
    ends = np.array([p - half * along, p + half * along])
    forbidden = np.array([ends[0], ends[1], ends[1] - 2 * half * n, ends[0] - 2 * half * n])
    depth = 0.06 * float(min(span))
    strip = np.array([ends[0], ends[1], ends[1] - depth * n, ends[0] - depth * n])
    ax.add_patch(Polygon(forbidden, closed=True, fc="0.93", ec="none", zorder=0))
    ax.add_patch(Polygon(strip, closed=True, fc="none", ec="0.35", lw=0, hatch="///", zorder=2))
    ax.plot(ends[:, 0], ends[:, 1], color="black", lw=3, zorder=2, solid_capstyle="butt")
    handle = (Patch(fc="0.93", ec="0.35", hatch="///"), Line2D([], [], color="black", lw=3))
    return [(handle, "wall (hatched side forbidden)")]


def _draw_obstacles(ax: Axes, environment: Environment) -> LegendEntries:
    """The circular obstacles, filled; one legend entry for all of them."""
    face = tint(OBSTACLE_COLOR, 0.35)
    for circle in environment.obstacles:
        ax.add_patch(
            Circle(
                circle.center,
                circle.radius,
                fc=face,
                ec=OBSTACLE_COLOR,
                lw=1.5,
                alpha=0.85,
                zorder=3,
            )
        )
    if not environment.obstacles:
        return []
    label = "obstacle" if len(environment.obstacles) == 1 else "obstacles"
    return [(Patch(fc=face, ec=OBSTACLE_COLOR), label)]


def _draw_tip(
    ax: Axes, tip_mean: NDArray, tip_band: NDArray, k: float, *, band: bool
) -> LegendEntries:
    """The tip's mean path (n_t, 2) [m] and, with `band`, its per-time ellipses.

    One ellipse of semi-axes k·(std_x, std_y) (`tip_band`, (n_t, 2)) a time, all in one
    opaque tint: the union reads as a single band of uniform shade (semi-transparent
    patches would darken where neighbours overlap). Only the marginal stds are stored, so
    the ellipses are axis-aligned.
    """
    entries: LegendEntries = []
    if band:
        shade = tint(TIP_COLOR, 0.72)
        ellipses = [
            Ellipse((float(m[0]), float(m[1])), 2 * float(b[0]), 2 * float(b[1]))
            for m, b in zip(tip_mean, tip_band, strict=True)
        ]
        ax.add_collection(PatchCollection(ellipses, fc=shade, ec="none", zorder=1))
        entries.append((Patch(fc=shade), rf"tip $\mu \pm {k_text(k)}\sigma$ (per-time ellipses)"))
    (line,) = ax.plot(tip_mean[:, 0], tip_mean[:, 1], color=TIP_COLOR, lw=2, zorder=4)
    entries.append((line, "tip mean path"))
    return entries


def _draw_target(ax: Axes, target_pose: NDArray) -> LegendEntries:
    """The target pose (n + 1, 2) [m] dashed, underneath the arm, its tip marked x."""
    ax.plot(target_pose[:, 0], target_pose[:, 1], "--", color=TARGET_COLOR, lw=2, zorder=5)
    ax.plot(
        target_pose[-1, 0], target_pose[-1, 1], "x", color=TARGET_COLOR, ms=10, mew=2, zorder=9
    )
    handle = Line2D([], [], ls="--", color=TARGET_COLOR, lw=2, marker="x", ms=8, mew=2)
    return [(handle, "target pose $q_f$")]


def _draw_arm(ax: Axes, t: NDArray, poses: NDArray) -> LegendEntries:
    """The arm at `ARM_INSTANTS` evenly spread times of `poses` (n_t, n + 1, 2) [m].

    Later poses are drawn darker (fading in with time), the start pose in its own colour;
    each pose is labelled with its time t [s]. Then the base joint.
    """
    n_t = len(t)
    instants = np.unique(np.linspace(0, n_t - 1, min(ARM_INSTANTS, n_t)).round().astype(int))
    alphas = np.linspace(0.35, 1.0, len(instants))
    for index, alpha in zip(instants, alphas, strict=True):
        pose = poses[index]
        start = index == instants[0]
        color = START_COLOR if start else ARM_COLOR
        ax.plot(
            pose[:, 0],
            pose[:, 1],
            "-",
            color=color,
            lw=3,
            alpha=1.0 if start else alpha,
            solid_capstyle="round",
            zorder=6,
        )
        ax.plot(
            pose[1:, 0],
            pose[1:, 1],
            "o",
            color=color,
            ms=5,
            alpha=1.0 if start else alpha,
            mec="white",
            mew=0.8,
            zorder=7,
        )
        _label_time(ax, f"{t[index]:.2f} s", pose[-1], color)
    ax.plot(0, 0, "s", color="black", ms=8, zorder=8)
    return [
        (
            Line2D([], [], color=START_COLOR, lw=3, marker="o", ms=5, mec="white"),
            "start pose",
        ),
        (
            Line2D([], [], color=ARM_COLOR, lw=3, marker="o", ms=5, mec="white"),
            "arm at mean q(t), labelled t",
        ),
        (Line2D([], [], ls="none", marker="s", color="black", ms=7), "base joint"),
    ]


def _label_time(ax: Axes, text: str, tip: NDArray, color: Any) -> None:
    """`text` just beyond the tip (2,) [m], radially out from the base, growing away from
    it, so it covers neither the arm nor (mostly) the tip path."""
    direction = tip / max(float(np.hypot(*tip)), 1e-12)
    ha = "left" if direction[0] > 0.35 else "right" if direction[0] < -0.35 else "center"
    va = "bottom" if direction[1] > 0.35 else "top" if direction[1] < -0.35 else "center"
    ax.annotate(
        text,
        tip,
        xytext=tuple(7 * direction),
        textcoords="offset points",
        fontsize=8,
        ha=ha,
        va=va,
        color=color,
        zorder=10,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
    )
