"""Helpers of the figure tests (not a test module): the Figure objects a plotting call
hands to `save`, what an artist draws (in data coordinates), and the pixels of a render.

A figure test checks what is drawn, not the bytes of a PNG: the artists' data against
the record (or an independent computation), and pixel colours where a band must be.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.colors import to_rgb, to_rgba
from matplotlib.figure import Figure
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment
from scipy.spatial.transform import Rotation

# One level of an 8-bit channel for the colour's own conversion and one for compositing.
PIXEL_TOLERANCE = 2.0 / 255.0
CLEAR_RADIUS = 2  # px: a probe counts only if this square around it is free of all else


def captured(module: ModuleType, call: Callable[[], Any]) -> tuple[Any, dict[str, Figure]]:
    """(call(), {file name: Figure}) of every figure `module`'s `save` writes during the
    call; each file is written as usual (the real `save` runs)."""
    figures: dict[str, Figure] = {}
    real = module.save

    def keep(fig: Figure, path: Any, **options: Any) -> Path:
        figures[Path(path).name] = fig
        return real(fig, path, **options)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(module, "save", keep)
        result = call()
    return result, figures


def stick_figure(model: Any, frame: str, offset: Any, q: NDArray) -> NDArray:
    """A robot's stick figure (..., n + 2, 3) [m] at joint angles q (..., n), by Pinocchio:
    the base (world origin), the origin of every joint of `model` (a pinocchio.Model of
    the planned joints, its oMi) and the tip: `frame`'s placement applied to `offset`."""
    data = model.createData()
    frame_id = model.getFrameId(frame)
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, q.shape[-1])
    out = np.zeros((len(flat), model.njoints + 1, 3))
    for k, pose in enumerate(flat):
        pin.forwardKinematics(model, data, pose)
        out[k, 1:-1] = [data.oMi[j].translation for j in range(1, model.njoints)]
        placement = pin.updateFramePlacement(model, data, frame_id)
        out[k, -1] = placement.translation + placement.rotation @ np.asarray(offset, dtype=float)
    return out.reshape(*q.shape[:-1], model.njoints + 1, 3)


def box_edges_by_scipy(box: Any) -> NDArray:
    """A box's 12 edges (12, 2, 3) [m]: its corners centre + R·(±size/2), R from the rpy by
    scipy's extrinsic x-y-z Euler angles (R = Rz(yaw) Ry(pitch) Rx(roll), URDF's rpy,
    docs/problem-file.md), joined where they differ in one sign."""
    rotation = Rotation.from_euler("xyz", box.rpy).as_matrix()
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    corners = np.asarray(box.center) + (signs * np.asarray(box.size) / 2) @ rotation.T
    return np.array([[corners[i], corners[j]] for i, j in itertools.combinations(range(8), 2)
                     if np.sum(signs[i] != signs[j]) == 1])  # fmt: skip


def match_segments(drawn: NDArray, expected: NDArray, tolerance: float) -> None:
    """Assert that the segments `drawn` (m, 2, d) are `expected` (m, 2, d) in some order,
    either end first: each drawn segment is paired with one expected segment (an optimal
    assignment on the larger end distance) and every pair agrees to `tolerance`."""
    drawn, expected = np.asarray(drawn, dtype=float), np.asarray(expected, dtype=float)
    assert drawn.shape == expected.shape, (drawn.shape, expected.shape)

    def gap(a: NDArray, b: NDArray) -> NDArray:  # (m, m): the larger end distance
        return np.maximum(np.linalg.norm(a[:, None, 0] - b[None, :, 0], axis=-1),
                          np.linalg.norm(a[:, None, 1] - b[None, :, 1], axis=-1))  # fmt: skip

    cost = np.minimum(gap(drawn, expected), gap(drawn, expected[:, ::-1]))
    rows, cols = linear_sum_assignment(cost)
    worst = float(np.max(cost[rows, cols])) if len(rows) else 0.0
    assert worst <= tolerance, f"a drawn segment is {worst:.3g} from its expected one"


def lines(ax: Axes, *, color: Any = None, marker: str | None = None, linestyle: str | None = None
          ) -> list[Any]:  # fmt: skip
    """The axes' lines (Line2D or Line3D) of that colour, marker and line style (None: any)."""
    found = []
    for line in ax.get_lines():
        if color is not None and to_rgba(line.get_color()) != to_rgba(color):
            continue
        if marker is not None and line.get_marker() != marker:
            continue
        if linestyle is not None and line.get_linestyle() != linestyle:
            continue
        found.append(line)
    return found


def png_pixels(path: Path) -> NDArray:
    """A PNG file's pixels: RGB (H, W, 3) in [0, 1] (matplotlib's reader, no pyplot)."""
    from matplotlib.image import imread

    return np.asarray(imread(path))[..., :3]


def share_of(image: NDArray, color: Any) -> float:
    """The share of an image's pixels (H, W, 3) that show `color` to `PIXEL_TOLERANCE`."""
    close = np.all(np.abs(image - np.asarray(to_rgb(color))) <= PIXEL_TOLERANCE, axis=-1)
    return float(close.mean())


