"""docs/problem-file.md documents every field of the resolved problem and every file key."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from motionuq.spec import load
from motionuq.spec import schema as model

DOC = (Path(__file__).resolve().parents[1] / "docs" / "problem-file.md").read_text()
# Inline code spans, outside fenced blocks.
DOC_WORDS = set(re.findall(r"`([^`\n]+)`", re.sub(r"```.*?```", "", DOC, flags=re.DOTALL)))

DATACLASSES = [
    value for value in vars(model).values()
    if isinstance(value, type) and dataclasses.is_dataclass(value)
    and value.__module__ == model.__name__
]
FILE_KEYS = sorted({
    key for name, value in vars(load).items()
    if name.endswith("_KEYS") and isinstance(value, tuple) for key in value
})


def test_every_dataclass_is_listed() -> None:
    assert len(DATACLASSES) == 26
    for cls in DATACLASSES:
        assert f"`{cls.__name__}`" in DOC, cls.__name__


@pytest.mark.parametrize(
    ("cls", "field"),
    [(cls, f.name) for cls in DATACLASSES for f in dataclasses.fields(cls)],
    ids=lambda v: getattr(v, "__name__", v),
)
def test_every_field_is_documented(cls: type, field: str) -> None:
    # Each field is named in backticks, in the dataclass table or a key table.
    assert field in DOC_WORDS or any(word.endswith(f".{field}") for word in DOC_WORDS), field
    row = next(line for line in DOC.splitlines() if line.startswith(f"| `{cls.__name__}` |"))
    assert f"`{field}`" in row, f"{cls.__name__}.{field} missing from its row"


@pytest.mark.parametrize("key", FILE_KEYS)
def test_every_file_key_is_documented(key: str) -> None:
    assert key in DOC_WORDS or any(word.endswith(f".{key}") for word in DOC_WORDS), key


@pytest.mark.parametrize(
    "choice",
    [*model.INTEGRATION_METHODS, *model.DISTRIBUTIONS, *model.COLLOCATION_RULES,
     model.DEFAULT_COLLOCATION_RULE, *model.SYSTEM_KINDS, *model.OBSTACLE_SHAPES,
     *model.CONSTRAINT_MODES, *model.TERMINAL_MODES, *model.FORMULATIONS, *model.CONTROLLER_KINDS,
     *model.WARM_STARTS,
     *(p for names in model.DISTRIBUTIONS.values() for p in names)],
)
def test_every_choice_is_documented(choice: str) -> None:
    assert choice in DOC_WORDS, choice
