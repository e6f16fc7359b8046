"""Safe arithmetic for numbers in problem files: ``pi/6``, ``-pi/6``, ``2*pi``, ``1e-3``.

The text is parsed by ``ast.parse(mode="eval")`` and the tree is walked with a whitelist
(numbers, the name ``pi``, ``+ - * / **``, unary ``+ -``, parentheses); nothing is ever
evaluated by Python itself. Every intermediate value is a finite float; a power is checked
*before* it is computed so that ``9**9**9`` or ``10**10000`` is refused at once.
"""

from __future__ import annotations

import ast
import math
import warnings
from typing import Any

from motionuq.errors import SpecError

MAX_EXPRESSION_LENGTH = 200
"""Longest accepted expression [characters]."""
MAX_EXPONENT = 64.0
"""Largest accepted |exponent| of a power."""
MAX_POWER_BASE = 1e100
"""Largest accepted |base| of a power."""

NAMES = {"pi": math.pi}
"""The only names an expression may use."""

_BINARY = {
    ast.Add: lambda a, b: a + b,
    ast.Sub: lambda a, b: a - b,
    ast.Mult: lambda a, b: a * b,
    ast.Div: lambda a, b: a / b,
}


def _describe(value: Any) -> str:
    """Short text of a value for messages."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def is_number(value: Any) -> bool:
    """True for an int or float that is not a bool (YAML ``true`` is not a number)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def parse_number(text: Any) -> float:
    """The value of a number or an arithmetic expression of numbers and ``pi``.

    Accepts an int or float (returned as float) or a string expression. Raises SpecError
    (without location; the caller adds it) for anything else, for NaN and infinities, and
    for expressions that are too long or whose value would be too large.
    """
    if isinstance(text, bool):
        raise SpecError(f"expected a number, found a boolean ({str(text).lower()})")
    if is_number(text):
        try:
            value = float(text)
        except OverflowError:
            raise SpecError(f"number too large: {_describe(text)}") from None
        return _finite(value, text)
    if not isinstance(text, str):
        raise SpecError(f"expected a number, found {_describe(text)}")
    stripped = text.strip()
    if not stripped:
        raise SpecError("expected a number, found an empty string")
    if len(stripped) > MAX_EXPRESSION_LENGTH:
        raise SpecError(
            f"expression longer than {MAX_EXPRESSION_LENGTH} characters: {_describe(stripped)}"
        )
    try:
        # Odd literals make the tokenizer warn (e.g. "1if"); they are refused, not warned about.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            tree = ast.parse(stripped, mode="eval")
    except (SyntaxError, ValueError, MemoryError, RecursionError):
        raise SpecError(f"expected a number, found {_describe(text)}") from None
    try:
        return _finite(_evaluate(tree.body, text), text)
    except RecursionError:
        raise SpecError(f"expression nested too deeply: {_describe(text)}") from None


def _finite(value: float, text: Any) -> float:
    if not math.isfinite(value):
        raise SpecError(f"expected a finite number, found {_describe(text)}")
    return value


def _evaluate(node: ast.AST, text: str) -> float:
    """Value of a whitelisted expression node; SpecError for anything else."""
    if isinstance(node, ast.Constant):
        if is_number(node.value):
            try:
                return _finite(float(node.value), text)
            except OverflowError:
                raise SpecError(f"number too large: {_describe(text)}") from None
        raise SpecError(f"expected a number, found {_describe(text)}")
    if isinstance(node, ast.Name):
        if node.id in NAMES:
            return NAMES[node.id]
        raise SpecError(
            f"expected a number, found {_describe(text)} "
            f"(unknown name {node.id!r}; only numbers and 'pi' are allowed)"
        )
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        operand = _evaluate(node.operand, text)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp):
        left = _evaluate(node.left, text)
        right = _evaluate(node.right, text)
        if isinstance(node.op, ast.Pow):
            return _power(left, right, text)
        operation = _BINARY.get(type(node.op))
        if operation is not None:
            if isinstance(node.op, ast.Div) and right == 0.0:
                raise SpecError(f"division by zero in {_describe(text)}")
            return _finite(operation(left, right), text)
    raise SpecError(
        f"expected a number, found {_describe(text)}; "
        "an expression may use numbers, 'pi', + - * / ** and parentheses"
    )


def _power(base: float, exponent: float, text: str) -> float:
    """base**exponent, refused before computing when it could be huge, complex or undefined."""
    if abs(exponent) > MAX_EXPONENT or abs(base) > MAX_POWER_BASE:
        raise SpecError(
            f"power too large in {_describe(text)} "
            f"(|exponent| <= {MAX_EXPONENT:g} and |base| <= {MAX_POWER_BASE:g} are allowed)"
        )
    if base < 0.0 and not float(exponent).is_integer():
        raise SpecError(f"negative number to a fractional power in {_describe(text)}")
    if base == 0.0 and exponent < 0.0:
        raise SpecError(f"zero to a negative power in {_describe(text)}")
    try:
        value = base**exponent
    except (OverflowError, ZeroDivisionError):
        raise SpecError(f"power too large in {_describe(text)}") from None
    return _finite(value, text)
