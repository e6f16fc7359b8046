"""The corpus of bad problem files: each names the error it must give and the line.

Every ``tests/data/bad/NAME.yaml`` starts with comment lines

    # <what is wrong>
    # expect: <regex the first error must match; includes the key path>
    # line: <line the first error must name>
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from motionuq.errors import SpecError
from motionuq.spec import load_problem

BAD = Path(__file__).resolve().parent / "data" / "bad"
MIN_CASES = 45


@dataclass(frozen=True)
class BadCase:
    path: Path
    expect: str
    line: int


def bad_cases() -> list[BadCase]:
    cases = []
    for path in sorted(BAD.glob("*.yaml")):
        text = path.read_text()
        expect = re.search(r"^# expect: (.+)$", text, re.MULTILINE)
        line = re.search(r"^# line: (\d+)$", text, re.MULTILINE)
        assert expect and line, f"{path.name} lacks '# expect:' or '# line:'"
        cases.append(BadCase(path, expect.group(1), int(line.group(1))))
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
