"""The tolerance policy of tests/README.md, checked on every test module: no literal
tolerance below the floor, and no exact comparison without a comment naming why it is
an identity or exact by construction."""

from __future__ import annotations

import ast
import io
import operator
import tokenize
from pathlib import Path

import pytest
from tests_support import ROUNDING_FLOOR

TESTS = Path(__file__).resolve().parent
# Keywords that carry a tolerance: numpy's assert_allclose / isclose / allclose, and
# pytest.approx.
TOLERANCE_KEYWORDS = ("atol", "rtol", "abs", "rel")
EXACT_CALLS = ("assert_array_equal", "array_equal", "assert_equal", "array_equiv")  # names
REASONS = ("identity:", "exact:")
# The comment that names the reason may stand on the call's lines or this many lines above.
LINES_ABOVE = 3

_ARITHMETIC = {
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Pow: operator.pow,
}


def _constant(node: ast.expr) -> float | None:
    """The value of a tolerance written with literals only (1e-15, 2 * 1e-16, -0.0), or None
    where it names anything else (a bound computed in the test)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        inner = _constant(node.operand)
        return None if inner is None else (-inner if isinstance(node.op, ast.USub) else inner)
    if isinstance(node, ast.BinOp) and type(node.op) in _ARITHMETIC:
        left, right = _constant(node.left), _constant(node.right)
        if left is None or right is None:
            return None
        return float(_ARITHMETIC[type(node.op)](left, right))
    return None


def _call_name(call: ast.Call) -> str:
    func = call.func
    if isinstance(func, ast.Attribute):
        return func.attr
    if isinstance(func, ast.Name):
        return func.id
    return ""


def _comments(source: str) -> dict[int, str]:
    """Comment text by line number."""
    found: dict[int, str] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            found[token.start[0]] = token.string
    return found


def policy_breaches(source: str, name: str) -> list[str]:
    """Every place in one module's source that breaks the policy, as 'name:line: why'."""
    tree = ast.parse(source)
    comments = _comments(source)
    breaches = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        for keyword in node.keywords:
            if keyword.arg not in TOLERANCE_KEYWORDS:
                continue
            value = _constant(keyword.value)
            if value is not None and value != 0.0 and abs(value) < ROUNDING_FLOOR:
                breaches.append(
                    f"{name}:{node.lineno}: {keyword.arg}={value:g} is below the floor "
                    f"{ROUNDING_FLOOR:g}"
                )
        if _call_name(node) in EXACT_CALLS:
            lines = range(node.lineno - LINES_ABOVE, (node.end_lineno or node.lineno) + 1)
            if not any(
                reason in comments.get(line, "") for line in lines for reason in REASONS
            ):
                breaches.append(
                    f"{name}:{node.lineno}: {_call_name(node)} without an 'identity:' or "
                    "'exact:' comment"
                )
    return breaches


def test_every_test_module_keeps_the_tolerance_policy():
    breaches = []
    for path in sorted(TESTS.glob("*.py")):
        breaches += policy_breaches(path.read_text(), path.name)
    assert not breaches, "\n".join(breaches)


@pytest.mark.parametrize(
    ("source", "count"),
    [
        ("np.testing.assert_allclose(a, b, rtol=0, atol=5e-16)\n", 1),  # a breach
        ("np.testing.assert_allclose(a, b, rtol=1e-15)\n", 1),  # a breach
        ("assert x == pytest.approx(y, abs=2 * 1e-16)\n", 1),
        ("np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)\n", 0),
        ("np.testing.assert_allclose(a, b, rtol=0, atol=bound)\n", 0),
        ("np.testing.assert_array_equal(a, b)\n", 1),  # a breach
        ("np.testing.assert_array_equal(a, b)  # identity: a rerun of the same solve\n", 0),
        ("# exact: integer indices\nnp.testing.assert_array_equal(\n    a, b\n)\n", 0),
        ("assert np.array_equal(a, b)\n", 1),
    ],
)
def test_the_policy_check_finds_what_it_should(source, count):
    assert len(policy_breaches(source, "m.py")) == count
