"""The space of a spatial robot [m]: obstacles, half-spaces, the tip path with its band, and
the robot as a stick figure, in a 3-D view and three orthographic projections.

Four panels: a perspective 3-D view and the projections onto x-y (top view, seen from
above), x-z (front, seen along +y) and y-z (side, seen along +x). Each shows:

- the obstacles: balls (a wireframe in 3-D, their outline circles in the projections)
  and boxes (their 12 edges, rotated by their rpy, in every panel);
- the half-spaces (the allowed side is the normal's): in 3-D a translucent square patch
  of their plane around the view's centre, as wide as the view; in a
  projection whose view direction lies in the plane, the plane is a line: drawn thick,
  with its forbidden side shaded; a plane seen face-on covers the whole view and is left
  out of that panel;
- the tip's mean path and its mean ± k·std band: in 3-D the per-time segments mean ± k·std
  along each axis, in a projection the per-time axis-aligned ellipses of semi-axes
  k·(std_a, std_b) (only the marginal stds are stored), all in one opaque tint;
- the robot along its mean joint trajectory at `ARM_INSTANTS` times (the start pose in its
  own colour, later poses darker), a polyline through the base (the world origin), every
  planned joint's origin and the tip (the model's `joint_origins`); the target pose q_f
  dashed. A model without `joint_origins` gets the tip path alone.

Every panel has equal axis scales and the same extent: everything drawn (robot, target,
band, obstacles) padded by 10 % of the reach.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Ellipse, Patch, Polygon
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection
from numpy.typing import NDArray

from motionuq.models import ArmModel, build_model
from motionuq.models.base import HasJointOrigins
from motionuq.models.urdf.environment import rotation_from_rpy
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
from motionuq.spec import Problem
from motionuq.spec.schema import Box, HalfSpace, Sphere

ARM_INSTANTS = 5  # robot poses drawn, start and end included
PAD = 0.1  # of the reach, around everything drawn
# The projections: (panel title, horizontal axis, vertical axis) with axes 0, 1, 2 = x, y, z.
PROJECTIONS = (("top view (x-y)", 0, 1), ("front view (x-z)", 0, 2), ("side view (y-z)", 1, 2))
AXIS_NAMES = "xyz"
# The 12 edges of the unit cube [-1, 1]^3, as pairs of corner indices (bits x, y, z).
_CORNERS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)]) * 2 - 1
_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8)
          if np.sum(_CORNERS[a] != _CORNERS[b]) == 1]  # fmt: skip

LegendEntries = list[tuple[Any, str]]


def robot_points(model: ArmModel, q: NDArray) -> NDArray | None:
    """The stick figure (..., n + 2, 3) [m] of the nominal robot at joint angles q (..., n):
    the base (world origin), the n joint origins and the tip; None when the model cannot
    place its joints (no `joint_origins`)."""
    if not isinstance(model, HasJointOrigins):
        return None
    origins = np.asarray(model.joint_origins(np.asarray(q, dtype=float)), dtype=float)
    base = np.zeros((*origins.shape[:-2], 1, 3))
    return np.concatenate([base, origins], axis=-2)


def box_edges(box: Box) -> NDArray:
    """The 12 edges (12, 2, 3) [m] of a box (its centre, full edge lengths and rpy)."""
    rotation = rotation_from_rpy(*box.rpy)
    half = 0.5 * np.asarray(box.size, dtype=float)
    corners = np.asarray(box.center, dtype=float) + (_CORNERS * half) @ rotation.T
    return np.array([[corners[a], corners[b]] for a, b in _EDGES])


def half_space_patch(half_space: HalfSpace, centre: NDArray, side: float) -> NDArray:
    """The corners (4, 3) [m] of a square of the half-space's plane, of side `side` [m],
    centred on the projection of `centre` (3,) onto the plane."""
    point = np.asarray(half_space.point, dtype=float)
    normal = np.asarray(half_space.normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    middle = centre - np.dot(centre - point, normal) * normal
    # Two unit vectors in the plane: the world axis least aligned with the normal, made
    # orthogonal to it, and their cross product.
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = helper - np.dot(helper, normal) * normal
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    h = side / 2
    return np.array([middle + h * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1),
                                                                    (-1, 1))])


def view_cube(
    tip_low: NDArray, tip_high: NDArray, target: NDArray, poses: NDArray | None,
    spheres: list[Sphere], boxes: list[NDArray], reach: float,
) -> tuple[NDArray, float]:
    """The centre (3,) and half side [m] of the one cube every panel shows: the band's ends
    tip_low, tip_high (n_t, 3), the target pose, the snapshot poses (or None), the base,
    the balls and the box edges, padded by PAD * reach."""
    cloud = [tip_low, tip_high, target.reshape(-1, 3), np.zeros((1, 3))]
    if poses is not None:
        cloud.append(poses.reshape(-1, 3))
    cloud += [np.asarray(s.center) + np.array([[-s.radius] * 3, [s.radius] * 3]) for s in spheres]
    cloud += [edges.reshape(-1, 3) for edges in boxes]
    points = np.concatenate(cloud)
    low = np.nanmin(points, axis=0) - PAD * reach
    high = np.nanmax(points, axis=0) + PAD * reach
    return (low + high) / 2, float(np.max(high - low)) / 2


@dataclass(frozen=True)
class Scene:
    """What the spatial workspace shows, from a record and its problem (`scene_of`), for
    the figure and its HTML page alike: the grid t (n_t,) [s]; the tip mean and its band
    half-lengths k·std (n_t, 3) [m]; the snapshot grid indices (m,) and the robot's stick
    figures there (m, n + 2, 3) (None without `joint_origins`); the target pose (n + 2, 3)
    or its tip alone (1, 3); the balls and the box edges (n_box, 12, 2, 3); the view
    cube's centre (3,) and half side [m]."""

    model: ArmModel
    t: NDArray
    tip_mean: NDArray
    tip_band: NDArray
    instants: NDArray
    poses: NDArray | None
    target: NDArray
    spheres: list[Sphere]
    boxes: list[NDArray]
    centre: NDArray
    half: float


