"""Figures: every function writes valid PNGs atomically, for all the record shapes we make."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import matplotlib as mpl
import numpy as np
import pytest

from motionuq.models.planar.kinematics import joint_positions
from motionuq.output import figures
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
    written = figures.plot_plan(record, folder, stem)
    assert written[: len(PLAN_SUFFIXES)] == [folder / f"{stem}-{s}.png" for s in PLAN_SUFFIXES]
    for path in written:
        assert_png(path)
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
