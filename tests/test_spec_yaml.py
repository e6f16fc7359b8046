"""YAML with line numbers (motionuq.spec.yaml_source)."""

from __future__ import annotations

import pytest

from motionuq.errors import SpecError
from motionuq.spec.yaml_source import MAX_NODES, format_path, load_yaml, load_yaml_value

TEXT = """\
# a comment
name: demo
system:
  links:
    - {length: 1.0, mass: 1.0}
    - length: 2.0
      mass: 3.0
uncertainty:
  parameters:
    links.1.length: {distribution: normal, mean: 2.0, std: 0.01}
"""


def test_data_and_lines() -> None:
    document = load_yaml(TEXT, "demo.yaml")
    assert document.data["system"]["links"][1] == {"length": 2.0, "mass": 3.0}
    assert document.line(()) == 2
    assert document.line(("name",)) == 2
    assert document.line(("system", "links")) == 4
    assert document.line(("system", "links", 0)) == 5
    assert document.line(("system", "links", 0, "mass")) == 5
    assert document.line(("system", "links", 1, "mass")) == 7
    # A key with dots stays one key.
    assert document.line(("uncertainty", "parameters", "links.1.length", "std")) == 10
    # A path that is not in the file falls back to its nearest ancestor.
    assert document.line(("system", "links", 1, "inertia")) == 6
    assert document.line(("system", "gravity")) == 3


def test_error_names_file_line_and_path() -> None:
    document = load_yaml(TEXT, "demo.yaml")
    error = document.error(("system", "links", 1, "mass"), "must be > 0")
    assert str(error) == "demo.yaml:7: system.links.1.mass: must be > 0"


def test_override_origin_replaces_line() -> None:
    document = load_yaml(TEXT, "demo.yaml")
    document.origins[("system", "links")] = "system.links=[]"
    error = document.error(("system", "links", 0), "bad")
    assert error.line is None
    assert "set by override 'system.links=[]'" in str(error)


def test_format_path() -> None:
    assert format_path(("links", 1, "length")) == "links.1.length"
    assert format_path(()) == ""


@pytest.mark.parametrize(
    ("text", "match", "line"),
    [
        ("a: 1\na: 2\n", r"a: duplicate key 'a' \(first given at line 1\)", 2),
        ("a:\n  b: 1\n  c: 2\n  b: 3\n", r"a\.b: duplicate key 'b' \(first given at line 2\)", 4),
        ("a: [1, 2\n", "malformed YAML", 2),
        ("a: b: c\n", "malformed YAML", 1),
        ("a: 1\n---\nb: 2\n", "malformed YAML", 2),
        ("", "empty problem file", 1),
        ("# only a comment\n", "empty problem file", 1),
        ("{}\n", "empty problem file", 1),
        ("- 1\n- 2\n", "top level, found a list", 1),
        ("42\n", "top level, found 42", 1),
        ("\n\nhello\n", "top level, found 'hello'", 3),
        ("1: a\n", "keys must be strings, found '1'", 1),
        ("? [1, 2]\n: a\n", "keys must be strings", 1),
        ("true: 1\n", "keys must be strings", 1),
        ("a: &x [*x]\n", "recursive alias", 1),
        ("a: !!python/object:os.system x\n", "malformed YAML", 1),
        ("a: !!set {b, c}\n", "unsupported YAML tag", 1),
        ("a: !custom 1\n", "malformed YAML", 1),
        ("a: 2020-13-45\n", "malformed YAML value", 1),
        ("a: !!float abc\n", "malformed YAML value", 1),
        ("a: {<<: {b: 1}}\n", "merge keys", 1),
        ("a: \x07\n", "malformed YAML", 1),
        ("a: " + "[" * 70 + "]" * 70 + "\n", "nested deeper|nesting too deep", 1),
    ],
)
def test_refusals(text: str, match: str, line: int) -> None:
    with pytest.raises(SpecError, match=match) as info:
        load_yaml(text, "f.yaml")
    assert info.value.file == "f.yaml"
    assert info.value.line == line


def test_deep_nesting_is_an_error_not_a_crash() -> None:
    with pytest.raises(SpecError, match="nest"):
        load_yaml("a: " + "[" * 1000 + "]" * 1000 + "\n", "f.yaml")


def test_alias_bomb_is_refused() -> None:
    # Each level doubles the expanded size: 2**30 nodes if expanded.
    lines = ["l0: &l0 [1, 1]"]
    for i in range(1, 30):
        lines.append(f"l{i}: &l{i} [*l{i - 1}, *l{i - 1}]")
    with pytest.raises(SpecError, match=f"more than {MAX_NODES} YAML nodes"):
        load_yaml("\n".join(lines) + "\n", "f.yaml")


def test_aliases_expand() -> None:
    document = load_yaml("a: &x {b: 1}\nc: *x\n", "f.yaml")
    assert document.data == {"a": {"b": 1}, "c": {"b": 1}}


def test_yaml_value() -> None:
    assert load_yaml_value("[0.1, 0.2]", "<override>", ("task", "q0")) == [0.1, 0.2]
    assert load_yaml_value("{low: 1, high: 2}", "<override>", ()) == {"low": 1, "high": 2}
    assert load_yaml_value("", "<override>", ()) is None
    assert load_yaml_value("pi/6", "<override>", ()) == "pi/6"
    with pytest.raises(SpecError, match="malformed YAML"):
        load_yaml_value("[1, 2", "<override>", ("task", "q0"))
