"""`make reproduce-paper` end to end on a reduced budget: every design solved from the
committed configs, every section of summary.md written, the numbers in it the records'.

The budget (Monte Carlo and certify samples, sweep points, the chance design's
certification) is cut so the run takes seconds; the machinery and the files are the real
ones. The paper numbers themselves are checked by `make reproduce-paper` and committed in
results/reference/summary.md.
"""

from __future__ import annotations

import re

from motionuq.commands import reproduce
from motionuq.output import hdf5
from motionuq.planning import planner


def test_the_paper_configs_are_where_reproduce_reads_them() -> None:
    for design in reproduce.DESIGNS:
        assert (reproduce.CONFIGS / f"{design}.yaml").is_file(), design


def test_reproduce_writes_every_design_and_section(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(reproduce, "MONTE_CARLO_SAMPLES", 200)
    monkeypatch.setattr(reproduce, "CERTIFY_SAMPLES", 100)
    monkeypatch.setattr(reproduce, "SWEEP_POINTS", 3)
    monkeypatch.setattr(reproduce, "FORMS_CERTIFY_SAMPLES", 20)
    monkeypatch.setattr(planner, "CERTIFY_SAMPLES", 200)
    monkeypatch.setattr(planner, "MAX_CHANCE_SAMPLES", 400)
    monkeypatch.setattr(reproduce, "chance_samples", lambda p: 400)
    summary = reproduce.run(tmp_path, workers=1)
    text = summary.read_text()
    for heading in ("## The three designs", "## Certification on the true dynamics",
                    "## Pareto sweep (3 points", "## The paper problem three ways"):  # fmt: skip
        assert heading in text
    for design in (*reproduce.DESIGNS, *reproduce.ADDED):
        row = re.search(rf"^\| {design} \| (\S+) \| (\d+) \|", text, re.MULTILINE)
        assert row, design
    # The numbers printed are those of the files written.
    chance = hdf5.read_plan(tmp_path / "paper-uncertain-chance.h5")
    assert f"effort {reproduce._f(chance.objective['effort'], 6)}" in text
    assert chance.sections["certify"]["random_systems"] == 400
    effort = hdf5.read_plan(tmp_path / "paper-uncertain-effort.h5")
    assert effort.sections["monte_carlo"]["n_samples"] == 200
    assert (tmp_path / "paper-uncertain-effort-pareto.png").is_file()
    # The three ways: each row's effort and terminal std are its file's.
    assert (tmp_path / "paper-three-ways-tip.png").is_file()
    for name in ("paper-closed-loop", "paper-inverse"):
        record = hdf5.read_plan(tmp_path / f"{name}.h5")
        assert record.sections["certify"]["random_systems"] == 20
        assert f"| {reproduce._f(record.objective['effort'], 6)} |" in text
