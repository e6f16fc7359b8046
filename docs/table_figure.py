"""A figure from a study table (`motionuq table`, or the `batch-table.csv` of a batch).

    motionuq solve configs/paper/*.yaml -o results/paper-batch
    python docs/table_figure.py results/paper-batch/batch-table.csv paper-batch.png

Each result is a point: its effort against the norm of its terminal tip-error std, one
marker per constraint mode, labelled with the problem's name, filled when converged.
Needs pandas and matplotlib (`pip install pandas`).
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
from matplotlib.figure import Figure  # no pyplot: no GUI backend, nothing global

MARKERS = {"deterministic": "s", "sigma": "o", "worst-case": "^", "chance": "D"}


def main(table: str, figure: str) -> None:
    df = pd.read_csv(table)
    std = df[["terminal_error_std_x", "terminal_error_std_y", "terminal_error_std_z"]]
    df["std_norm"] = np.sqrt((std.fillna(0.0) ** 2).sum(axis=1))
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for index, (mode, group) in enumerate(df.groupby("mode")):
        converged = group["status"] == "converged"
        color, marker = f"C{index}", MARKERS.get(mode, "x")
        ax.scatter(group["objective_effort"][converged], group["std_norm"][converged],
                   color=color, marker=marker, label=mode if converged.any() else None)  # fmt: skip
        ax.scatter(group["objective_effort"][~converged], group["std_norm"][~converged],
                   facecolors="none", edgecolors=color, marker=marker,
                   label=f"{mode}, not converged" if (~converged).any() else None)  # fmt: skip
        for _, row in group.iterrows():
            ax.annotate(row["name"], (row["objective_effort"], row["std_norm"]), fontsize=7,
                        textcoords="offset points", xytext=(4, 4))  # fmt: skip
    ax.set_xlabel("effort [N² m²]")
    ax.set_ylabel("‖terminal tip-error std‖ [m]")
    ax.set_title("Designs of the study")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(figure, dpi=100)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
