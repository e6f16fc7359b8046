"""Property: any text fed to the loader gives a Problem or a SpecError, nothing else, quickly.

Inputs are random YAML documents built from the problem file's vocabulary, random mutations
of the paper's files (a key deleted, renamed or duplicated, a value replaced by a random
scalar, list, string or mapping, garbage inserted in the text), and raw garbage text. A
Problem that comes out must survive the dump/load round trip.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionuq.errors import SpecError
from motionuq.spec import Problem, dump_problem, load_problem_text
from motionuq.spec.load import (
    CONTROLS_KEYS,
    LINK_KEYS,
    OBJECTIVE_KEYS,
    SYSTEM_KEYS,
    TASK_KEYS,
    TOP_KEYS,
    UNCERTAINTY_KEYS,
)

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper"
PAPER_TEXTS = [path.read_text() for path in sorted(PAPER.glob("*.yaml"))]
PAPER_DATA = [yaml.safe_load(text) for text in PAPER_TEXTS]
DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
# Warm up once: the first uncertain problem imports scipy.stats, which is not what the time
# limit below is about.
load_problem_text(PAPER_TEXTS[-1])

MAX_SECONDS = 5.0
"""Longest accepted time to load (or refuse) one document [s]: a guard against inputs that
hang the loader (9**9**9, a huge basis), not a benchmark. A load takes milliseconds; 1 s
was exceeded once (1.04 s, not reproducible: a stall of the shared VM) by `make fuzz`."""

# `make test` replays a fixed set of examples (derandomized: the same 2,000 each run, so
# CI never turns red on a new random draw); `make fuzz` (MOTIONUQ_FUZZ=1) draws fresh ones,
# 20,000 per test. Fuzzing found the two bugs of tests/data/bad/*-link-length.yaml.
FUZZ = bool(os.environ.get("MOTIONUQ_FUZZ"))
PROPERTY_SETTINGS = settings(
    max_examples=20_000 if FUZZ else 2000,
    derandomize=not FUZZ,
    database=None if not FUZZ else settings.default.database,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

VOCABULARY = sorted(
    {*TOP_KEYS, *SYSTEM_KEYS, *LINK_KEYS, *TASK_KEYS, *CONTROLS_KEYS, *OBJECTIVE_KEYS,
     *UNCERTAINTY_KEYS, "payload_mass", "links.0.mass", "q0.1", "distribution", "low", "high",
     "mean", "std", "wall", "obstacles", "shape", "center", "radius", "point", "normal"}
)
EXPRESSIONS = ["pi/6", "-pi/6", "2*pi", "9**9**9", "10**10000", "1e400", "abc", "(-1)**0.5",
               "__import__('os')", "1/0", "pi" * 30, "uniform", "circle", "sigma", ".inf"]

# Small documents: the count of examples matters more than their size (and keeps the time).
keys = st.sampled_from(VOCABULARY) | st.text(max_size=4)
scalars = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**6), max_value=10**6)
    | st.integers()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
    | st.sampled_from(EXPRESSIONS)
)
values = st.recursive(
    scalars,
    lambda children: st.lists(children, max_size=3) | st.dictionaries(keys, children, max_size=3),
    max_leaves=5,
)


def outcome(text: str) -> Problem | SpecError:
    """Load ``text``: a Problem or a SpecError, in under MAX_SECONDS; anything else fails."""
    start = time.perf_counter()
    try:
        result: Problem | SpecError = load_problem_text(text, source="generated.yaml")
    except SpecError as error:
        result = error
    elapsed = time.perf_counter() - start
    assert elapsed < MAX_SECONDS, f"{elapsed:.2f} s for:\n{text}"
    if isinstance(result, Problem):
        assert load_problem_text(dump_problem(result)) == result
    else:
        assert str(result).startswith("generated.yaml")
    return result


def to_yaml(data: Any) -> str:
    return yaml.dump(data, Dumper=DUMPER, sort_keys=False)


@PROPERTY_SETTINGS
@given(document=st.dictionaries(keys, values, max_size=5), raw=st.text(max_size=40))
def test_random_documents(document: dict[str, Any], raw: str) -> None:
    outcome(to_yaml(document))
    outcome(raw)


def paths_of(data: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path of nested plain data, parents before children."""
    found = [prefix] if prefix else []
    if isinstance(data, dict):
        for key, value in data.items():
            found += paths_of(value, (*prefix, key))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            found += paths_of(value, (*prefix, index))
    return found


PAPER_PATHS = [paths_of(data) for data in PAPER_DATA]


def mutate(data: Any, path: tuple[Any, ...], kind: str, value: Any, key: str) -> Any:
    """A copy of ``data`` with the entry at ``path`` deleted, replaced or renamed."""
    head, rest = path[0], path[1:]
    copy = dict(data) if isinstance(data, dict) else list(data)
    if rest:
        copy[head] = mutate(copy[head], rest, kind, value, key)
    elif kind == "delete":
        del copy[head]
    elif kind == "rename" and isinstance(copy, dict):
        copy[key] = copy.pop(head)
    else:
        copy[head] = value
    return copy


@st.composite
def data_mutations(draw: st.DrawFn) -> str:
    """A paper file with one entry deleted, renamed or replaced by a random value."""
    which = draw(st.integers(0, len(PAPER_DATA) - 1))
    path = draw(st.sampled_from(PAPER_PATHS[which]))
    kind = draw(st.sampled_from(["delete", "rename", "replace"]))
    value = draw(values) if kind == "replace" else None
    key = draw(keys) if kind == "rename" else ""
    return to_yaml(mutate(PAPER_DATA[which], path, kind, value, key))


@st.composite
def text_mutations(draw: st.DrawFn) -> str:
    """A paper file with a line duplicated (a duplicate key) or deleted, or garbage inserted."""
    lines = draw(st.sampled_from(PAPER_TEXTS)).splitlines(keepends=True)
    index = draw(st.integers(0, len(lines) - 1))
    kind = draw(st.sampled_from(["duplicate-line", "delete-line", "garbage"]))
    if kind == "duplicate-line":
        lines.insert(index, lines[index])
    elif kind == "delete-line":
        del lines[index]
    else:
        garbage = draw(st.text(max_size=12) | st.sampled_from(["]", "{", ": :", "\t", "- x",
                                                                "&a *a", "<<: {}", "!!set"]))
        at = draw(st.integers(0, len(lines[index])))
        lines[index] = lines[index][:at] + garbage + lines[index][at:]
    return "".join(lines)


@PROPERTY_SETTINGS
@given(text=data_mutations() | text_mutations())
def test_mutated_paper_files(text: str) -> None:
    outcome(text)
