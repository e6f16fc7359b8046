"""Generic typed readers of problem-file values, each naming the key path and line.

A ``Reader`` holds the document being read and the errors found so far. Every reader is a
function ``reader(r, path, raw, ...)`` that returns the checked value or raises a located
SpecError (``r.error(path, message)``); ``r.attempt`` and ``r.optional`` run one, record
its error and return FAILED instead, so that one bad value does not hide the others.
``Failed`` is raised by a reader whose errors are already recorded.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from motionuq.errors import SpecError
from motionuq.spec import roots
from motionuq.spec.expr import is_number, parse_number
from motionuq.spec.schema import MAX_MAGNITUDE
from motionuq.spec.yaml_source import KeyPath, YamlDocument

FAILED: Any = object()
"""What attempt() and optional() return when the reader's error was recorded."""


class Failed(SpecError):
    """Raised by a reader whose errors were already recorded; not itself reported."""

    def __init__(self) -> None:
        super().__init__("(errors recorded)")


class Reader:
    """A document being read, and the errors found in it so far."""

    def __init__(self, document: YamlDocument) -> None:
        self.doc = document
        self.errors: list[SpecError] = []

    def error(self, path: KeyPath, message: str, follows: str | None = None) -> SpecError:
        """A SpecError at ``path`` (file, line or override, key path). ``follows``: the
        root (`motionuq.spec.roots.ROOTS`) the failed check compared the value with; the
        error is dropped when that root is itself in error."""
        error = self.doc.error(path, message)
        error.follows = follows  # type: ignore[attr-defined]
        return error

    def note(self, path: KeyPath, message: str) -> None:
        """Record an error at ``path`` and go on."""
        self.errors.append(self.error(path, message))

    def attempt(self, function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
        """function(self, *args, **kwargs), or FAILED after recording its SpecError."""
        try:
            return function(self, *args, **kwargs)
        except Failed:
            return FAILED
        except SpecError as error:
            self.errors.append(error)
            return FAILED

    def optional(self, raw: dict[str, Any], key: str, default: Any,
                 reader: Callable[..., Any], path: KeyPath, *args: Any, **kwargs: Any) -> Any:
        """reader(self, path + (key,), raw[key], ...) or ``default`` if the key is absent;
        FAILED on a recorded error."""
        if key not in raw:
            return default
        return self.attempt(reader, (*path, key), raw[key], *args, **kwargs)

    @staticmethod
    def failed(*values: Any) -> bool:
        """True when any of the values is FAILED."""
        return any(value is FAILED for value in values)

    def raise_errors(self) -> None:
        """Raise the first recorded error, ``.errors`` holding all that are reported and
        ``.dropped`` those that follow from another (`motionuq.spec.roots.arrange`: the
        errors at keys other keys are read against first, then file order; errors from
        overrides, which have no line, last in each)."""
        if not self.errors:
            return
        reported, dropped = roots.arrange(self.errors)
        first = reported[0]
        first.errors = tuple(reported)  # type: ignore[attr-defined]
        first.dropped = tuple(dropped)  # type: ignore[attr-defined]
        raise first


def describe(value: Any) -> str:
    """How a wrong value reads in a message."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return repr(text)
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "a mapping" if value else "an empty mapping"
    if is_number(value):
        return repr(value)
    return f"a {type(value).__name__}"


def fmt(value: float) -> str:
    """A number in a message: 6 significant digits."""
    return f"{value:.6g}"


def unknown_key(key: str, allowed: Iterable[str]) -> str:
    """The message for an unknown key: a near miss, or the valid keys."""
    allowed = list(allowed)
    close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if close:
        return f"unknown key {key!r}; did you mean {close[0]!r}?"
    return f"unknown key {key!r}; valid keys: {', '.join(allowed)}"


def mapping(
    r: Reader,
    path: KeyPath,
    raw: Any,
    allowed: Sequence[str],
    required: Sequence[str] = (),
    *,
    null_is_empty: bool = True,
) -> dict[str, Any]:
    """``raw`` as a mapping; unknown keys are recorded (with a near miss), missing required
    keys raise."""
    if raw is None and null_is_empty:
        raw = {}
    if not isinstance(raw, dict):
        raise r.error(path, f"expected a mapping with keys {', '.join(allowed)}; "
                            f"found {describe(raw)}")
    for key in raw:
        if key not in allowed:
            r.note((*path, key), unknown_key(key, allowed))
    missing = [key for key in required if key not in raw]
    if missing:
        also = f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else ""
        raise r.error((*path, missing[0]), f"required key is missing{also}")
    return raw


def number(
    r: Reader,
    path: KeyPath,
    raw: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    allow_inf: bool = False,
    what: str = "",
) -> float:
    """A finite number (or an expression of numbers and pi) within the given bounds and at
    most MAX_MAGNITUDE in magnitude; ``allow_inf`` also takes +-.inf."""
    if allow_inf and isinstance(raw, float) and math.isinf(raw):
        value = raw
    else:
        if raw is None or isinstance(raw, (list, dict)):
            raise r.error(path, f"expected a number, found {describe(raw)}")
        try:
            value = parse_number(raw)
        except SpecError as error:
            raise r.error(path, error.message) from None
    if math.isfinite(value) and abs(value) > MAX_MAGNITUDE:
        hint = "; write .inf for no limit" if allow_inf else ""
        raise r.error(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude, "
                            f"found {fmt(value)}{hint}")
    bounds(r, path, value, gt=gt, ge=ge, lt=lt, le=le, what=what)
    return value


def bounds(
    r: Reader,
    path: KeyPath,
    value: float,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    what: str = "",
) -> None:
    """Raise unless ``value`` is > gt, >= ge, < lt and <= le (those given)."""
    label = f" ({what})" if what else ""
    for bound, holds, sign in (
        (gt, lambda b: value > b, ">"),
        (ge, lambda b: value >= b, ">="),
        (lt, lambda b: value < b, "<"),
        (le, lambda b: value <= b, "<="),
    ):
        if bound is not None and not holds(bound):
            raise r.error(path, f"must be {sign} {fmt(bound)}{label}, found {fmt(value)}")


def integer(r: Reader, path: KeyPath, raw: Any, *, ge: int | None = None, what: str = "") -> int:
    """An integer (integral floats and expressions are accepted) >= ge."""
    if isinstance(raw, int) and not isinstance(raw, bool):
        value = raw
    else:
        if raw is None or isinstance(raw, (list, dict)):
            raise r.error(path, f"expected an integer, found {describe(raw)}")
        try:
            value_float = parse_number(raw)
        except SpecError as error:
            raise r.error(path, error.message.replace("a number", "an integer")) from None
        if not value_float.is_integer():
            raise r.error(path, f"expected an integer, found {describe(raw)}")
        value = int(value_float)
    if ge is not None and value < ge:
        label = f" ({what})" if what else ""
        raise r.error(path, f"must be >= {ge}{label}, found {value}")
    return value


def choice(r: Reader, path: KeyPath, raw: Any, choices: Sequence[str]) -> str:
    """One of ``choices``; the error lists them (with a near miss)."""
    if not isinstance(raw, str):
        raise r.error(path, f"expected one of {', '.join(choices)}; found {describe(raw)}")
    if raw not in choices:
        close = difflib.get_close_matches(raw, choices, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise r.error(path, f"unknown value {raw!r}{hint} (valid: {', '.join(choices)})")
    return raw


def vector(r: Reader, path: KeyPath, raw: Any, n: int, what: str,
           follows: str | None = None, **limits: Any) -> tuple[float, ...]:
    """A list of exactly n numbers; ``limits`` as for number(). ``follows``: the root n is
    (`motionuq.spec.roots`), which a wrong length then follows from; the entries are then
    checked even when the length is wrong (its error may be dropped, theirs stand)."""
    if not isinstance(raw, list):
        raise r.error(path, f"expected a list of {n} numbers ({what}), found {describe(raw)}")
    if len(raw) != n and follows is None:
        raise r.error(path, f"expected {n} values ({what}), found {len(raw)}")
    values = [r.attempt(number, (*path, i), item, **limits) for i, item in enumerate(raw)]
    if len(raw) != n:
        raise r.error(path, f"expected {n} values ({what}), found {len(raw)}", follows)
    if r.failed(*values):
        raise Failed
    return tuple(values)
