"""``motionuq validate`` through typer's CliRunner."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from motionuq import cli
from motionuq.errors import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_OK
from motionuq.spec import load_problem, load_problem_text

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper"

BAD = Path(__file__).resolve().parent / "data" / "bad"

runner = CliRunner()


def bad_cases() -> list[tuple[Path, str, int]]:
    """(path, expected regex, expected line) of every file of the bad corpus (the format is
    described in test_spec_bad_files.py)."""
    cases = []
    for path in sorted(BAD.glob("*.yaml")):
        text = path.read_text()
        expect = re.search(r"^# expect: (.+)$", text, re.MULTILINE)
        line = re.search(r"^# line: (\d+)$", text, re.MULTILINE)
        assert expect and line, path.name
        cases.append((path, expect.group(1), int(line.group(1))))
    return cases


def test_valid_file_prints_resolved_problem() -> None:
    path = PAPER / "uncertain-effort.yaml"
    result = runner.invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_OK, result.output
    assert result.stderr == ""
    assert load_problem_text(result.stdout) == load_problem(path)
    last = result.stdout.strip().splitlines()[-1]
    assert last == ("# ok: n_joints = 2; uncertain parameters: payload_mass (uniform); "
                    "n_b = 6, n_cp = 18")


def test_deterministic_summary() -> None:
    result = runner.invoke(cli.app, ["validate", str(PAPER / "deterministic.yaml")])
    assert result.exit_code == EXIT_OK
    assert "uncertain parameters: none; n_b = 1, n_cp = 1" in result.stdout


def test_overrides_option() -> None:
    path = PAPER / "uncertain-effort.yaml"
    result = runner.invoke(cli.app, ["validate", str(path), "--set", "uncertainty.order=3",
                                     "-s", "constraints.sigma_factor=2"])
    assert result.exit_code == EXIT_OK, result.output
    assert "n_b = 4, n_cp = 12" in result.stdout
    assert "# override: uncertainty.order=3" in result.stdout
    result = runner.invoke(cli.app, ["validate", str(path), "--set", "uncertainty.ordr=3"])
    assert result.exit_code == EXIT_BAD_INPUT
    assert "did you mean 'order'?" in result.stderr
    assert "set by override 'uncertainty.ordr=3'" in result.stderr


CASES = bad_cases()


@pytest.mark.parametrize(("path", "expect", "line"), CASES, ids=[c[0].stem for c in CASES])
def test_bad_file(path: Path, expect: str, line: int) -> None:
    result = runner.invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_BAD_INPUT, result.output
    assert result.stdout == ""
    first = result.stderr.splitlines()[0]
    # The message names the file and the line, then the key path and what is wrong.
    assert first.startswith(f"{path}:{line}: "), first
    assert re.search(expect, first), first
    assert "Traceback" not in result.stderr


def test_every_error_is_printed(tmp_path: Path) -> None:
    text = (PAPER / "deterministic.yaml").read_text()
    text = text.replace("duration: 1.5", "duration: -1").replace("degree: 3", "degree: x")
    path = tmp_path / "two-errors.yaml"
    path.write_text(text)
    result = runner.invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_BAD_INPUT
    lines = result.stderr.splitlines()
    assert len(lines) == 2
    assert "task.duration: must be > 0" in lines[0]
    assert "controls.degree: expected an integer" in lines[1]


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    result = runner.invoke(cli.app, ["validate", str(path)])
    assert result.exit_code == EXIT_BAD_INPUT
    assert result.stderr.strip() == f"{path}: no such file"


def test_internal_error_exits_3(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(cli, "load_problem", broken)
    result = runner.invoke(cli.app, ["validate", str(PAPER / "deterministic.yaml")])
    assert result.exit_code == EXIT_INTERNAL
    assert result.stderr.strip() == "internal error: RuntimeError: boom"


def test_no_arguments_shows_help() -> None:
    result = runner.invoke(cli.app, [])
    assert "validate" in result.output