def render(fig: Figure) -> NDArray:
    """The figure drawn on its Agg canvas: RGB (H, W, 3) in [0, 1]."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3] / 255.0


def pixel_of(ax: Axes, points: NDArray) -> NDArray:
    """(row, column) (m, 2) of the canvas pixels where data points (m, 2) of `ax` land
    (display y counts from the bottom, rows from the top)."""
    height = ax.figure.canvas.get_width_height(physical=True)[1]
    display = ax.transData.transform(np.asarray(points, dtype=float))
    return np.column_stack([np.floor(height - display[:, 1]), np.floor(display[:, 0])]).astype(int)


def composited(color: Any, background: Any) -> NDArray:
    """The RGB (3,) that a colour of opacity alpha shows over an opaque background:
    alpha·colour + (1 - alpha)·background (the "over" operator)."""
    r, g, b, alpha = to_rgba(color)
    return alpha * np.array([r, g, b]) + (1 - alpha) * np.asarray(to_rgb(background))


def inside_points(
    ax: Axes,
    centres: NDArray,
    halves: NDArray,
    fractions: tuple[float, ...] = (0.45, 0.7),
    margin: float = 3.0,
) -> NDArray:
    """Data points (m, 2) that lie inside a band of `ax`: from each centre (n, 2) a
    fraction of its half-extent (n, 2) along either axis, either way; kept only where the
    point is at least `margin` pixels inside the band's edge and away from its centre
    (the transforms of the last draw)."""
    centres, halves = np.asarray(centres, dtype=float), np.asarray(halves, dtype=float)
    kept = []
    for d in (0, 1):
        step = np.zeros_like(halves)
        step[:, d] = halves[:, d]
        size = np.abs(ax.transData.transform(centres + step) - ax.transData.transform(centres))
        size = np.linalg.norm(size, axis=1)  # the half-extent [px]
        for fraction in fractions:
            ok = (1 - fraction) * size >= margin
            ok &= fraction * size >= margin
            for sign in (-1, 1):
                kept.append((centres + sign * fraction * step)[ok])
    return np.concatenate(kept)


def assert_band_shows(fig: Figure, bands: list[tuple[Axes, Artist, NDArray, NDArray]],
                      minimum: int = 8) -> None:  # fmt: skip
    """Each band is seen where it must be: `bands` holds (axes, band artist, centres
    (n, 2), half-extents (n, 2)) in data coordinates. At the `inside_points` of each, a
    probe is clear where, rendered again with every band hidden, the square of
    `CLEAR_RADIUS` around it shows the axes' background alone (nothing else is drawn
    there, above or below the band); every clear probe must show the band's face colour
    composited over the background, to `PIXEL_TOLERANCE` a channel, and each axes needs
    at least `minimum` clear probes (so that the check cannot pass by finding none).
    A blank figure, a band left out or drawn too small fails."""
    # Constrained layout may move the axes on a second draw: draw until the view settles.
    full = render(fig)
    for _ in range(3):
        settled = [ax.transData.transform([[0.0, 0.0], [1.0, 1.0]]) for ax, *_ in bands]
        full = render(fig)
        moved = [ax.transData.transform([[0.0, 0.0], [1.0, 1.0]]) for ax, *_ in bands]
        # identity: the same transform evaluated after two draws
        if all(np.array_equal(a, b) for a, b in zip(settled, moved, strict=True)):
            break
    points = [inside_points(ax, centres, halves) for ax, _, centres, halves in bands]
    where = [pixel_of(ax, p) for (ax, *_), p in zip(bands, points, strict=True)]
    shown = [band.get_visible() for _, band, *_ in bands]
    for _, band, *_ in bands:
        band.set_visible(False)
    try:
        hidden = render(fig)
        for (ax, *_), p, before in zip(bands, points, where, strict=True):
            assert np.array_equal(pixel_of(ax, p), before)  # exact: pixel indices
    finally:
        for (_, band, *_), visible in zip(bands, shown, strict=True):
            band.set_visible(visible)
    r = CLEAR_RADIUS
    for (ax, band, *_), pixels in zip(bands, where, strict=True):
        background = np.asarray(to_rgb(ax.get_facecolor()))
        clear = np.array([
            np.all(np.abs(hidden[i - r:i + r + 1, j - r:j + r + 1] - background)
                   <= PIXEL_TOLERANCE)
            for i, j in pixels
        ], dtype=bool)  # fmt: skip
        assert clear.sum() >= minimum, f"{ax.get_title()}: {clear.sum()} clear probes"
        expected = composited(band.get_facecolor()[0], background)
        assert np.max(np.abs(expected - background)) > 0.1, "the band is the background"
        colours = full[pixels[clear, 0], pixels[clear, 1]]
        wrong = np.max(np.abs(colours - expected), axis=1) > PIXEL_TOLERANCE
        assert not np.any(wrong), (
            f"{ax.get_title()}: {wrong.sum()} of {clear.sum()} probes inside the band do "
            f"not show its colour {expected.round(3)}: {colours[wrong][:3].round(3)}"
        )
