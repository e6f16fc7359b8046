"""Safe arithmetic of problem-file numbers (motionuq.spec.expr)."""

from __future__ import annotations

import math
import time

import pytest

from motionuq.errors import SpecError
from motionuq.spec.expr import MAX_EXPRESSION_LENGTH, parse_number


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("pi/6", math.pi / 6),
        ("-pi/6", -math.pi / 6),
        ("+pi", math.pi),
        ("2*pi", 2 * math.pi),
        ("(1 + 2) * 3", 9.0),
        ("2**10", 1024.0),
        ("2**-1", 0.5),
        ("-2**2", -4.0),  # Python precedence: -(2**2)
        ("(-2)**3", -8.0),
        ("1e-3", 1e-3),
        ("1.5e2", 150.0),
        ("  0.25  ", 0.25),
        ("1_000", 1000.0),
        ("pi**2 / 6", math.pi**2 / 6),
        ("10 - 2 - 3", 5.0),
        ("8 / 2 / 2", 2.0),
    ],
)
def test_expressions(text: str, expected: float) -> None:
    # identity: the walk applies the same float operations, in the same order and with the
    # same libm pow, that Python applies to the expression.
    assert parse_number(text) == expected


@pytest.mark.parametrize(("value", "expected"), [(3, 3.0), (-2.5, -2.5), (0, 0.0)])
def test_plain_numbers_pass_through(value: float, expected: float) -> None:
    result = parse_number(value)
    assert result == expected
    assert isinstance(result, float)


def test_decimal_literal_is_correctly_rounded() -> None:
    # identity: the dump writes repr(float), which round-trips: reading it back must give
    # the same float.
    for value in (0.1, 1 / 3, math.pi / 6, 1e-308, 1.7976931348623157e308):
        assert parse_number(repr(value)) == value


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (True, "boolean"),
        (False, "boolean"),
        (None, "expected a number"),
        ([1, 2], "expected a number"),
        (float("nan"), "finite"),
        (float("inf"), "finite"),
        ("abc", r"expected a number, found 'abc'"),
        ("", "empty"),
        ("   ", "empty"),
        ("e", "unknown name 'e'"),
        ("pi.real", "expected a number"),
        ("abs(-1)", "expected a number"),
        ("__import__('os')", "expected a number"),
        ("__import__('os').system('true')", "expected a number"),
        ("lambda: 1", "expected a number"),
        ("[1, 2]", "expected a number"),
        ("'1'", "expected a number"),
        ("1 if 1 else 2", "expected a number"),
        ("1 < 2", "expected a number"),
        ("5 % 2", "expected a number"),
        ("5 // 2", "expected a number"),
        ("~1", "expected a number"),
        ("not 1", "expected a number"),
        ("1j", "expected a number"),
        ("True", "expected a number"),
        ("None", "expected a number"),
        ("1 +", "expected a number"),
        ("(1", "expected a number"),
        ("1/0", "division by zero"),
        ("0**-1", "zero to a negative power"),
        ("(-8)**(1/3)", "negative number to a fractional power"),
        ("1e308 * 10", "finite"),
        ("1e400", "finite"),
        ("10**10000", "power too large"),
        ("2**65", "power too large"),
        ("1e101**2", "power too large"),
        ("9**9**9", "power too large"),
        ("x" * (MAX_EXPRESSION_LENGTH + 1), "longer than"),
        ("1" + "+1" * 150, "longer than"),
        ("(" * 150 + "1" + ")" * 150, "longer than|expected a number|nested"),
        ("1if 1else 2", "expected a number"),
    ],
)
def test_refusals(value: object, match: str) -> None:
    with pytest.raises(SpecError, match=match):
        parse_number(value)  # type: ignore[arg-type]


@pytest.mark.parametrize("text", ["9**9**9", "10**10000", "9**9**9**9", "(2**64)**(2**64)"])
def test_huge_powers_are_refused_at_once(text: str) -> None:
    start = time.perf_counter()
    with pytest.raises(SpecError, match="power too large"):
        parse_number(text)
    # Checked before computing: a computed 9**9**9 would take minutes. A refusal takes
    # microseconds; 5 s leaves room for a stall of the shared machine (one of 1 s was seen)
    # and still tells a refusal from a computation.
    assert time.perf_counter() - start < 5.0


def test_error_has_no_location() -> None:
    # The loader adds file, line and key path.
    with pytest.raises(SpecError) as info:
        parse_number("abc")
    assert info.value.file is None and info.value.line is None and info.value.key_path == ""
