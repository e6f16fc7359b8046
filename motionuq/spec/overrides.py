"""``--set KEY.PATH=VALUE`` overrides, applied to the raw document before validation.

VALUE is parsed as YAML (``uncertainty.order=3``, ``task.q0=[0, pi/2]``). Keys may contain
dots (``uncertainty.parameters.links.1.length.std=0.01``): the longest existing key wins,
then a new parameter path, then one part. Unknown intermediate keys are created (the
validation then names them and the override); list indices must exist.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from motionuq.errors import SpecError
from motionuq.spec.readers import describe
from motionuq.spec.schema import DISTRIBUTIONS
from motionuq.spec.yaml_source import KeyPath, YamlDocument, format_path, load_yaml_value

_DISTRIBUTION_KEYS = {"distribution"} | {n for names in DISTRIBUTIONS.values() for n in names}
"""Keys inside one uncertain parameter's mapping."""


def apply_overrides(document: YamlDocument, overrides: Sequence[str]) -> None:
    """Apply ``key.path=value`` texts (value parsed as YAML) to the document's raw data, in
    order, recording each set path's origin."""
    for text in overrides:
        _apply_override(document, text)


def _apply_override(document: YamlDocument, text: str) -> None:
    source = document.source

    def fail(message: str, path: KeyPath = ()) -> SpecError:
        return SpecError(f"override {text!r}: {message}", key_path=format_path(path),
                         file=source)

    key_text, sep, value_text = text.partition("=")
    key_text = key_text.strip()
    parts = key_text.split(".")
    if not sep or not key_text or any(not part.strip() for part in parts):
        raise fail("expected KEY.PATH=VALUE, e.g. uncertainty.order=3")
    parts = [part.strip() for part in parts]
    try:
        value = load_yaml_value(value_text.strip(), source, tuple(parts))
    except SpecError as error:
        raise fail(f"bad value: {error.message}", tuple(parts)) from None

    node: Any = document.data
    path: KeyPath = ()
    i = 0
    while True:
        if isinstance(node, dict):
            remaining = parts[i:]
            # Keys may contain dots (uncertainty.parameters.links.1.length): prefer the longest
            # existing key, then a new parameter path, then one part.
            for j in range(len(remaining), 0, -1):
                if ".".join(remaining[:j]) in node:
                    break
            else:
                if path == ("uncertainty", "parameters"):
                    split = len(remaining) > 1 and remaining[-1] in _DISTRIBUTION_KEYS
                    j = len(remaining) - 1 if split else len(remaining)
                else:
                    j = 1
            key = ".".join(remaining[:j])
            i += j
            if i == len(parts):
                node[key] = value
                document.origins[(*path, key)] = text
                return
            if key not in node:
                node[key] = {}
                document.origins[(*path, key)] = text
            node, path = node[key], (*path, key)
        elif isinstance(node, list):
            part = parts[i]
            if not (part.isdecimal() and part.isascii()) or int(part) >= len(node):
                valid = f"0..{len(node) - 1}" if node else "none: the list is empty"
                raise fail(f"{format_path(path)} has no item {part!r} (valid indices: {valid})",
                           path)
            index = int(part)
            i += 1
            if i == len(parts):
                node[index] = value
                document.origins[(*path, index)] = text
                return
            node, path = node[index], (*path, index)
        else:
            raise fail(f"{format_path(path) or 'the document'} is {describe(node)}, not a "
                       "mapping or list", path)
