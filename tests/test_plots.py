"""Figures: every function writes valid PNGs atomically, for all the record shapes we make,
and draws what the record holds: the Figure objects the plotting calls hand to `save`
are checked by their artists' data (against the record and a closed-form planar
kinematics) and by their pixels (a band's colour inside the band, each point's colour at
the point), so that a blank or wrong figure fails."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import matplotlib as mpl
import numpy as np
import pytest
from figure_support import (
    PIXEL_TOLERANCE,
    assert_band_shows,
    captured,
    lines,
    pixel_of,
    png_pixels,
    render,
    share_of,
)
from matplotlib.collections import PatchCollection, PathCollection
from matplotlib.colors import to_rgb
from matplotlib.patches import Circle, Polygon
from tests_support import rounding_tolerance

from motionuq.models.planar.kinematics import joint_positions
from motionuq.output import figures
from motionuq.output.figures import convergence as convergence_module
from motionuq.output.figures import pareto as pareto_module
from motionuq.output.figures import plan as plan_module
from motionuq.output.figures.style import START_COLOR, TARGET_COLOR, TIP_COLOR
from motionuq.records import GpcRecord, PlanRecord
from motionuq.spec import Environment, dump_problem, load_problem, load_problem_text

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PLAN_SUFFIXES = ("joints", "tip", "workspace", "torques")


def realistic_plan(yaml_text: str, *, std_at_end: float = 0.05) -> PlanRecord:
    """A plan with the shape of a real solve of the problem in `yaml_text`.

    Joint means follow the smooth rest-to-rest profile q0 + (qf - q0)(1 - cos(pi t/T))/2
    over the task grid; joint stds grow as std_at_end (t/T)^2 (0 gives a deterministic
    record); tip mean from the kinematics, tip std by first-order propagation through
    the kinematics' Jacobian (finite differences), torques a smooth swing inside +-10.
    """
    problem = load_problem_text(yaml_text)
    task = problem.task
    lengths = np.array([link.length for link in problem.system.links])
    n = len(lengths)
    q0, qf = np.array(task.q0), np.array(task.qf)
    t = np.linspace(0.0, task.duration, task.time_points)
    s = t / task.duration
    q_mean = q0 + np.outer((1 - np.cos(np.pi * s)) / 2, qf - q0)
    qd_mean = np.outer(np.pi / (2 * task.duration) * np.sin(np.pi * s), qf - q0)
    q_std = np.outer(std_at_end * s**2, np.linspace(1.0, 0.6, n))
    tip_mean = joint_positions(q_mean, lengths)[:, -1]
    step = 1e-6
    jacobian = np.stack(
        [
            (joint_positions(q_mean + step * np.eye(n)[i], lengths)[:, -1] - tip_mean) / step
            for i in range(n)
        ],
        axis=-1,
    )  # (n_t, 2, n)
    tip_std = np.sqrt(np.einsum("tci,ti->tc", jacobian**2, q_std**2))
    torque = 8.0 * np.stack(
        [np.cos(np.pi * s + i) * np.sin(np.pi * s) + 0.2 * i for i in range(n)], axis=-1
    )
    n_obs = len(problem.environment.obstacles)
    n_b = 6 if std_at_end > 0 else 1
    n_t = len(t)
    return PlanRecord(
        problem_yaml=yaml_text,
        status="converged",
        message="Optimization terminated successfully",
        control_points=np.zeros((12, n)),
        knots=np.concatenate([np.zeros(3), np.linspace(0, task.duration, 10), np.full(3, 1.5)]),
        degree=3,
        time=t,
        torque=torque,
        q_mean=q_mean,
        q_std=q_std,
        qd_mean=qd_mean,
        qd_std=0.5 * q_std,
        tip_mean=tip_mean,
        tip_std=tip_std,
        terminal_error_mean=np.zeros(2),
        terminal_error_std=tip_std[-1],
        wall_mean=joint_positions(q_mean, lengths)[:, 1:, 0],
        wall_std=np.zeros((n_t, n)),
        obstacle_mean=np.ones((n_t, n, n_obs)),
        obstacle_std=np.zeros((n_t, n, n_obs)),
        gpc=GpcRecord(
            multi_indices=np.arange(n_b)[:, None],
            nodes=np.zeros((3 * n_b, 1)),
            weights=np.ones(3 * n_b),
            coefficients=np.zeros((n_b, n_t, 2 * n)),
            loo_error=np.zeros((n_t, 2 * n)),
            paths=("payload_mass",),
            distributions=("uniform",),
        ),
        objective={"total": float(np.sum(torque**2)), "effort": float(np.sum(torque**2))},
        constraints={"max_violation": -0.01},
    )


def paper_yaml(name: str) -> str:
    return (CONFIGS / "paper" / f"{name}.yaml").read_text()


def assert_png(path: Path) -> None:
    assert path.is_file(), path
    data = path.read_bytes()
    assert len(data) > 1000, f"{path}: {len(data)} bytes"
    assert data[:8] == PNG_SIGNATURE, path


def assert_no_temporaries(folder: Path) -> None:
    leftovers = [p.name for p in folder.iterdir() if p.name.startswith(".") or "tmp" in p.name]
    assert leftovers == [], leftovers


def check_plan(record: PlanRecord, folder: Path, stem: str = "plan") -> list[Path]:
    """plot_plan's files: the four figures first, each a PNG of what was drawn: not blank
    (no colour covers 99 % of it); bands (joints, tip, workspace) drawn exactly where the
    record has a positive std, and then the workspace file shows the band's tint (the file
    is the Figure test_the_workspace_and_torque_figures_draw_the_record checks, rendered)."""
    written, drawn = captured(plan_module, lambda: figures.plot_plan(record, folder, stem))
    assert written[: len(PLAN_SUFFIXES)] == [folder / f"{stem}-{s}.png" for s in PLAN_SUFFIXES]
    for path in written:
        assert_png(path)
        image = png_pixels(path)
        assert share_of(image, image[0, 0]) < 0.99, f"{path.name} is blank"
    (ellipses,) = [c for c in drawn[f"{stem}-workspace.png"].axes[0].collections
                   if isinstance(c, PatchCollection)] or [None]  # fmt: skip
    # Bands only where a std is positive: a deterministic record draws plain curves.
    assert (ellipses is not None) == bool(np.any(record.tip_std > 0))
    assert bool(drawn[f"{stem}-joints.png"].axes[0].collections) == bool(np.any(record.q_std > 0))
    tip_fills = [c for ax in drawn[f"{stem}-tip.png"].axes for c in ax.collections]
    assert bool(tip_fills) == bool(np.any(record.tip_std > 0))
    if ellipses is not None:
        band = png_pixels(folder / f"{stem}-workspace.png")
        pixels = share_of(band, ellipses.get_facecolor()[0][:3]) * band.shape[0] * band.shape[1]
        assert pixels >= 100, f"{stem}-workspace.png: {pixels:.0f} pixels of the band's tint"
    assert_no_temporaries(folder)
    return written


# --------------------------------------------------------------------------- plans


@pytest.mark.parametrize(
    ("config", "std_at_end"),
    [("deterministic", 0.0), ("uncertain-effort", 0.05), ("terminal-variance", 0.0)],
)
def test_plot_plan_writes_four_figures(tmp_path: Path, config: str, std_at_end: float) -> None:
    # An uncertain problem whose std is 0 everywhere (terminal-variance, std_at_end 0) must
    # plot like a deterministic one: no bands, no degenerate ellipses.
    written = check_plan(realistic_plan(paper_yaml(config), std_at_end=std_at_end), tmp_path)
    assert len(written) == 4


def test_plot_plan_without_wall_or_obstacles(tmp_path: Path) -> None:
    problem = load_problem(CONFIGS / "paper" / "uncertain-effort.yaml")
    bare = dump_problem(dataclasses.replace(problem, environment=Environment()))
    assert load_problem_text(bare).environment == Environment()
    check_plan(realistic_plan(bare), tmp_path)


def test_plot_plan_three_links(tmp_path: Path) -> None:
    text = (CONFIGS / "examples" / "three-link.yaml").read_text()
    record = realistic_plan(text, std_at_end=0.03)
    assert record.n_joints == 3
    check_plan(record, tmp_path, stem="three-link")


def test_plot_plan_creates_the_folder_and_replaces_old_files(tmp_path: Path) -> None:
    folder = tmp_path / "a" / "b"
    record = realistic_plan(paper_yaml("uncertain-effort"))
    first = check_plan(record, folder)
    (folder / "plan-joints.png").write_bytes(b"stale")
    second = check_plan(record, folder)
    assert first == second


def test_plot_plan_infinite_and_per_joint_torque_limits(tmp_path: Path) -> None:
    text = paper_yaml("deterministic").replace(
        "torque_limits: [-10, 10]", "torque_limits: [[-.inf, .inf], [-1000, 5]]"
    )
    assert load_problem_text(text).controls.torque_limits[0] == (-np.inf, np.inf)
    check_plan(realistic_plan(text, std_at_end=0.0), tmp_path)


def test_plot_plan_sobol_section(tmp_path: Path) -> None:
    record = realistic_plan(paper_yaml("uncertain-effort"))
    record.sections["sobol"] = {
        "outputs": ["tip x at t_f", "tip y at t_f", "q_2 at t_f"],
        "paths": ["payload_mass", "links.1.length"],
        "first": np.array([[0.7, 0.2], [0.5, 0.4], [0.9, 0.05]]),
        "total": np.array([[0.8, 0.3], [0.6, 0.5], [0.95, 0.1]]),
    }
    written = check_plan(record, tmp_path)
    assert written[-1] == tmp_path / "plan-sobol.png"


def test_plot_plan_sobol_one_output_defaults_to_gpc_paths(tmp_path: Path) -> None:
    record = realistic_plan(paper_yaml("uncertain-effort"))
    record.sections["sobol"] = {"first": np.array([0.98]), "total": np.array([1.0])}
    assert check_plan(record, tmp_path)[-1].name == "plan-sobol.png"


def test_plot_plan_sobol_bad_shape_names_the_section(tmp_path: Path) -> None:
    record = realistic_plan(paper_yaml("uncertain-effort"))
    record.sections["sobol"] = {"first": np.ones((2, 1)), "total": np.ones((2, 2))}
    with pytest.raises(ValueError, match=r"sections\['sobol'\]: first \(2, 1\)"):
        figures.plot_plan(record, tmp_path, "plan")
    assert_no_temporaries(tmp_path)


def test_plot_plan_leaves_no_temporary_when_saving_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def broken(self: object, *args: object, **kwargs: object) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr(figures.style.Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        figures.plot_plan(realistic_plan(paper_yaml("deterministic")), tmp_path, "plan")
    assert list(tmp_path.iterdir()) == []


def test_plots_change_no_global_matplotlib_state(tmp_path: Path) -> None:
    backend, params = mpl.get_backend(), dict(mpl.rcParams)
    check_plan(realistic_plan(paper_yaml("uncertain-effort")), tmp_path)
    assert mpl.get_backend() == backend
    assert dict(mpl.rcParams) == params


def test_plot_plan_is_deterministic(tmp_path: Path) -> None:
    # Same record, same pixels: figures can be compared across runs.
    record = realistic_plan(paper_yaml("uncertain-effort"))
    first = [p.read_bytes() for p in figures.plot_plan(record, tmp_path / "1", "plan")]
    second = [p.read_bytes() for p in figures.plot_plan(record, tmp_path / "2", "plan")]
    assert first == second


def _arm_by_hand(lengths: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Base, joints and tip (..., n + 1, 2) [m] of a planar arm: joint i at the sum of
    l_j (cos, sin)(q_1 + ... + q_j) over j < i (relative joint angles from the x axis)."""
    angles = np.cumsum(np.asarray(q, dtype=float), axis=-1)
    steps = lengths * np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    base = np.zeros((*steps.shape[:-2], 1, 2))
    return np.concatenate([base, np.cumsum(steps, axis=-2)], axis=-2)


