"""The Pareto figure beside a sweep file (`motionuq.commands.pareto.sweep_figure`), checked
by what it draws, not by its PNG bytes: the record's non-dominated points joined in order
of effort and its dominated ones, and, when the other method's sweep of the same problem
lies beside it, that sweep's points as a companion series; never the points of a sweep
of another problem.

Synthetic sweeps: plans of `test_plots.realistic_plan` given chosen efforts and terminal
tip-error stds, written with `hdf5.write_pareto`; the references are those numbers
(norms by hypot, dominance by hand).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from figure_support import PIXEL_TOLERANCE, captured, lines, pixel_of, render
from matplotlib.collections import PathCollection
from matplotlib.colors import to_rgb
from test_plots import paper_yaml, realistic_plan
from tests_support import rounding_tolerance

from motionuq.commands.pareto import companion_path, sweep_figure
from motionuq.output import hdf5
from motionuq.output.figures import pareto as pareto_module
from motionuq.records import ParetoPoint, ParetoRecord

TEXT = paper_yaml("uncertain-effort")
# (effort [(N m)^2], terminal std (x, y) [m]) of each sweep's points; the weighted sweep's
# third point is dominated by its second (more effort, larger std).
WEIGHTED = [(3500.0, (0.19, 0.13)), (3900.0, (0.17, 0.12)), (4300.0, (0.175, 0.125)),
            (5200.0, (0.15, 0.11)), (5900.0, (0.14, 0.11))]  # fmt: skip
EPSILON = [(3450.0, (0.20, 0.14)), (4050.0, (0.16, 0.12)), (6000.0, (0.138, 0.108))]
TOLERANCE = rounding_tolerance(0.3, 4)  # a hypot of two ~0.2 m stds


def _sweep(method: str, points: list, text: str = TEXT) -> ParetoRecord:
    plan = realistic_plan(text)
    solved = {}
    for i, (effort, std) in enumerate(points):
        std = np.array(std)
        objective = {"total": effort, "effort": effort, "terminal_variance": float(std @ std)}
        one = dataclasses.replace(plan, terminal_error_std=std, objective=objective)
        weight = 1 - i / (len(points) - 1)
        epsilon = float(np.hypot(*std)) + 0.001 if method == "epsilon" else float("nan")
        solved[i] = ParetoPoint(index=i, weight=weight, plan=one, epsilon=epsilon)
    weights = np.linspace(1.0, 0.0, len(points))
    return ParetoRecord(problem_yaml=text, weights=weights, points=solved, method=method)


def _drawn(path: Path, record: ParetoRecord):
    """The axes of the figure `sweep_figure` draws beside `path`, and its scatters by label."""
    _, figures = captured(pareto_module, lambda: sweep_figure(path, record))
    (fig,) = figures.values()
    (ax,) = fig.axes
    scatters = {c.get_label(): c for c in ax.collections if isinstance(c, PathCollection)}
    return fig, ax, scatters


def _front(points: list) -> tuple[list[int], list[int]]:
    """(non-dominated indices in order of effort, dominated indices), by hand."""
    effort = np.array([e for e, _ in points])
    norm = np.array([np.hypot(*s) for _, s in points])
    dominated = [i for i in range(len(points))
                 if any(effort[j] <= effort[i] and norm[j] <= norm[i] and j != i
                        for j in range(len(points)))]  # fmt: skip
    front = sorted((i for i in range(len(points)) if i not in dominated), key=lambda i: effort[i])
    return front, dominated


def _xy(points: list, indices: list[int]) -> np.ndarray:
    return np.array([[points[i][0], np.hypot(*points[i][1])] for i in indices])


@pytest.fixture
def sweeps(tmp_path):
    """(weighted file, its record, epsilon file, its record): the epsilon file not yet written."""
    weighted_path = tmp_path / "paper-pareto.h5"
    weighted = _sweep("weighted", WEIGHTED)
    hdf5.write_pareto(weighted_path, weighted)
    epsilon_path = companion_path(weighted_path, "weighted")
    assert epsilon_path.name == "paper-pareto-epsilon.h5"
    return weighted_path, weighted, epsilon_path, _sweep("epsilon", EPSILON)


def test_a_sweep_alone_draws_its_own_points(sweeps):
    weighted_path, weighted, _, _ = sweeps
    _, ax, scatters = _drawn(weighted_path, weighted)
    front, dominated = _front(WEIGHTED)
    assert dominated == [2]
    (joined,) = lines(ax, marker="o")
    np.testing.assert_allclose(joined.get_xydata(), _xy(WEIGHTED, front), rtol=0, atol=TOLERANCE)
    assert set(scatters) == {"dominated"}
    np.testing.assert_allclose(scatters["dominated"].get_offsets(), _xy(WEIGHTED, dominated),
                               rtol=0, atol=TOLERANCE)  # fmt: skip


def test_each_sweep_draws_the_other_beside_it(sweeps):
    """With both files, the epsilon figure carries the weighted points and the weighted one
    (redrawn) the epsilon points, each as a companion scatter at their (effort, std norm);
    rendered, every companion marker's outline shows its colour near the point, and
    every front point of the figure's own sweep a disc of its colour."""
    weighted_path, weighted, epsilon_path, epsilon = sweeps
    hdf5.write_pareto(epsilon_path, epsilon)
    for path, record, own, other, name in (
        (epsilon_path, epsilon, EPSILON, WEIGHTED, "weighted sum sweep"),
        (weighted_path, weighted, WEIGHTED, EPSILON, "ε-constraint sweep"),
    ):
        fig, ax, scatters = _drawn(path, record)
        companion = scatters[name]
        np.testing.assert_allclose(companion.get_offsets(), _xy(other, list(range(len(other)))),
                                   rtol=0, atol=TOLERANCE)  # fmt: skip
        front, _ = _front(own)
        (joined,) = lines(ax, marker="o")
        np.testing.assert_allclose(joined.get_xydata(), _xy(own, front), rtol=0, atol=TOLERANCE)

        render(fig)
        image = render(fig)  # the second draw: the layout settled
        edge = to_rgb(companion.get_edgecolor()[0][:3])
        assert np.max(np.abs(np.array(edge) - 1.0)) > 0.2  # not white
        for row, column in pixel_of(ax, companion.get_offsets()):
            square = image[row - 6:row + 7, column - 6:column + 7].reshape(-1, 3)
            assert np.min(np.max(np.abs(square - edge), axis=1)) <= 0.1, (name, row, column)
        blue = to_rgb(joined.get_color())
        for row, column in pixel_of(ax, _xy(own, front)):
            disc = image[row - 2:row + 3, column - 2:column + 3].reshape(-1, 3)
            near = np.min(np.abs(pixel_of(ax, companion.get_offsets()) - [row, column]).max(1))
            if near > 12:  # away from a companion marker
                np.testing.assert_allclose(disc, np.broadcast_to(blue, disc.shape), rtol=0,
                                           atol=PIXEL_TOLERANCE)  # fmt: skip


def test_a_sweep_of_another_problem_is_not_drawn(sweeps):
    weighted_path, weighted, epsilon_path, _ = sweeps
    text = TEXT.replace("sigma_factor: 1.0", "sigma_factor: 2.0")
    assert text != TEXT
    hdf5.write_pareto(epsilon_path, _sweep("epsilon", EPSILON, text))
    _, _, scatters = _drawn(weighted_path, weighted)
    assert set(scatters) == {"dominated"}
