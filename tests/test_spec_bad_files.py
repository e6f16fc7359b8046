"""The corpus of bad problem files: each names the error it must give and the line.

Every ``tests/data/bad/NAME.yaml`` starts with comment lines

    # <what is wrong>
    # expect: <regex the first error must match; includes the key path>
    # line: <line the first error must name>
    # errors: <how many errors are reported; optional, default 1 (checked for URDF robots)>

The first error is the root cause (motionuq.spec.roots): for a file of a URDF robot,
``test_urdf_bad_file_reports_its_root_cause_only`` holds every error reported to the count
the file declares, so that an error that follows from another (or a false one) fails it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

from motionuq.errors import SpecError
from motionuq.spec import load_problem

BAD = Path(__file__).resolve().parent / "data" / "bad"
MIN_CASES = 45


@dataclass(frozen=True)
class BadCase:
    path: Path
    expect: str
    line: int
    errors: int = 1

    @property
    def is_urdf(self) -> bool:
        """A file of a URDF robot (``system.kind: urdf``)."""
        try:
            data = yaml.safe_load(self.path.read_text())
        except yaml.YAMLError:
            return False
        system = data.get("system") if isinstance(data, dict) else None
        return isinstance(system, dict) and system.get("kind") == "urdf"


def bad_cases() -> list[BadCase]:
    cases = []
    for path in sorted(BAD.glob("*.yaml")):
        text = path.read_text()
        expect = re.search(r"^# expect: (.+)$", text, re.MULTILINE)
        line = re.search(r"^# line: (\d+)$", text, re.MULTILINE)
        assert expect and line, f"{path.name} lacks '# expect:' or '# line:'"
        errors = re.search(r"^# errors: (\d+)$", text, re.MULTILINE)
        cases.append(BadCase(path, expect.group(1), int(line.group(1)),
                             int(errors.group(1)) if errors else 1))
    return cases


CASES = bad_cases()


def test_corpus_size() -> None:
    assert len(CASES) >= MIN_CASES


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.path.stem)
def test_bad_file(case: BadCase) -> None:
    with pytest.raises(SpecError) as info:
        load_problem(case.path)
    error = info.value
    assert error.file == str(case.path)
    assert error.line == case.line, str(error)
    assert re.search(case.expect, str(error)), str(error)
    assert str(error).startswith(f"{case.path}:{case.line}: ")


URDF_CASES = [case for case in CASES if case.is_urdf]


def test_urdf_corpus_size() -> None:
    assert len(URDF_CASES) >= 44


@pytest.mark.parametrize("case", URDF_CASES, ids=lambda c: c.path.stem)
def test_urdf_bad_file_reports_its_root_cause_only(case: BadCase) -> None:
    """The first error reported (the raised one, the first `validate` prints) is the one
    the file names, with its file, line and key path; no other is reported beyond those the
    file declares (none by default): errors that follow from it are dropped."""
    with pytest.raises(SpecError) as info:
        load_problem(case.path)
    errors = info.value.errors  # type: ignore[attr-defined]
    first = errors[0]
    assert first is info.value
    assert (first.file, first.line) == (str(case.path), case.line), str(first)
    key_path = re.match(r"([\w.]+): ", case.expect.replace("\\.", "."))
    assert key_path is not None
    assert first.key_path == key_path.group(1)
    assert re.search(case.expect, str(first)), str(first)
    assert len(errors) == case.errors, "\n".join(map(str, errors))
