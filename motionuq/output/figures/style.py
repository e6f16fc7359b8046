"""What every figure shares: the Agg figure, the atomic PNG save, colours and title texts.

Each figure is a `matplotlib.figure.Figure` on its own Agg canvas, never pyplot, so
nothing global (backend, rcParams, open figures) changes in the caller. Layout is
matplotlib's constrained layout; every file is a PNG at `DPI`, written atomically
(`motionuq.output.atomic`), so a reader never sees half a figure.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from motionuq.output.atomic import atomic_path
from motionuq.records import PlanRecord
from motionuq.spec import Problem

DPI = 150
BAND_ALPHA = 0.2  # opacity of the mean ± k·std bands
START_COLOR = "tab:green"
TARGET_COLOR = "tab:red"
ARM_COLOR = "#1f3b73"
TIP_COLOR = "tab:blue"
OBSTACLE_COLOR = "tab:orange"


def figure(width: float, height: float) -> Figure:
    """A figure [in] on its own Agg canvas with constrained layout (no pyplot state)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | os.PathLike[str], *, crop: bool = False) -> Path:
    """Write `fig` as PNG at `DPI` to `path` atomically, creating its folder; returns it.

    `crop` trims the figure to its content (for equal-aspect axes that leave margins).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, open(tmp, "xb") as handle:
        fig.savefig(
            handle,
            format="png",
            dpi=DPI,
            **({"bbox_inches": "tight", "pad_inches": 0.1} if crop else {}),
        )
    return path


def colors(n: int) -> list[tuple[float, float, float]]:
    """n distinct colours: tab10 up to ten, tab20 beyond (cycled past twenty)."""
    cmap = mpl.colormaps["tab10" if n <= 10 else "tab20"]
    return [to_rgb(cmap(i % cmap.N)) for i in range(n)]


def tint(color: Any, amount: float) -> tuple[float, float, float]:
    """`color` blended towards white; amount 0 keeps it, 1 gives white."""
    r, g, b = to_rgb(color)
    return (r + (1 - r) * amount, g + (1 - g) * amount, b + (1 - b) * amount)


def effort_text(value: Any) -> str | None:
    """'J = 2770 (N m)²' of an effort, or None if it is missing or not finite."""
    try:
        effort = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(effort):
        return None
    number = f"{effort:.0f}" if abs(effort) >= 100 else f"{effort:.3g}"
    return f"J = {number} (N m)²"


def std_text(std: ArrayLike) -> str:
    """'σ_e(t_f) = [0.191, 0.133] m' of the terminal tip-error std (n_dim,)."""
    values = ", ".join(f"{v:.3g}" for v in np.ravel(np.asarray(std, dtype=float)))
    return rf"$\sigma_{{e(t_f)}}$ = [{values}] m"


def k_text(k: float) -> str:
    """The factor k of 'mean ± k·σ' in a label: empty for k = 1."""
    return "" if k == 1 else f"{k:g}"


def is_uncertain(*stds: NDArray) -> bool:
    """Whether any std is positive somewhere (a deterministic record has std = 0)."""
    return any(bool(np.any(np.asarray(s) > 0)) for s in stds)


def title(problem: Problem, what: str, record: PlanRecord) -> str:
    """'NAME: what  (J = ... (N m)²)', the effort left out when the record has none."""
    text = f"{problem.name}: {what}"
    effort = effort_text(record.objective.get("effort"))
    return f"{text}  ({effort})" if effort else text
