"""Batches: every problem its own file, one failure recorded while the others go on,
a rerun does only what is missing, overrides are recorded."""

from __future__ import annotations

import json

from tests_support import PAPER, ROOT

from motionuq.commands import batch
from motionuq.output import hdf5

DETERMINISTIC = ROOT / "configs" / "paper" / "deterministic.yaml"
# Overrides valid for both files (the deterministic one has no uncertainty section).
SMALL = ("task.time_points=41", "controls.control_points=8")


def test_batch_records_a_failure_and_resumes(tmp_path, monkeypatch):
    real = batch.solve_problem

    def flaky(problem):
        if problem.name == "paper-deterministic":
            raise RuntimeError("simulated crash in one problem")
        return real(problem)

    monkeypatch.setattr(batch, "solve_problem", flaky)
    summary = batch.solve_batch([PAPER, DETERMINISTIC], tmp_path, SMALL, figures=False)
    rows = {row["name"]: row for row in summary["problems"]}
    assert rows["paper-uncertain-effort"]["status"] == "converged"
    assert rows["paper-deterministic"]["status"] == "failed"
    assert "simulated crash in one problem" in rows["paper-deterministic"]["message"]
    written = json.loads((tmp_path / "batch-summary.json").read_text())
    assert [r["status"] for r in written["problems"]] == ["converged", "failed"]
    record = hdf5.read_plan(tmp_path / "paper-uncertain-effort.h5")
    assert record.attrs["overrides"] == list(SMALL)
    # Rerun without the fault: the solved problem is skipped, the failed one solved.
    monkeypatch.setattr(batch, "solve_problem", real)
    again = batch.solve_batch([PAPER, DETERMINISTIC], tmp_path, SMALL, figures=False)
    rows = {row["name"]: row for row in again["problems"]}
    assert rows["paper-uncertain-effort"]["skipped"] is True
    assert rows["paper-deterministic"]["status"] == "converged"
    assert rows["paper-deterministic"]["skipped"] is False
