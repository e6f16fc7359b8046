"""The figures of one plan: joints, tip, workspace, torques and (if present) Sobol'.

Uncertainty bands show mean ± k·std with k = ``constraints.sigma_factor`` of the
record's problem (the statistic the constraints (23)-(24) bound; the paper's Figures 3-4
show k = 1). They are drawn only where std > 0, so a deterministic record (std = 0)
gives plain curves. Geometry (link lengths, wall, obstacles, torque limits, target) comes
from the record's resolved problem YAML. The workspace figure follows the record's tip
dimension: the plane of a planar arm (`workspace`), or for a spatial robot (a tip of
three coordinates) a 3-D view with three projections (`workspace3d`), and the same scene
as an interactive self-contained HTML page (`workspace_html`). Joints and
torques are numbered from 1 in labels, as in the paper (q_1, q_2, tau_1, tau_2).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from motionuq.output.atomic import write_text
from motionuq.output.figures.joints import joints_figure
from motionuq.output.figures.sobol import sobol_figure
from motionuq.output.figures.style import save
from motionuq.output.figures.tip import tip_figure
from motionuq.output.figures.torques import torques_figure
from motionuq.output.figures.workspace import workspace_figure
from motionuq.output.figures.workspace3d import workspace3d_figure
from motionuq.output.figures.workspace_html import workspace_html
from motionuq.records import PlanRecord
from motionuq.spec import load_problem_text


def plot_plan(record: PlanRecord, out_dir: str | os.PathLike[str], stem: str) -> list[Path]:
    """Figures of one plan in `out_dir` (created if missing); returns the written paths.

    STEM-joints.png      q_i(t) [rad], mean ± k·std bands, targets q_f dotted (paper Fig. 2)
    STEM-tip.png         tip x(t), y(t) [, z(t)] [m]: mean, mean ± k·std dashed, shaded
                         band (paper Figs. 3-4); title with the effort J and σ_e(t_f)
    STEM-workspace.png   the plane: wall (forbidden side hatched), obstacles, tip path
                         with its per-time ±k·std ellipses, the arm along the mean joint
                         trajectory at `workspace.ARM_INSTANTS` times, start and target
                         poses; for a spatial robot the 3-D view and the x-y, x-z and y-z
                         projections of the same (`workspace3d`)
    STEM-workspace.html  spatial robots only: the same scene as one self-contained page (no
                         URL; drag to turn, wheel to zoom, a slider moves the robot along
                         its mean joint trajectory) (`workspace_html`)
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
    spatial = np.shape(record.tip_mean)[-1] == 3
    workspace = workspace3d_figure if spatial else workspace_figure
    written = [
        save(joints_figure(record, problem, k), out / f"{stem}-joints.png"),
        save(tip_figure(record, problem, k), out / f"{stem}-tip.png"),
        save(workspace(record, problem, k), out / f"{stem}-workspace.png", crop=True),
        save(torques_figure(record, problem), out / f"{stem}-torques.png"),
    ]
    if spatial:
        page = workspace_html(record, problem, k)
        written.append(write_text(out / f"{stem}-workspace.html", page))
    sobol = record.sections.get("sobol")
    if sobol is not None:
        figure = sobol_figure(sobol, tuple(record.gpc.paths), problem)
        written.append(save(figure, out / f"{stem}-sobol.png"))
    return written
