"""The table of issue 20's targets (`benchmarks.targets`) and the reproduction
benchmark's comparison of summary.md with the committed reference
(`benchmarks.reproduce_paper`): verdicts from given records, never from timings.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def benchmarks(monkeypatch):
    # Importing `benchmarks` pins OPENBLAS_NUM_THREADS; keep it out of the test session.
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return importlib.import_module("benchmarks.run")


def test_every_target_names_a_benchmark_that_run_runs(benchmarks) -> None:
    targets = importlib.import_module("benchmarks.targets")
    assert {t.benchmark for t in targets.TARGETS} <= set(benchmarks.BENCHMARKS)
    assert len({t.key for t in targets.TARGETS}) == len(targets.TARGETS)


def test_scoreboard_judges_each_target_on_its_record(benchmarks) -> None:
    targets = importlib.import_module("benchmarks.targets")
    load = {"load_average_start": [0.5, 0, 0], "load_average_end": [1.25, 0, 0]}
    records = {
        "evaluation": {"uncertain_value_median_s": 0.006, "uncertain_gradient_median_s": 0.0121,
                       **load},
        "urdf": {"implicit_effort_relative_to_rk4": -2e-3, "implicit_gradient_2_cores_median_s":
                 0.5, "closed_loop_gradient_2_cores_median_s": 0.9, **load},
        "reproduce": {"numbers_unchanged": True, "compute_median_s": 30.0, **load},
        "panda_table": {"skipped": "--quick", **load},
    }  # fmt: skip
    board = targets.scoreboard(records)
    by_key = {entry["key"]: entry for entry in board["targets"]}
    assert by_key["uncertain_value_median_s"]["verdict"] == "met"  # at the limit
    assert by_key["uncertain_gradient_median_s"]["verdict"] == "not met"
    assert by_key["implicit_effort_relative_to_rk4"]["verdict"] == "not met"  # |-2e-3| > 1e-3
    assert by_key["numbers_unchanged"]["verdict"] == "met"
    assert by_key["compute_median_s"]["verdict"] == "not met"
    assert by_key["solve_median_s"]["verdict"] == "not run"  # skipped: no figure
    assert by_key["uncertain_total_median_s"]["verdict"] == "not run"  # no record
    gradient = by_key["implicit_gradient_2_cores_median_s"]
    assert gradient["beside"] == 0.9 and gradient["beside_label"] == "RK4"
    assert gradient["load"] == "0.5-1.2"  # start and end, one decimal
    assert board["met"] == 2 and board["judged"] == 6
    text = benchmarks.table(targets.rows(board))
    assert "target <= 6 ms: MET" in text and "RK4 900.0 ms" in text
    assert "2 of 6 judged" in text
    records["evaluation"] |= {"git_commit": "abcdef0123", "timestamp": "2026-12-25T10:00:00"}
    page = targets.markdown(board, records).splitlines()
    assert page[0].startswith("`make bench` at ?, abcdef0, 2026-12-25T10:00:00 to ")
    assert "2 of 6 judged targets met" in page[0]
    assert len(page) == 4 + len(targets.TARGETS)  # heading, blank, header, rule, a row each
    value_row = next(line for line in page if "planar evaluation, value (" in line)
    assert value_row.endswith("| <= 6 ms | 13.3 ms | 6.0 ms | - | **met** | 0.5-1.2 |")
    gradient_row = next(line for line in page if "value + gradient, 2 cores" in line)
    assert "| RK4: 900.0 ms | not met |" in gradient_row


def test_reference_summary_is_unchanged_against_itself_but_not_a_changed_number(
    benchmarks,
) -> None:
    reproduce = importlib.import_module("benchmarks.reproduce_paper")
    reference = reproduce.REFERENCE.read_text()
    assert reproduce.differences(reference, reference) == []
    # What a run's machine and speed set is not compared: the compute seconds, a solve
    # time of the three-ways table, the sweep's seconds, the section of times.
    timed = reference
    for old, new in (
        ("computing part of this run: ", "computing part of this run: 9"),
        ("| 0.67 | 2.38 |", "| 0.67 | 9.99 |"),
        ("2 workers, 11.8 s)", "2 workers, 99.9 s)"),
        ("| deterministic solve [s] | 0.168 |", "| deterministic solve [s] | 9 |"),
    ):
        assert old in timed
        timed = timed.replace(old, new)
    assert reproduce.differences(timed, reference) == []
    # A number of the run is: the closed loop's effort, one certify share.
    for old, new in (("| 7972.22 |", "| 7972.23 |"), ("| 0.00615 |", "| 0.00616 |")):
        assert old in reference
        changed = reproduce.differences(reference.replace(old, new), reference)
        assert len(changed) == 1 and new in changed[0]