# Coordinates of at most 2 m through a few 4-ulp sin/cos and sums on either side.
PLANAR_TOLERANCE = rounding_tolerance(2.0, 20)
TWO_SIGMA = paper_yaml("uncertain-effort").replace("sigma_factor: 1.0", "sigma_factor: 2.0")


@pytest.fixture(scope="module")
def planar(tmp_path_factory):
    """A realistic uncertain record (bands of k = 2 std) drawn by `plot_plan`: (record, its
    problem, {file name: the Figure handed to save})."""
    assert "sigma_factor: 2.0" in TWO_SIGMA
    record = realistic_plan(TWO_SIGMA)
    folder = tmp_path_factory.mktemp("p")
    _, drawn = captured(plan_module, lambda: figures.plot_plan(record, folder, "plan"))
    return record, load_problem_text(TWO_SIGMA), drawn


def _fill_edges(fill, t: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(lowest, highest) (n_t,) of a fill_between polygon at each time."""
    vertices = fill.get_paths()[0].vertices
    low = [vertices[np.abs(vertices[:, 0] - time) <= tol, 1].min() for time in t]
    high = [vertices[np.abs(vertices[:, 0] - time) <= tol, 1].max() for time in t]
    return np.array(low), np.array(high)


def test_the_joint_and_tip_figures_draw_the_record(planar):
    """Joints: each q_i mean, its band q_i ± k·std (k = 2), the target q_f,i dotted with a
    ring at t_f. Tip: x and y means, their bands and dashed edges, the target tip by the
    closed-form kinematics. Rendered, every band's colour shows inside it wherever
    nothing else is drawn."""
    record, problem, drawn = planar
    k, tol = 2.0, PLANAR_TOLERANCE
    t = record.time
    fig = drawn["plan-joints.png"]
    (ax,) = fig.axes[:1]
    bands = []
    fills = ax.collections
    assert len(fills) == 2
    for i, fill in enumerate(fills):
        (mean,) = [line for line in lines(ax, linestyle="-") if len(line.get_xdata()) == len(t)
                   and to_rgb(line.get_color()) == to_rgb(fill.get_facecolor()[0][:3])]  # fmt: skip
        expected = np.column_stack([t, record.q_mean[:, i]])
        np.testing.assert_allclose(mean.get_xydata(), expected, rtol=0, atol=tol)
        low, high = _fill_edges(fill, t, tol)
        np.testing.assert_allclose(low, record.q_mean[:, i] - k * record.q_std[:, i], rtol=0,
                                   atol=tol)  # fmt: skip
        np.testing.assert_allclose(high, record.q_mean[:, i] + k * record.q_std[:, i], rtol=0,
                                   atol=tol)  # fmt: skip
        bands.append((ax, fill, np.column_stack([t, record.q_mean[:, i]]),
                      np.column_stack([np.zeros_like(t), k * record.q_std[:, i]])))  # fmt: skip
    targets = lines(ax, linestyle=":")
    assert [line.get_ydata()[0] for line in targets] == pytest.approx(problem.task.qf, abs=tol)
    rings = lines(ax, marker="o")
    np.testing.assert_allclose([line.get_xydata()[0] for line in rings],
                               [[t[-1], q] for q in problem.task.qf], rtol=0, atol=tol)  # fmt: skip
    assert_band_shows(fig, bands[:1])  # the first joint's band (the second's overlaps it)

    fig = drawn["plan-tip.png"]
    lengths = np.array([link.length for link in problem.system.links])
    target = _arm_by_hand(lengths, np.array(problem.task.qf))[-1]
    # The record's own tip (the fixture's) is the closed-form kinematics'.
    by_hand = _arm_by_hand(lengths, record.q_mean)[:, -1]
    np.testing.assert_allclose(record.tip_mean, by_hand, rtol=0, atol=tol)
    assert len(fig.axes) == 2
    bands = []
    for c, ax in enumerate(fig.axes):
        mean, band = record.tip_mean[:, c], k * record.tip_std[:, c]
        (line,) = lines(ax, color=TIP_COLOR, linestyle="-")
        np.testing.assert_allclose(line.get_xydata(), np.column_stack([t, mean]), rtol=0, atol=tol)
        (upper,) = lines(ax, linestyle="--")
        (lower,) = lines(ax, linestyle="-.")
        np.testing.assert_allclose(upper.get_ydata(), mean + band, rtol=0, atol=tol)
        np.testing.assert_allclose(lower.get_ydata(), mean - band, rtol=0, atol=tol)
        (goal,) = lines(ax, linestyle=":")
        np.testing.assert_allclose(goal.get_ydata(), target[c], rtol=0, atol=tol)
        (fill,) = ax.collections
        low, high = _fill_edges(fill, t, tol)
        np.testing.assert_allclose(low, mean - band, rtol=0, atol=tol)
        np.testing.assert_allclose(high, mean + band, rtol=0, atol=tol)
        bands.append((ax, fill, np.column_stack([t, mean]),
                      np.column_stack([np.zeros_like(t), band])))  # fmt: skip
    assert_band_shows(fig, bands)


def test_the_workspace_and_torque_figures_draw_the_record(planar):
    """Workspace: the tip's mean path and per-time ellipses of semi-axes k·std, the arm
    (closed-form kinematics) at 5 evenly spread times labelled with their times, the
    target pose at q_f dashed, the wall's line through its point along the plane with the
    forbidden side (against the normal) shaded, the obstacle's circle, the reach circle;
    rendered, the band's colour shows inside the ellipses. Torques: each tau_i and the
    limits ±10 N m."""
    record, problem, drawn = planar
    k, tol = 2.0, PLANAR_TOLERANCE
    lengths = np.array([link.length for link in problem.system.links])
    fig = drawn["plan-workspace.png"]
    (ax,) = fig.axes
    mean, band = record.tip_mean, k * record.tip_std
    (path,) = lines(ax, color=TIP_COLOR)
    np.testing.assert_allclose(path.get_xydata(), mean, rtol=0, atol=tol)
    (ellipses,) = [c for c in ax.collections if isinstance(c, PatchCollection)]
    boxes = np.array([p.get_extents().extents for p in ellipses.get_paths()])
    np.testing.assert_allclose(boxes, np.column_stack([mean - band, mean + band]), rtol=0,
                               atol=tol)  # fmt: skip

    instants = [0, 25, 50, 75, 100]  # 5 times evenly spread over the 101 grid times
    arms = [line for line in lines(ax, linestyle="-") if line.get_marker() in ("None", "")
            and len(line.get_xdata()) == len(lengths) + 1]  # fmt: skip
    assert to_rgb(arms[0].get_color()) == to_rgb(START_COLOR)
    expected = _arm_by_hand(lengths, record.q_mean[instants])
    for line, pose in zip(arms, expected, strict=True):
        np.testing.assert_allclose(line.get_xydata(), pose, rtol=0, atol=tol)
    labels = [text.get_text() for text in ax.texts]
    assert labels == [f"{record.time[i]:.2f} s" for i in instants]
    (dashed,) = lines(ax, color=TARGET_COLOR, linestyle="--")
    np.testing.assert_allclose(dashed.get_xydata(), _arm_by_hand(lengths, problem.task.qf),
                               rtol=0, atol=tol)  # fmt: skip

    wall = problem.environment.wall
    normal = np.asarray(wall.normal) / np.linalg.norm(wall.normal)
    (line,) = lines(ax, color="black", linestyle="-")
    np.testing.assert_allclose((line.get_xydata() - wall.point) @ normal, 0.0, rtol=0, atol=tol)
    shaded = [p for p in ax.patches if isinstance(p, Polygon) and p.get_fill()]
    forbidden = max(shaded, key=lambda p: np.ptp(p.get_xy(), axis=0).prod())
    side = (forbidden.get_xy() - wall.point) @ normal
    assert np.all(side <= tol) and side.min() < -1.0
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    (reach,) = [c for c in circles if not c.get_fill()]
    assert reach.radius == pytest.approx(lengths.sum(), rel=1e-13)
    (obstacle,) = [c for c in circles if c.get_fill()]
    (expected_obstacle,) = problem.environment.obstacles
    np.testing.assert_allclose(obstacle.center, expected_obstacle.center, rtol=0, atol=tol)
    assert obstacle.radius == pytest.approx(expected_obstacle.radius, rel=1e-13)
    assert_band_shows(fig, [(ax, ellipses, mean, band)])

    fig = drawn["plan-torques.png"]
    (ax,) = fig.axes
    t = record.time
    curves = [line for line in lines(ax, linestyle="-") if len(line.get_xdata()) == len(t)]
    assert len(curves) == 2
    for i, line in enumerate(curves):
        expected = np.column_stack([t, record.torque[:, i]])
        np.testing.assert_allclose(line.get_xydata(), expected, rtol=0, atol=tol)
    limits = sorted(line.get_ydata()[0] for line in lines(ax, linestyle="--"))
    assert limits == [-10.0, 10.0]


# --------------------------------------------------------------------------- Pareto


def pareto_data() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    weights = np.linspace(1.0, 0.0, 7)
    efforts = np.array([3530.0, 3700.0, 3950.0, 4300.0, 4200.0, 5200.0, 5910.0])
    stds = np.array(
        [
            [0.191, 0.133],
            [0.180, 0.128],
            [0.168, 0.123],
            [0.170, 0.125],
            [0.158, 0.119],
            [0.150, 0.116],
            [0.144, 0.114],
        ]
    )
    norms = np.hypot(stds[:, 0], stds[:, 1])
    mask = np.array(
        [
            not any(
                (efforts[j] <= efforts[i])
                and (norms[j] <= norms[i])
                and ((efforts[j] < efforts[i]) or (norms[j] < norms[i]))
                for j in range(len(efforts))
            )
            for i in range(len(efforts))
        ]
    )
    return efforts, stds, weights, mask


def test_plot_pareto_with_reference_points(tmp_path: Path) -> None:
    efforts, stds, weights, mask = pareto_data()
    assert not mask.all()  # the fixture has a dominated point to grey out
    out = tmp_path / "sweep-pareto.png"
    references = [
        ("paper: effort-optimal", 3530.0, 0.2327),
        ("paper: terminal-variance-optimal", 5910.0, 0.1837),
    ]
    written = figures.plot_pareto(
        efforts,
        stds,
        weights,
        mask,
        out,
        reference_points=references,
        title="paper-uncertain-effort: Pareto sweep",
    )
    assert written == [out]
    assert_png(out)
    assert_no_temporaries(tmp_path)


def test_plot_pareto_norms_and_unsolved_points(tmp_path: Path) -> None:
    efforts, stds, weights, mask = pareto_data()
    efforts[2] = np.nan  # a point of the sweep not solved yet
    norms = np.hypot(stds[:, 0], stds[:, 1])
    out = tmp_path / "deep" / "pareto.png"
    assert figures.plot_pareto(efforts, norms, weights, mask, out) == [out]
    assert_png(out)


def test_the_pareto_figure_draws_its_points(tmp_path: Path) -> None:
    """The non-dominated points joined in order of effort (std norms by hypot), the
    dominated ones grey, an unsolved point (effort NaN) nowhere, the reference points and a
    companion sweep as scatters at their coordinates; rendered, each front and dominated
    point shows a disc of its colour (those away from the reference and companion
    markers; 5 x 5 px, inside a marker of 7 or 6 pt at 100 dpi)."""
    efforts, stds, weights, mask = pareto_data()
    efforts[1] = np.nan  # a front point not solved yet
    norms = np.hypot(stds[:, 0], stds[:, 1])
    references = [("paper: effort-optimal", 3530.0, 0.2327), ("paper: other", 5910.0, 0.1837)]
    companion = (np.array([3600.0, 4550.0]), np.array([[0.17, 0.13], [0.16, 0.12]]))
    out = tmp_path / "p.png"
    _, drawn = captured(pareto_module, lambda: figures.plot_pareto(
        efforts, stds, weights, mask, out, reference_points=references,
        companions=[("epsilon sweep", *companion)]))  # fmt: skip
    (ax,) = drawn["p.png"].axes
    tol = rounding_tolerance(0.3, 4)  # a hypot of two 0.2 m stds
    front = [i for i in np.argsort(efforts) if mask[i] and np.isfinite(efforts[i])]
    assert 1 not in front and len(front) >= 3
    (joined,) = lines(ax, marker="o")
    np.testing.assert_allclose(joined.get_xydata(), np.column_stack([efforts[front], norms[front]]),
                               rtol=0, atol=tol)  # fmt: skip
    scatters = {c.get_label(): c.get_offsets() for c in ax.collections
                if isinstance(c, PathCollection)}  # fmt: skip
    dominated = ~mask & np.isfinite(efforts)
    np.testing.assert_allclose(scatters["dominated"],
                               np.column_stack([efforts[dominated], norms[dominated]]), rtol=0,
                               atol=tol)  # fmt: skip
    for label, effort, std in references:
        np.testing.assert_allclose(scatters[label], [[effort, std]], rtol=0, atol=tol)
    np.testing.assert_allclose(scatters["epsilon sweep"],
                               np.column_stack([companion[0], np.hypot(*companion[1].T)]),
                               rtol=0, atol=tol)  # fmt: skip

    render(drawn["p.png"])
    image = render(drawn["p.png"])  # the second draw: the layout settled
    others = pixel_of(ax, np.vstack([[r[1:] for r in references],
                                     scatters["epsilon sweep"]]))  # fmt: skip
    for indices, color in ((front, "tab:blue"), (np.flatnonzero(dominated), "0.65")):
        pixels = pixel_of(ax, np.column_stack([efforts[indices], norms[indices]]))
        apart = [p for p in pixels if np.min(np.abs(others - p).max(axis=1)) > 12]
        assert len(apart) >= min(2, len(indices)), color
        for row, column in apart:  # the marker's disc, not only the line through it
            disc = image[row - 2:row + 3, column - 2:column + 3].reshape(-1, 3)
            np.testing.assert_allclose(disc, np.broadcast_to(to_rgb(color), disc.shape), rtol=0,
                                       atol=PIXEL_TOLERANCE)  # fmt: skip


def test_the_convergence_figure_draws_its_errors(tmp_path: Path) -> None:
    """One line a series at (order, error), zeros left out (NaN), on a log scale; with no
    positive error the scale stays linear and says so."""
    orders = np.arange(1, 6)
    errors = {"mean": 10.0 ** -orders.astype(float), "exact at 5": np.r_[0.1, 0.01, 1e-3, 1e-4, 0]}
    _, drawn = captured(convergence_module, lambda: figures.plot_convergence(
        orders, errors, tmp_path / "c.png", "t"))  # fmt: skip
    (ax,) = drawn["c.png"].axes
    assert ax.get_yscale() == "log"
    got = {line.get_label(): line.get_ydata() for line in ax.get_lines()}
    # exact: the errors are plotted as given (a copy), the zero as NaN
    np.testing.assert_array_equal(got["mean"], errors["mean"])  # exact, above
    np.testing.assert_array_equal(got["exact at 5"], [0.1, 0.01, 1e-3, 1e-4, np.nan])  # exact: copy
    _, drawn = captured(convergence_module, lambda: figures.plot_convergence(
        [1, 2], {"exact": [0.0, 0.0]}, tmp_path / "z.png", "t"))  # fmt: skip
    (ax,) = drawn["z.png"].axes
    assert ax.get_yscale() == "linear"
    assert [text.get_text() for text in ax.texts] == ["no positive errors to show"]


def test_plot_pareto_rejects_mismatched_lengths(tmp_path: Path) -> None:
    efforts, stds, weights, mask = pareto_data()
    with pytest.raises(ValueError, match="one entry a point"):
        figures.plot_pareto(efforts[:-1], stds, weights, mask, tmp_path / "p.png")


# --------------------------------------------------------------------------- convergence


def test_plot_convergence(tmp_path: Path) -> None:
    orders = np.arange(1, 9)
    errors = {
        "mean tip x": 10.0 ** -(1.0 + orders),
        "std tip x": 10.0 ** -(0.5 * orders),
        "exact at order 8": np.r_[10.0 ** -orders[:-1].astype(float), 0.0],
    }
    out = tmp_path / "convergence.png"
    assert figures.plot_convergence(orders, errors, out, "gPC convergence") == [out]
    assert_png(out)
    assert_no_temporaries(tmp_path)


def test_plot_convergence_without_positive_errors(tmp_path: Path) -> None:
    out = tmp_path / "zero.png"
    figures.plot_convergence([1, 2, 3], {"exact": [0.0, 0.0, 0.0]}, out, "all exact")
    assert_png(out)


def test_plot_convergence_rejects_mismatched_lengths(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"errors_dict\['a'\]: 2 errors for 3 orders"):
        figures.plot_convergence([1, 2, 3], {"a": [1.0, 0.1]}, tmp_path / "c.png", "t")


def test_written_files_follow_the_umask(tmp_path: Path) -> None:
    out = tmp_path / "mode.png"
    figures.plot_convergence([1, 2], {"a": [1.0, 0.1]}, out, "t")
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask
