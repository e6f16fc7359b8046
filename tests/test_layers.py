"""The layers contract of pyproject.toml (import-linter) is kept, and it would catch a lower
layer importing a higher one: a copy of the package with one upward import (uq -> cli)
and one import of the planar model from above `models` breaks both contracts."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _lint(project: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(project)}
    return subprocess.run(
        [str(LINT_IMPORTS), "--config", str(project / "pyproject.toml"), "--no-cache"],
        cwd=project, env=env, capture_output=True, text=True, timeout=300,
    )


def test_the_contracts_are_kept() -> None:
    result = _lint(ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 kept, 0 broken" in result.stdout


def test_an_upward_import_breaks_the_contracts(tmp_path) -> None:
    shutil.copytree(ROOT / "motionuq", tmp_path / "motionuq",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    basis = tmp_path / "motionuq" / "uq" / "basis.py"
    basis.write_text(basis.read_text() + "\nimport motionuq.cli  # noqa: E402\n")
    report = tmp_path / "motionuq" / "output" / "report.py"
    report.write_text(report.read_text() + "\nimport motionuq.models.planar.model  # noqa\n")
    result = _lint(tmp_path)
    assert result.returncode != 0
    assert "0 kept, 2 broken" in result.stdout, result.stdout
    assert "motionuq.uq.basis -> motionuq.cli" in result.stdout