def scene_of(record: PlanRecord, problem: Problem, k: float) -> Scene:
    """The `Scene` of `record` (module docstring); bands of k·std."""
    model = build_model(problem)
    t = np.asarray(record.time, dtype=float)
    tip_mean = np.asarray(record.tip_mean, dtype=float)
    tip_band = k * np.asarray(record.tip_std, dtype=float)
    instants = np.unique(np.linspace(0, len(t) - 1, min(ARM_INSTANTS, len(t))).round())
    instants = instants.astype(int)
    poses = robot_points(model, np.asarray(record.q_mean, dtype=float)[instants])
    qf = np.asarray(problem.task.qf, dtype=float)
    target = robot_points(model, qf)
    if target is None:
        target = np.asarray(model.tip_at(qf))[None]
    obstacles = problem.environment.obstacles
    spheres = [o for o in obstacles if isinstance(o, Sphere)]
    boxes = [box_edges(o) for o in obstacles if isinstance(o, Box)]
    centre, half = view_cube(tip_mean - tip_band, tip_mean + tip_band, target, poses, spheres,
                             boxes, float(model.reach))  # fmt: skip
    return Scene(model, t, tip_mean, tip_band, instants, poses, target, spheres, boxes, centre,
                 half)  # fmt: skip


def workspace3d_figure(record: PlanRecord, problem: Problem, k: float) -> Figure:
    """The spatial workspace figure of `record` (module docstring); bands of k·std."""
    scene = scene_of(record, problem, k)
    t, tip_mean, tip_band = scene.t, scene.tip_mean, scene.tip_band
    instants, poses, target = scene.instants, scene.poses, scene.target
    spheres, boxes, centre, half = scene.spheres, scene.boxes, scene.centre, scene.half
    band = is_uncertain(record.tip_std)
    environment = problem.environment

    fig = figure(13.0, 11.0)
    grid = fig.add_gridspec(2, 2)
    ax3 = fig.add_subplot(grid[0, 0], projection="3d")
    legend: LegendEntries = []
    legend += _draw_half_spaces_3d(ax3, environment.half_spaces, centre, 2 * half)
    legend += _draw_obstacles_3d(ax3, spheres, boxes)
    legend += _draw_tip_3d(ax3, tip_mean, tip_band, k, band=band)
    legend += _draw_robot_3d(ax3, t[instants], poses, target)
    for set_lim, c in zip((ax3.set_xlim, ax3.set_ylim, ax3.set_zlim), centre, strict=True):
        set_lim(c - half, c + half)
    ax3.set_box_aspect((1, 1, 1))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view")
    ax3.view_init(elev=25, azim=-60)

    for (name, a, b), cell in zip(PROJECTIONS, (grid[0, 1], grid[1, 0], grid[1, 1]),
                                  strict=True):  # fmt: skip
        ax = fig.add_subplot(cell)
        _draw_half_spaces_2d(ax, environment.half_spaces, a, b, centre, half)
        _draw_obstacles_2d(ax, spheres, boxes, a, b)
        _draw_tip_2d(ax, tip_mean, tip_band, a, b, band=band)
        _draw_robot_2d(ax, poses, target, a, b)
        ax.set_xlim(centre[a] - half, centre[a] + half)
        ax.set_ylim(centre[b] - half, centre[b] + half)
        ax.set_aspect("equal")
        ax.set_xlabel(f"{AXIS_NAMES[a]} [m]")
        ax.set_ylabel(f"{AXIS_NAMES[b]} [m]")
        ax.grid(True, alpha=0.3)
        ax.set_title(name)
    fig.suptitle(f"{problem.name}: workspace")
    fig.legend(
        [handle for handle, _ in legend],
        [label for _, label in legend],
        loc="outside lower center",
        ncols=min(4, len(legend)) or 1,
        fontsize=9,
    )
    return fig


