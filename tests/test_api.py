"""The Python API (motionuq/api.py): the same numbers as the CLI, typed views of the
record, errors from the exception tree, a cheap `import motionuq`, `motionuq --version`.

One coarse uncertain problem (the paper's at gPC order 2, 8 control points, 41 grid
times) is solved once through the API and once through `motionuq solve`; the CLI's
certify and simulate run on its file. Same code path, same inputs: the plans and the
numbers agree to the last bit (identity), which a CLI that computed its own way (other
defaults, another seed, another start order) would break.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import motionuq as mq
from motionuq import cli
from motionuq.nlp.assemble import build
from motionuq.output import hdf5
from motionuq.planning.starts import initial_plan

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper" / "uncertain-effort.yaml"
COARSE = ("uncertainty.order=2", "controls.control_points=8", "task.time_points=41",
          "uncertainty.max_loo_error=0.5")

runner = CliRunner()


def invoke(*args: object):
    return runner.invoke(cli.app, [str(a) for a in args])


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """(API result, the CLI's result file) of the coarse problem."""
    out = tmp_path_factory.mktemp("cli")
    sets = [arg for text in COARSE for arg in ("--set", text)]
    outcome = invoke("solve", PAPER, *sets, "-o", out, "-q", "--no-figures")
    assert outcome.exit_code == 0, outcome.output
    return mq.solve(mq.load_problem(PAPER, COARSE)), out / "paper-uncertain-effort.h5"


def test_solve_is_the_cli_solve(solved):
    result, path = solved
    record = hdf5.read_plan(path)
    assert result.status == record.status == "converged"
    # identity: the API and `motionuq solve` run the same code on the same problem.
    np.testing.assert_array_equal(result.plan.control_points,  # identity: above
                                  record.control_points)
    assert result.objective.effort == record.objective["effort"]  # identity: as above
    # identity: the typed views are the record's arrays.
    np.testing.assert_array_equal(result.statistics.tip_std,  # identity: above
                                  result.record.tip_std)
    assert result.plan.kind == "torque" and result.plan.degree == 3  # exact: the file's
    assert result.max_violation <= 0 and result.certification is None
    # Typed, frozen records of the file's /constraints and /timing (no string keys).
    constraints, timing = result.constraints, result.timing
    assert isinstance(constraints, mq.Constraints) and isinstance(timing, mq.Timing)
    stored = result.record
    assert constraints.max_violation == stored.constraints["max_violation"]  # identity
    assert constraints.mode == "sigma" and constraints.margin is None
    assert timing.iterations == stored.timing["iterations"] == record.timing["iterations"]
    assert timing.wall_seconds == stored.timing["wall_seconds"]  # identity: the float
    with pytest.raises(dataclasses.FrozenInstanceError):
        timing.iterations = 0  # type: ignore[misc]
    assert result.monte_carlo is None


def test_certify_is_the_cli_certify(solved, tmp_path):
    result, path = solved
    copy = tmp_path / "copy.h5"
    copy.write_bytes(path.read_bytes())
    assert invoke("certify", copy, "-n", 20, "--seed", 5, "-q").exit_code == 0
    stored = hdf5.read_plan(copy).sections["certify"]
    mine = mq.certify(result, samples=20, seed=5)
    assert mine.random_systems == 20  # exact: samples
    for key in ("share_violating", "worst_violation", "share_violating_random_high"):
        assert stored[key] == getattr(mine, key), key  # identity: same path, same inputs
    # certify of a path writes into the file, as the CLI does
    again = mq.certify(copy, samples=20, seed=5)
    assert again.worst_violation == stored["worst_violation"]  # identity: as above
    # The certification travels with the result through save and load (HDF5 round trip).
    loaded = mq.load_result(result.save(tmp_path / "saved.h5"))
    assert loaded.certification.worst_violation == mine.worst_violation  # identity: round trip
    # identity: an HDF5 round trip
    np.testing.assert_array_equal(loaded.plan.control_points,  # identity: above
                                  result.plan.control_points)


def test_simulate_takes_every_kind_of_plan(solved, tmp_path):
    result, path = solved
    problem = mq.load_problem(PAPER, COARSE)
    default = mq.simulate(problem)
    assert default.status == "simulated"
    # identity: no plan given is the problem's initial plan, as `motionuq simulate` takes it
    np.testing.assert_array_equal(default.plan.control_points,  # identity: above
                                  initial_plan(build(problem)))
    from_result = mq.simulate(problem, result)
    from_file = mq.simulate(problem, path)
    from_array = mq.simulate(problem, result.plan.control_points)
    for other in (from_file, from_array):
        # identity: one plan, three ways to give it
        np.testing.assert_array_equal(other.statistics.tip_std,  # identity: above
                                      from_result.statistics.tip_std)
    # identity: simulating the solved plan reproduces the solve's statistics (same code)
    np.testing.assert_array_equal(from_result.statistics.q_mean,  # identity: above
                                  result.statistics.q_mean)
    quiet = mq.simulate(problem, result, monte_carlo=8).monte_carlo
    assert isinstance(quiet, mq.MonteCarlo)
    shown = mq.simulate(problem, result, monte_carlo=8, progress=True).monte_carlo
    assert quiet.n_samples == 8  # exact: monte_carlo
    # identity: the progress display only watches (same seed, same samples)
    assert quiet.tip_std_max_error == shown.tip_std_max_error
    with pytest.raises(mq.SpecError, match=r"shape \(8, 2\)"):
        mq.simulate(problem, np.zeros((3, 2)))
    assert invoke("simulate", PAPER, *[a for t in COARSE for a in ("--set", t)], "--plan", path,
                  "-o", tmp_path, "-q", "--no-figures").exit_code == 0
    cli_record = hdf5.read_plan(tmp_path / "paper-uncertain-effort-simulation.h5")
    # identity: `motionuq simulate --plan` runs the same path
    np.testing.assert_array_equal(cli_record.tip_std,  # identity: above
                                  from_file.statistics.tip_std)


def test_overrides_as_a_mapping_are_the_texts():
    texts = mq.load_problem(PAPER, ["uncertainty.order=3", "task.q0=[0.5, pi/6]"])
    mapping = mq.load_problem(PAPER, {"uncertainty.order": 3, "task.q0": [0.5, "pi/6"]})
    assert mapping == texts  # exact: the same values parsed the same way
    assert mapping.uncertainty.order == 3  # exact: an integer


def test_errors_are_the_exception_tree_and_nothing_exits(tmp_path):
    with pytest.raises(mq.SpecError) as error:
        mq.load_problem(PAPER, {"uncertainty.order": -1})
    assert error.value.key_path == "uncertainty.order" and str(PAPER.name) in str(error.value)
    with pytest.raises(mq.SpecError, match="no-such"):
        mq.load_problem(tmp_path / "no-such.yaml")
    with pytest.raises(mq.ResultFileError):
        mq.load_result(tmp_path / "missing.h5")
    with pytest.raises(mq.SpecError, match="needs an uncertain problem"):
        mq.pareto_sweep(ROOT / "configs" / "paper" / "deterministic.yaml", tmp_path)
    with pytest.raises(mq.SpecError, match="at least 2 points"):
        mq.pareto_sweep(PAPER, tmp_path, points=1)
    assert issubclass(mq.SpecError, mq.MotionUQError)
    assert issubclass(mq.ResultFileError, mq.MotionUQError)


def test_import_motionuq_is_cheap_and_exports_the_api():
    """`import motionuq` imports no submodule (nor numpy, Pinocchio, numba): every public
    name is read on first access."""
    code = (
        "import sys, motionuq as mq\n"
        "heavy = [m for m in sys.modules if m.startswith('motionuq.') or m in"
        " ('numpy', 'scipy', 'pinocchio', 'numba', 'h5py')]\n"
        "print(heavy, 'solve' in dir(mq))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.splitlines()
    assert out == ["[] True"]
    assert [name for name in mq.__all__ if not hasattr(mq, name)] == []
    assert mq.Result.__module__ == "motionuq.api" and mq.solve is mq.api.solve
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        mq.nothing  # noqa: B018


def test_version_and_help():
    outcome = invoke("--version")
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert outcome.exit_code == 0
    assert outcome.stdout == f"motionuq {pyproject['project']['version']}\n"
    assert mq.__version__ == pyproject["project"]["version"]
    help_text = invoke("--help").stdout  # wrapped to the terminal: single words only
    assert "URDF" in help_text and "planar" in help_text and "--version" in help_text
    assert "planar arms and URDF robots" in cli.HELP
    assert "URDF" in mq.__doc__ and "planar manipulators" not in mq.__doc__


@pytest.mark.parametrize("module", ["motionuq", "motionuq.cli"])
def test_python_dash_m_runs_the_command(module):
    """`python -m motionuq` and `python -m motionuq.cli` are the `motionuq` command (the
    second ran nothing and exited 0 before it had a `__main__` guard)."""
    outcome = subprocess.run([sys.executable, "-m", module, "--version"], cwd=ROOT,
                             capture_output=True, text=True, timeout=60)
    assert outcome.returncode == 0, outcome.stderr
    assert outcome.stdout == f"motionuq {mq.__version__}\n"


def test_simulate_refuses_a_plan_of_another_problem_or_formulation(solved, tmp_path):
    """One check (`workflows.checked_plan`) for a Result, a result file and an export: the
    torque plan of the coarse (forward, 1.5 s) problem is no joint path of its inverse
    form, and no plan of the same problem over 3.0 s (same shape, other knots)."""
    result, path = solved
    inverse = mq.load_problem(PAPER, (*COARSE, "formulation=inverse"))
    longer = mq.load_problem(PAPER, (*COARSE, "task.duration=3.0"))
    for plan in (result, path):
        with pytest.raises(mq.SpecError, match="torque spline") as error:
            mq.simulate(inverse, plan)
        assert error.value.key_path == "plan"
        with pytest.raises(mq.SpecError, match=r"lasts 1\.5 s, the problem's task 3 s"):
            mq.simulate(longer, plan)
    sets = [arg for text in COARSE for arg in ("--set", text)]
    cli_run = invoke("simulate", PAPER, *sets, "--set", "formulation=inverse", "--plan", path,
                     "-o", tmp_path, "-q", "--no-figures")  # fmt: skip
    assert cli_run.exit_code == 2 and "--plan: the plan is a torque spline" in cli_run.stderr
    assert path.name in cli_run.stderr and not list(tmp_path.glob("*.h5"))


def test_the_api_checks_its_arguments_as_the_cli_does(solved):
    result, _ = solved
    problem = mq.load_problem(PAPER, COARSE)
    for samples in (0, -1, 2.5, True):
        with pytest.raises(mq.SpecError) as error:
            mq.certify(result, samples=samples)
        assert error.value.key_path == "samples"
    for workers in (0, -2, 1.5):
        with pytest.raises(mq.SpecError) as error:
            mq.solve(problem, workers=workers)
        assert error.value.key_path == "workers"
    with pytest.raises(mq.SpecError) as error:
        mq.simulate(problem, [["a", 0]] * 8)
    assert error.value.key_path == "plan"
    # An array-like (nested lists) is control points, as an array is.
    as_lists = mq.simulate(problem, result.plan.control_points.tolist())
    # identity: the same floats, the same propagation
    np.testing.assert_array_equal(as_lists.statistics.tip_std,  # identity: above
                                  result.statistics.tip_std)
    assert mq.simulate(problem, [[0, 0]] * 8).status == "simulated"
