"""``name``: the problem's name, the stem of its result files (letters, digits, '.', '_',
'-'; at most 100). Default: the file's stem, or ``problem``."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from motionuq.spec.expr import is_number
from motionuq.spec.readers import Reader, describe
from motionuq.spec.yaml_source import KeyPath

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")
"""A problem name is a result file stem: letters, digits, '.', '_', '-'; at most 100."""
DEFAULT_NAME = "problem"
"""Name of a problem without ``name:`` read from a string."""


def default_name(source: str) -> str:
    """The stem of the file ``source`` when it is a valid name, else DEFAULT_NAME."""
    if source.startswith("<"):
        return DEFAULT_NAME
    stem = Path(source).stem
    return stem if NAME_PATTERN.match(stem) else DEFAULT_NAME


def read_name(r: Reader, path: KeyPath, raw: Any) -> str:
    if not isinstance(raw, str):
        hint = "; quote it" if is_number(raw) or isinstance(raw, bool) else ""
        raise r.error(path, f"expected a string (the result file stem), "
                            f"found {describe(raw)}{hint}")
    if not NAME_PATTERN.match(raw):
        raise r.error(path, f"{raw[:40]!r} is not a valid file stem (letters, digits, "
                            "'.', '_', '-'; starting with a letter or digit; at most 100)")
    return raw