# ---------------------------------------------------------------------------- 3-D view


def _draw_half_spaces_3d(
    ax: Axes, half_spaces: tuple[HalfSpace, ...], centre: NDArray, side: float
) -> LegendEntries:
    """Each half-space's plane as a translucent square of side `side` [m] around the
    projection of the view's centre (3,) onto it."""
    for half_space in half_spaces:
        corners = half_space_patch(half_space, centre, side)
        ax.add_collection3d(
            Poly3DCollection([corners], facecolor="0.6", edgecolor="0.35", alpha=0.25)
        )
    if not half_spaces:
        return []
    label = "half-space plane" if len(half_spaces) == 1 else "half-space planes"
    return [(Patch(fc="0.6", ec="0.35", alpha=0.4), f"{label} (normal side allowed)")]


def _sphere_mesh(sphere: Sphere, n: int = 13) -> tuple[NDArray, NDArray, NDArray]:
    """x, y, z (n, 2n) [m] of a latitude-longitude mesh of a ball's surface."""
    polar, azimuth = np.meshgrid(np.linspace(0, np.pi, n), np.linspace(0, 2 * np.pi, 2 * n),
                                 indexing="ij")  # fmt: skip
    c, r = np.asarray(sphere.center, dtype=float), float(sphere.radius)
    return (c[0] + r * np.sin(polar) * np.cos(azimuth),
            c[1] + r * np.sin(polar) * np.sin(azimuth),
            c[2] + r * np.cos(polar))  # fmt: skip


def _draw_obstacles_3d(ax: Axes, spheres: list[Sphere], boxes: list[NDArray]) -> LegendEntries:
    """Balls as wireframes, boxes as their edges; one legend entry for all."""
    for sphere in spheres:
        ax.plot_wireframe(*_sphere_mesh(sphere), color=OBSTACLE_COLOR, lw=0.6, alpha=0.8)
    for edges in boxes:
        ax.add_collection3d(Line3DCollection(edges, colors=OBSTACLE_COLOR, linewidths=1.5))
    if not spheres and not boxes:
        return []
    label = "obstacle" if len(spheres) + len(boxes) == 1 else "obstacles"
    return [(Patch(fc=tint(OBSTACLE_COLOR, 0.35), ec=OBSTACLE_COLOR), label)]


def _draw_tip_3d(ax: Axes, tip_mean: NDArray, tip_band: NDArray, k: float, *, band: bool
                 ) -> LegendEntries:  # fmt: skip
    """The tip's mean path (n_t, 3) and, with `band`, the per-time segments mean ± k·std
    along x, y and z (`tip_band` (n_t, 3) the half-lengths)."""
    entries: LegendEntries = []
    if band:
        shade = tint(TIP_COLOR, 0.55)
        segments = []
        for axis in range(3):
            offset = np.zeros_like(tip_band)
            offset[:, axis] = tip_band[:, axis]
            segments += list(np.stack([tip_mean - offset, tip_mean + offset], axis=1))
        ax.add_collection3d(Line3DCollection(segments, colors=[shade], linewidths=1.0))
        entries.append((Line2D([], [], color=shade, lw=3),
                        rf"tip $\mu \pm {k_text(k)}\sigma$ (per time and axis)"))  # fmt: skip
    ax.plot(*tip_mean.T, color=TIP_COLOR, lw=2)
    entries.append((Line2D([], [], color=TIP_COLOR, lw=2), "tip mean path"))
    return entries


def _pose_style(index: int, count: int) -> tuple[Any, float]:
    """Colour and opacity of the index-th of count poses: the start its own colour, later
    ones darker with time."""
    if index == 0:
        return START_COLOR, 1.0
    return ARM_COLOR, float(np.linspace(0.35, 1.0, count)[index])


