"""docs/python-api.md and docs/api_notebook.py run as written.

Every ```python block of the page runs, in order and in one namespace, from a folder that
holds the repository's configs/ (a symlink): a block that raises, or whose `assert` fails,
fails the test. The notebook-style script solves, certifies and plots the paper problem
through the API alone (200 certify samples instead of the default 2,000, to stay quick);
its result file is read back here with the storage layer, not the API.
"""

from __future__ import annotations

import re
import runpy
import sys
from pathlib import Path

import numpy as np

from motionuq.output import hdf5

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "python-api.md"
NOTEBOOK = ROOT / "docs" / "api_notebook.py"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_page_runs_its_examples(tmp_path, monkeypatch, capsys):
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    blocks = python_blocks(PAGE.read_text())
    assert len(blocks) >= 7  # exact: the page's sections each have one
    namespace: dict = {"__name__": "python_api_page"}
    for index, block in enumerate(blocks):
        code = compile(block, f"{PAGE.name}[block {index}]", "exec")
        exec(code, namespace)  # the documentation's own examples
    # What the page leaves behind is what it claims: a saved result and a sweep file.
    saved = hdf5.read_plan(tmp_path / "api-out" / "paper.h5")
    # identity: the file is the page's result saved, an HDF5 round trip
    np.testing.assert_array_equal(saved.control_points,  # identity: above
                                  namespace["result"].record.control_points)
    assert saved.sections["certify"]["random_systems"] == 200  # exact: samples=200 on the page
    assert len(hdf5.read_pareto(namespace["sweep"].path).points) == 2  # exact: points=2
    assert namespace["figure"].read_bytes()[:8] == PNG_SIGNATURE
    assert "uncertainty.order" in capsys.readouterr().out  # the SpecError block printed it


def test_the_notebook_solves_certifies_and_plots_the_paper_problem(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(NOTEBOOK), str(tmp_path / "out"), "200"])
    runpy.run_path(str(NOTEBOOK), run_name="__main__")
    printed = capsys.readouterr().out
    record = hdf5.read_plan(tmp_path / "out" / "paper-uncertain-effort.h5")
    assert record.status == "converged"
    # The printed effort is the file's (two decimals, as printed).
    assert f"effort {record.objective['effort']:.2f} N^2 m^2" in printed
    certify = record.sections["certify"]
    assert certify["random_systems"] == 200  # exact: the SAMPLES argument
    assert f"share breaking a constraint {certify['share_violating_random']:.4f}" in printed
    assert certify["share_violating_random_low"] <= certify["share_violating_random"]
    assert certify["share_violating_random"] <= certify["share_violating_random_high"]
    for name in ("joints", "tip", "workspace", "torques"):
        figure = tmp_path / "out" / f"paper-uncertain-effort-{name}.png"
        assert figure.read_bytes()[:8] == PNG_SIGNATURE, figure
