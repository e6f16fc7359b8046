"""Figures of plans, Pareto sweeps and gPC convergence; the only matplotlib user.

    plot_plan(record, out_dir, stem)          STEM-joints, -tip, -workspace, -torques [, -sobol]
                                              (PNG) [, STEM-workspace.html: a spatial robot]
    plot_pareto(efforts, terminal_stds, weights, nondominated_mask, out_path, ...)
    plot_convergence(orders, errors_dict, out_path, title)
    plot_tip_bands(records_by_label, out_path, title)   several plans' tip bands side by side

One module a figure kind (`plan` calls `joints`, `tip`, `workspace` or, for a spatial
robot, `workspace3d` and `workspace_html`, `torques`, `sobol`);
`style` holds what they share. Every figure is a PNG at `style.DPI`, written atomically,
but the spatial scene's self-contained HTML page (`workspace_html`, no matplotlib in it
but its colours); no figure touches matplotlib's global state (pyplot, backend, rcParams).
"""

from motionuq.output.figures.comparison import plot_tip_bands
from motionuq.output.figures.convergence import plot_convergence
from motionuq.output.figures.pareto import plot_pareto
from motionuq.output.figures.plan import plot_plan
from motionuq.output.figures.style import DPI

__all__ = ["DPI", "plot_convergence", "plot_pareto", "plot_plan", "plot_tip_bands"]