def _draw_robot_3d(ax: Axes, times: NDArray, poses: NDArray | None, target: NDArray
                   ) -> LegendEntries:  # fmt: skip
    """The target pose dashed (or its tip), then the robot at the chosen times, each pose
    labelled with its time t [s] at its tip; the base a black square."""
    ax.plot(*target.T, "--", color=TARGET_COLOR, lw=1.8)
    ax.plot(*target[-1], "x", color=TARGET_COLOR, ms=9, mew=2)
    entries: LegendEntries = [
        (Line2D([], [], ls="--", color=TARGET_COLOR, lw=2, marker="x", ms=8, mew=2),
         "target pose $q_f$" if len(target) > 1 else "target tip"),
    ]  # fmt: skip
    if poses is None:
        return entries
    for i, (time, pose) in enumerate(zip(times, poses, strict=True)):
        color, alpha = _pose_style(i, len(poses))
        ax.plot(*pose.T, "-o", color=color, lw=2.5, ms=3.5, alpha=alpha)
        ax.text(*pose[-1], f" {time:.2f} s", fontsize=7, color=color)
    ax.plot([0], [0], [0], "s", color="black", ms=7)
    entries += [
        (Line2D([], [], color=START_COLOR, lw=3, marker="o", ms=5), "start pose"),
        (Line2D([], [], color=ARM_COLOR, lw=3, marker="o", ms=5),
         "robot at mean q(t): base, joint origins, tip"),
        (Line2D([], [], ls="none", marker="s", color="black", ms=7), "base"),
    ]  # fmt: skip
    return entries


# ---------------------------------------------------------------------------- projections


def _draw_half_spaces_2d(
    ax: Axes, half_spaces: tuple[HalfSpace, ...], a: int, b: int, centre: NDArray, half: float
) -> None:
    """The half-spaces seen edge-on in the projection onto axes (a, b) (normal without a
    component along the dropped axis): a thick line, the forbidden side shaded; the view
    is the square of half-side `half` [m] around `centre` (3,)."""
    dropped = 3 - a - b
    for half_space in half_spaces:
        normal = np.asarray(half_space.normal, dtype=float)
        normal = normal / np.linalg.norm(normal)
        if abs(normal[dropped]) > 1e-9:  # face-on or oblique: it covers the view
            continue
        n2 = normal[[a, b]] / np.linalg.norm(normal[[a, b]])
        p2 = np.asarray(half_space.point, dtype=float)[[a, b]]
        along = np.array([-n2[1], n2[0]])
        # Through the point nearest the view's centre, long enough to cross the view.
        middle = p2 + np.dot(centre[[a, b]] - p2, along) * along
        length = 4 * half
        ends = np.array([middle - length * along, middle + length * along])
        forbidden = np.array([ends[0], ends[1], ends[1] - length * n2, ends[0] - length * n2])
        ax.add_patch(Polygon(forbidden, closed=True, fc="0.9", ec="none", zorder=0))
        ax.plot(ends[:, 0], ends[:, 1], color="0.2", lw=2.5, zorder=1)


def _draw_obstacles_2d(
    ax: Axes, spheres: list[Sphere], boxes: list[NDArray], a: int, b: int
) -> None:
    """Ball outlines (filled) and the projected box edges on axes (a, b)."""
    face = tint(OBSTACLE_COLOR, 0.35)
    for sphere in spheres:
        c = np.asarray(sphere.center, dtype=float)
        ax.add_patch(Circle((c[a], c[b]), float(sphere.radius), fc=face, ec=OBSTACLE_COLOR,
                            lw=1.5, alpha=0.85, zorder=3))  # fmt: skip
    for edges in boxes:
        ax.add_collection(LineCollection(edges[..., [a, b]], colors=OBSTACLE_COLOR,
                                         linewidths=1.5, zorder=3))  # fmt: skip


def _draw_tip_2d(
    ax: Axes, tip_mean: NDArray, tip_band: NDArray, a: int, b: int, *, band: bool
) -> None:
    """The projected mean path and, with `band`, the per-time ellipses of semi-axes
    k·(std_a, std_b), in one opaque tint (the union reads as a band)."""
    if band:
        ellipses = [Ellipse((m[a], m[b]), 2 * float(s[a]), 2 * float(s[b]))
                    for m, s in zip(tip_mean, tip_band, strict=True)]  # fmt: skip
        ax.add_collection(PatchCollection(ellipses, fc=tint(TIP_COLOR, 0.72), ec="none",
                                          zorder=2))  # fmt: skip
    ax.plot(tip_mean[:, a], tip_mean[:, b], color=TIP_COLOR, lw=2, zorder=4)


def _draw_robot_2d(ax: Axes, poses: NDArray | None, target: NDArray, a: int, b: int) -> None:
    """The projected target pose (dashed) and robot poses, the base a black square."""
    ax.plot(target[:, a], target[:, b], "--", color=TARGET_COLOR, lw=1.8, zorder=5)
    ax.plot(target[-1, a], target[-1, b], "x", color=TARGET_COLOR, ms=9, mew=2, zorder=9)
    if poses is None:
        return
    for i, pose in enumerate(poses):
        color, alpha = _pose_style(i, len(poses))
        ax.plot(pose[:, a], pose[:, b], "-o", color=color, lw=2.5, ms=3.5, alpha=alpha,
                mec="white", mew=0.6, zorder=6)  # fmt: skip
    ax.plot(0, 0, "s", color="black", ms=7, zorder=8)
