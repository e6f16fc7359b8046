"""Error against gPC order: one line a named error series, on a log scale.

Zero, negative or non-finite errors are left out (a log scale cannot show them); with no
positive error at all the scale stays linear and the axes say so.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.ticker import MaxNLocator
from numpy.typing import ArrayLike

from motionuq.output.figures.style import figure, save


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
    fig = figure(7.5, 4.8)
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
    return [save(fig, out_path)]
