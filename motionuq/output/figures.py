"""Figures of plans, Pareto sweeps and gPC convergence; the only matplotlib user.

    plot_plan(record, out_dir, stem)          STEM-joints, -tip, -workspace, -torques [, -sobol]
    plot_pareto(efforts, terminal_stds, weights, nondominated_mask, out_path, ...)
    plot_convergence(orders, errors_dict, out_path, title)

Each figure is a `matplotlib.figure.Figure` on its own Agg canvas, never pyplot, so
nothing global (backend, rcParams, open figures) changes in the caller. Layout is
matplotlib's constrained layout, legends sit outside the axes, and every file is a PNG
at `DPI` written atomically: saved to ``.NAME.tmp-<pid>-<random>`` in the target folder,
fsynced, then renamed onto NAME with `os.replace`, so a reader never sees half a figure.

Uncertainty bands show mean ± k·std with k = ``constraints.sigma_factor`` of the
record's problem (the statistic the constraints (23)-(24) bound; the paper's Figures
3-4 show k = 1). They are drawn only where std > 0, so a deterministic record (std = 0)
gives plain curves. Geometry (link lengths, wall, obstacles, torque limits, target) comes
from the record's resolved problem YAML. Joints and torques are numbered from 1 in
labels, as in the paper (q_1, q_2, tau_1, tau_2).
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Ellipse, Patch, Polygon
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike, NDArray

from motionuq.models.planar.kinematics import joint_positions
from motionuq.records import PlanRecord
from motionuq.spec import Problem, load_problem_text

__all__ = ["DPI", "plot_convergence", "plot_pareto", "plot_plan"]

DPI = 150
ARM_INSTANTS = 5  # arm poses drawn in the workspace figure, start and end included
PARETO_NOTE = (
    "Paper's designs are shown for reference; absolute efforts differ "
    "(grid and obstacle are our choices)"
)
_BAND_ALPHA = 0.2
_START_COLOR = "tab:green"
_TARGET_COLOR = "tab:red"
_ARM_COLOR = "#1f3b73"
_TIP_COLOR = "tab:blue"
_OBSTACLE_COLOR = "tab:orange"


# --------------------------------------------------------------------------- helpers


def _figure(width: float, height: float) -> Figure:
    """A figure on its own Agg canvas with constrained layout (no pyplot state)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: str | os.PathLike[str], *, crop: bool = False) -> Path:
    """Write `fig` as PNG at `DPI` to `path` atomically (temporary name, fsync, rename);
    `crop` trims the figure to its content (for equal-aspect axes that leave margins)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        with open(tmp, "xb") as handle:
            fig.savefig(
                handle,
                format="png",
                dpi=DPI,
                **({"bbox_inches": "tight", "pad_inches": 0.1} if crop else {}),
            )
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return path


def _colors(n: int) -> list[tuple[float, float, float]]:
    """n distinct colours: tab10 up to ten, tab20 beyond (cycled past twenty)."""
    cmap = mpl.colormaps["tab10" if n <= 10 else "tab20"]
    return [to_rgb(cmap(i % cmap.N)) for i in range(n)]


def _tint(color: Any, amount: float) -> tuple[float, float, float]:
    """`color` blended towards white; amount 0 keeps it, 1 gives white."""
    r, g, b = to_rgb(color)
    return (r + (1 - r) * amount, g + (1 - g) * amount, b + (1 - b) * amount)


def _effort_text(value: Any) -> str | None:
    """'J = 2770 (N m)²' of an effort, or None if it is missing or not finite."""
    try:
        effort = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(effort):
        return None
    number = f"{effort:.0f}" if abs(effort) >= 100 else f"{effort:.3g}"
    return f"J = {number} (N m)²"


def _std_text(std: ArrayLike) -> str:
    """'σ_e(t_f) = [0.191, 0.133] m' of the terminal tip-error std (2,)."""
    values = ", ".join(f"{v:.3g}" for v in np.ravel(np.asarray(std, dtype=float)))
    return rf"$\sigma_{{e(t_f)}}$ = [{values}] m"


def _k_text(k: float) -> str:
    return "" if k == 1 else f"{k:g}"


def _is_uncertain(*stds: NDArray) -> bool:
    return any(bool(np.any(np.asarray(s) > 0)) for s in stds)


def _title(problem: Problem, what: str, record: PlanRecord) -> str:
    title = f"{problem.name}: {what}"
    effort = _effort_text(record.objective.get("effort"))
    return f"{title}  ({effort})" if effort else title


# --------------------------------------------------------------------------- plan


def plot_plan(record: PlanRecord, out_dir: str | os.PathLike[str], stem: str) -> list[Path]:
    """Figures of one plan in `out_dir` (created if missing); returns the written paths.

    STEM-joints.png      q_i(t) [rad], mean ± k·std bands, targets q_f dotted (paper Fig. 2)
    STEM-tip.png         tip x(t), y(t) [m]: mean, mean ± k·std dashed, shaded band
                         (paper Figs. 3-4); title with the effort J and σ_e(t_f)
    STEM-workspace.png   the plane: wall (forbidden side hatched), obstacles, tip path
                         with its per-time ±k·std ellipses, the arm along the mean joint
                         trajectory at `ARM_INSTANTS` times, start and target poses
    STEM-torques.png     tau_i(t) [N m] with the finite torque limits dashed
    STEM-sobol.png       only if ``record.sections["sobol"]`` exists (layout below)

    k is the problem's ``constraints.sigma_factor``. The Sobol' section is a dict::

        outputs  (n_o,) str        names of the outputs, e.g. "tip x at t_f"
        paths    (n_p,) str        uncertain parameter paths, e.g. "payload_mass"
        first    (n_o, n_p) float  first-order indices, output o, parameter p
        total    (n_o, n_p) float  total indices

    ``first``/``total`` may be (n_p,) when there is one output. ``paths`` defaults to
    ``record.gpc.paths`` and ``outputs`` to "output 1", ... ValueError on other shapes.
    SpecError if ``record.problem_yaml`` is not a valid problem.
    """
    problem = load_problem_text(record.problem_yaml, source=f"{stem}: problem_yaml")
    out = Path(out_dir)
    k = float(problem.constraints.sigma_factor)
    written = [
        _save(_joints_figure(record, problem, k), out / f"{stem}-joints.png"),
        _save(_tip_figure(record, problem, k), out / f"{stem}-tip.png"),
        _save(_workspace_figure(record, problem, k), out / f"{stem}-workspace.png", crop=True),
        _save(_torques_figure(record, problem), out / f"{stem}-torques.png"),
    ]
    sobol = record.sections.get("sobol")
    if sobol is not None:
        figure = _sobol_figure(sobol, tuple(record.gpc.paths), problem)
        written.append(_save(figure, out / f"{stem}-sobol.png"))
    return written


def _joints_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    t = np.asarray(record.time, dtype=float)
    q_mean = np.asarray(record.q_mean, dtype=float)
    q_std = np.asarray(record.q_std, dtype=float)
    n = q_mean.shape[1]
    colors = _colors(n)
    fig = _figure(8.0, 4.5)
    ax = fig.add_subplot()
    for i, color in enumerate(colors):
        name = f"$q_{{{i + 1}}}$"
        ax.plot(
            t,
            q_mean[:, i],
            color=color,
            lw=2,
            label=f"{name} mean" if _is_uncertain(q_std) else name,
        )
        if np.any(q_std[:, i] > 0):
            ax.fill_between(
                t,
                q_mean[:, i] - k * q_std[:, i],
                q_mean[:, i] + k * q_std[:, i],
                color=color,
                alpha=_BAND_ALPHA,
                lw=0,
                label=rf"{name} mean $\pm {_k_text(k)}\sigma$",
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
    ax.set_title(_title(problem, "joint angles", record))
    fig.legend(handles, labels, loc="outside right upper")
    return fig


def _tip_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    t = np.asarray(record.time, dtype=float)
    tip_mean = np.asarray(record.tip_mean, dtype=float)
    tip_std = np.asarray(record.tip_std, dtype=float)
    lengths = [link.length for link in problem.system.links]
    target = joint_positions(np.asarray(problem.task.qf, dtype=float), lengths)[-1]
    fig = _figure(8.0, 6.0)
    axes = fig.subplots(2, 1, sharex=True)
    kk = _k_text(k)
    for c, (ax, name) in enumerate(zip(axes, ("x", "y"), strict=True)):
        m, s = tip_mean[:, c], tip_std[:, c]
        ax.plot(t, m, color=_TIP_COLOR, lw=2, label=r"mean $\mu$")
        if np.any(s > 0):
            ax.fill_between(
                t,
                m - k * s,
                m + k * s,
                color=_TIP_COLOR,
                alpha=_BAND_ALPHA,
                lw=0,
                label=rf"$\mu \pm {kk}\sigma$ band",
            )
            ax.plot(t, m + k * s, "--", color=_TIP_COLOR, lw=1.2, label=rf"$\mu + {kk}\sigma$")
            ax.plot(t, m - k * s, "-.", color=_TIP_COLOR, lw=1.2, label=rf"$\mu - {kk}\sigma$")
        ax.axhline(target[c], color=_TARGET_COLOR, ls=":", lw=1.4, label="target")
        ax.set_ylabel(f"tip {name} [m]")
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    axes[-1].set_xlim(t[0], t[-1])
    title = f"{problem.name}: end-effector position"
    details = [text for text in (_effort_text(record.objective.get("effort")),) if text]
    if _is_uncertain(record.terminal_error_std, tip_std):
        details.append(_std_text(record.terminal_error_std))
    if details:
        title += "\n" + ",   ".join(details)
    fig.suptitle(title)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper")
    return fig


def _workspace_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    lengths = np.array([link.length for link in problem.system.links], dtype=float)
    reach = float(lengths.sum())
    t = np.asarray(record.time, dtype=float)
    q_mean = np.asarray(record.q_mean, dtype=float)
    poses = joint_positions(q_mean, lengths)  # (n_t, n + 1, 2)
    target_pose = joint_positions(np.asarray(problem.task.qf, dtype=float), lengths)
    tip_mean = np.asarray(record.tip_mean, dtype=float)
    tip_band = k * np.asarray(record.tip_std, dtype=float)
    environment = problem.environment

    # Limits: everything drawn (the swept arm, the target, the tip band, the obstacles and
    # the wall's anchor) padded by 15 % of the reach (room for the time labels), and never
    # beyond the reachable disc plus the pad, so a far obstacle or wall point does not
    # shrink the motion to a corner.
    points = [poses.reshape(-1, 2), target_pose, tip_mean - tip_band, tip_mean + tip_band]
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
    span = high - low

    # The equal-aspect axes get the width their box needs at a 5 in height, the legend
    # (attached to the axes, so it follows them when the aspect narrows them) 4 in more;
    # the file is cropped to its content on saving.
    axes_width = float(np.clip(5.0 * span[0] / span[1], 3.0, 8.0))
    fig = _figure(axes_width + 4.2, 6.0)
    ax = fig.add_subplot()
    ax.set_aspect("equal")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    handles: list[Any] = []
    labels: list[str] = []

    # The reachable disc, faint: context for where the arm could go at all.
    ax.add_patch(Circle((0, 0), reach, fill=False, ls=(0, (2, 3)), lw=0.8, ec="0.65"))
    handles.append(Line2D([], [], ls=(0, (2, 3)), lw=0.8, color="0.65"))
    labels.append(f"reach {reach:g} m")

    if environment.wall is not None:
        handles.append(
            _draw_wall(
                ax,
                environment.wall.point,
                environment.wall.normal,
                float(np.hypot(*span)),
                float(min(span)),
            )
        )
        labels.append("wall (hatched side forbidden)")

    for j, circle in enumerate(environment.obstacles):
        ax.add_patch(
            Circle(
                circle.center,
                circle.radius,
                fc=_tint(_OBSTACLE_COLOR, 0.35),
                ec=_OBSTACLE_COLOR,
                lw=1.5,
                alpha=0.85,
                zorder=3,
            )
        )
        if j == 0:
            handles.append(Patch(fc=_tint(_OBSTACLE_COLOR, 0.35), ec=_OBSTACLE_COLOR))
            labels.append("obstacle" if len(environment.obstacles) == 1 else "obstacles")

    if _is_uncertain(record.tip_std):
        # One ellipse of semi-axes k·(std_x, std_y) a time, all in one opaque tint: the
        # union reads as a single band of uniform shade (semi-transparent patches would
        # darken where neighbours overlap). Only the marginal stds are stored, so the
        # ellipses are axis-aligned.
        band = _tint(_TIP_COLOR, 0.72)
        ellipses = [
            Ellipse((float(m[0]), float(m[1])), 2 * float(b[0]), 2 * float(b[1]))
            for m, b in zip(tip_mean, tip_band, strict=True)
        ]
        ax.add_collection(PatchCollection(ellipses, fc=band, ec="none", zorder=1))
        handles.append(Patch(fc=band))
        labels.append(rf"tip $\mu \pm {_k_text(k)}\sigma$ (per-time ellipses)")
    (line,) = ax.plot(tip_mean[:, 0], tip_mean[:, 1], color=_TIP_COLOR, lw=2, zorder=4)
    handles.append(line)
    labels.append("tip mean path")

    # Target pose first (dashed, underneath), then the arm along the mean joint trajectory,
    # fading in with time; the start pose in its own colour.
    ax.plot(target_pose[:, 0], target_pose[:, 1], "--", color=_TARGET_COLOR, lw=2, zorder=5)
    ax.plot(
        target_pose[-1, 0], target_pose[-1, 1], "x", color=_TARGET_COLOR, ms=10, mew=2, zorder=9
    )
    handles.append(Line2D([], [], ls="--", color=_TARGET_COLOR, lw=2, marker="x", ms=8, mew=2))
    labels.append("target pose $q_f$")
    n_t = len(t)
    instants = np.unique(np.linspace(0, n_t - 1, min(ARM_INSTANTS, n_t)).round().astype(int))
    alphas = np.linspace(0.35, 1.0, len(instants))
    for index, alpha in zip(instants, alphas, strict=True):
        pose = poses[index]
        start = index == instants[0]
        color = _START_COLOR if start else _ARM_COLOR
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
        # The label sits just beyond the tip, radially out from the base, and grows away
        # from it, so it covers neither the arm nor (mostly) the tip path.
        direction = pose[-1] / max(float(np.hypot(*pose[-1])), 1e-12)
        ha = "left" if direction[0] > 0.35 else "right" if direction[0] < -0.35 else "center"
        va = "bottom" if direction[1] > 0.35 else "top" if direction[1] < -0.35 else "center"
        ax.annotate(
            f"{t[index]:.2f} s",
            pose[-1],
            xytext=tuple(7 * direction),
            textcoords="offset points",
            fontsize=8,
            ha=ha,
            va=va,
            color=color,
            zorder=10,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.75},
        )
    ax.plot(0, 0, "s", color="black", ms=8, zorder=8)
    handles.append(Line2D([], [], color=_START_COLOR, lw=3, marker="o", ms=5, mec="white"))
    labels.append("start pose")
    handles.append(Line2D([], [], color=_ARM_COLOR, lw=3, marker="o", ms=5, mec="white"))
    labels.append("arm at mean q(t), labelled t")
    handles.append(Line2D([], [], ls="none", marker="s", color="black", ms=7))
    labels.append("base joint")

    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{problem.name}: workspace")
    ax.legend(
        handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0, fontsize=9
    )
    return fig


def _draw_wall(
    ax: Any, point: Sequence[float], normal: Sequence[float], length: float, depth: float
) -> Any:
    """A thick line for the wall, hatching on its forbidden side (normal . (x - p) < 0)."""
    p = np.asarray(point, dtype=float)
    n = np.asarray(normal, dtype=float)
    n = n / np.hypot(*n)
    along = np.array([-n[1], n[0]])
    # Long enough to cross the whole view from any anchor inside it: the view's diagonal,
    # plus the anchor's distance from the view centre (the anchor may sit at an edge).
    centre = np.array([np.mean(ax.get_xlim()), np.mean(ax.get_ylim())])
    half = length + float(np.hypot(*(p - centre)))
    ends = np.array([p - half * along, p + half * along])
    forbidden = np.array([ends[0], ends[1], ends[1] - 2 * half * n, ends[0] - 2 * half * n])
    strip = np.array([ends[0], ends[1], ends[1] - 0.06 * depth * n, ends[0] - 0.06 * depth * n])
    ax.add_patch(Polygon(forbidden, closed=True, fc="0.93", ec="none", zorder=0))
    ax.add_patch(Polygon(strip, closed=True, fc="none", ec="0.35", lw=0, hatch="///", zorder=2))
    ax.plot(ends[:, 0], ends[:, 1], color="black", lw=3, zorder=2, solid_capstyle="butt")
    return (Patch(fc="0.93", ec="0.35", hatch="///"), Line2D([], [], color="black", lw=3))


def _torques_figure(record: PlanRecord, problem: Problem) -> Figure:
    t = np.asarray(record.time, dtype=float)
    tau = np.asarray(record.torque, dtype=float)
    n = tau.shape[1]
    colors = _colors(n)
    fig = _figure(8.0, 4.5)
    ax = fig.add_subplot()
    for i, color in enumerate(colors):
        ax.plot(t, tau[:, i], color=color, lw=2, label=rf"$\tau_{{{i + 1}}}$")

    # Limits are drawn dashed, once in grey when every joint shares them, per joint in the
    # joint's colour otherwise. A limit far outside the torques (over 3x their largest
    # magnitude) would squash the curves; it is kept out of view and named in a note below.
    limits = [tuple(map(float, pair)) for pair in problem.controls.torque_limits][:n]
    shared = len(set(limits)) == 1
    scale = max(float(np.max(np.abs(tau))) if tau.size else 0.0, 1e-12)
    shown = [0.0]
    off_scale: list[str] = []
    for i, (lo, hi) in enumerate(limits):
        if shared and i > 0:
            break
        color = "0.4" if shared else colors[i]
        who = "torque limits" if shared else rf"$\tau_{{{i + 1}}}$ limits"
        finite = [v for v in (lo, hi) if math.isfinite(v)]
        in_view = [v for v in finite if abs(v) <= 3 * scale]
        for j, value in enumerate(in_view):
            label = f"{who} [{lo:g}, {hi:g}] N m" if j == 0 else None
            ax.axhline(value, color=color, ls="--", lw=1.3, label=label)
        shown += in_view
        off_scale += [
            f"{who.replace('limits', side)} limit {value:g} N m"
            for side, value in (("lower", lo), ("upper", hi))
            if math.isfinite(value) and value not in in_view
        ]
    ax.axhline(0.0, color="0.7", lw=0.8, zorder=0)
    data_low, data_high = (float(tau.min()), float(tau.max())) if tau.size else (0.0, 0.0)
    low, high = min(data_low, *shown), max(data_high, *shown)
    margin = 0.08 * max(high - low, 1e-9)
    ax.set_ylim(low - margin, high + margin)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(r"torque $\tau$ [N m]")
    ax.grid(True, alpha=0.3)
    ax.set_title(_title(problem, "joint torques", record))
    if off_scale:
        fig.supxlabel(
            "; ".join(off_scale) + " (off scale)", fontsize=8, style="italic", color="0.3"
        )
    fig.legend(loc="outside right upper")
    return fig


def _sobol_arrays(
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


def _sobol_figure(
    section: Mapping[str, Any], default_paths: tuple[str, ...], problem: Problem
) -> Figure:
    outputs, paths, first, total = _sobol_arrays(section, default_paths)
    n_o, n_p = first.shape
    colors = _colors(max(n_p, 1))
    fig = _figure(float(np.clip(2.5 + 0.3 * n_o * max(2 * n_p, 1), 5.0, 12.0)) + 2.5, 4.8)
    ax = fig.add_subplot()
    centers = np.arange(n_o)
    bar = 0.8 / max(2 * n_p, 1)
    for p, (path, color) in enumerate(zip(paths, colors, strict=True)):
        offset = (2 * p - n_p + 0.5) * bar
        bars_first = ax.bar(
            centers + offset, first[:, p], bar, color=color, ec=color, label=f"{path}: first-order"
        )
        bars_total = ax.bar(
            centers + offset + bar,
            total[:, p],
            bar,
            color=_tint(color, 0.6),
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


# --------------------------------------------------------------------------- Pareto


LABEL_CLUSTER = 0.1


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


def plot_pareto(
    efforts: ArrayLike,
    terminal_stds: ArrayLike,
    weights: ArrayLike,
    nondominated_mask: ArrayLike,
    out_path: str | os.PathLike[str],
    reference_points: Sequence[tuple[str, float, float]] | None = None,
    title: str = "",
) -> list[Path]:
    """The effort / terminal-variance trade-off of a sweep; returns [out_path].

    efforts (n,) [(N m)²]; terminal_stds (n,) the norm ||σ_e(t_f)|| [m], or (n, 2) the std
    (σ_x, σ_y) whose norm sqrt(σ_x² + σ_y²) is plotted; weights (n,) the effort weight w of
    each point (its label); nondominated_mask (n,) bool. Non-dominated points are joined
    in order of effort; dominated ones are grey; points with a non-finite effort or std
    (not solved) are left out. reference_points: (label, effort, std norm) triples drawn
    as distinct markers, with a note under the axes that they are for reference only.
    """
    effort = np.asarray(efforts, dtype=float).reshape(-1)
    std = np.asarray(terminal_stds, dtype=float)
    if std.ndim == 2:
        std = np.hypot(std[:, 0], std[:, 1]) if std.shape[1] == 2 else std.reshape(-1)
    std = std.reshape(-1)
    weight = np.asarray(weights, dtype=float).reshape(-1)
    front = np.asarray(nondominated_mask, dtype=bool).reshape(-1)
    if not effort.shape == std.shape == weight.shape == front.shape:
        raise ValueError(
            f"efforts {effort.shape}, terminal_stds {std.shape}, weights {weight.shape} and "
            f"nondominated_mask {front.shape} must have one entry a point"
        )
    solved = np.isfinite(effort) & np.isfinite(std)

    fig = _figure(8.5, 5.5)
    ax = fig.add_subplot()
    dominated = solved & ~front
    if np.any(dominated):
        ax.scatter(
            effort[dominated], std[dominated], s=36, color="0.65", zorder=3, label="dominated"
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
            label="non-dominated (Pareto front)",
        )
    # Nothing lies below-left of the non-dominated points (that is what non-dominated
    # means), so their labels go there; dominated points are labelled above-right, away
    # from the front. Points closer than LABEL_CLUSTER (in axis-normalised units) share one
    # label "w=a…b", so that no two labels overlap.
    for group in _label_groups(effort, std, solved, front):
        first = group[0]
        text = (
            f"w={weight[first]:.3g}"
            if len(group) == 1
            else f"w={weight[group[0]]:.3g}…{weight[group[-1]]:.3g}"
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
    return [_save(fig, out_path)]


# --------------------------------------------------------------------------- convergence


def plot_convergence(
    orders: ArrayLike,
    errors_dict: Mapping[str, ArrayLike],
    out_path: str | os.PathLike[str],
    title: str,
    *,
    ylabel: str = "error",
) -> list[Path]:
    """Error against gPC order, log scale, one line per key; returns [out_path].

    orders (n,) polynomial orders; errors_dict maps a name to its errors (n,), one per
    order. Zero, negative or non-finite errors are left out (a log scale cannot show
    them); with no positive error at all the scale stays linear.
    """
    order = np.asarray(orders, dtype=float).reshape(-1)
    fig = _figure(7.5, 4.8)
    ax = fig.add_subplot()
    any_positive = False
    markers = ["o", "s", "^", "D", "v", "P", "X", "*"]
    for j, (name, values) in enumerate(errors_dict.items()):
        error = np.asarray(values, dtype=float).reshape(-1)
        if error.shape != order.shape:
            raise ValueError(
                f"errors_dict[{name!r}]: {error.shape[0]} errors for {order.shape[0]} orders"
            )
        shown = np.where(np.isfinite(error) & (error > 0), error, np.nan)
        any_positive |= bool(np.any(np.isfinite(shown)))
        ax.plot(order, shown, marker=markers[j % len(markers)], lw=1.6, label=str(name))
    if any_positive:
        ax.set_yscale("log")
    else:
        ax.text(
            0.5,
            0.5,
            "no positive errors to show",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="0.4",
        )
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("gPC order $p_o$")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="major", alpha=0.3)
    ax.grid(True, which="minor", alpha=0.1)
    ax.set_title(title)
    if errors_dict:
        fig.legend(loc="outside right upper", fontsize=9)
    return [_save(fig, out_path)]
