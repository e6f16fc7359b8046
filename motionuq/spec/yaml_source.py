"""YAML with line numbers: plain Python data plus a map from key paths to source lines.

The text is composed into nodes by PyYAML's safe loader (``yaml.compose``), so every key and
value keeps its line; the nodes are then turned into plain dicts, lists and scalars. Keys
are strings, duplicate keys are errors (naming both lines), aliases are expanded with a
budget (no "billion laughs"), and every failure is a SpecError with file and line.

A key path is a tuple of mapping keys (str) and list indices (int), written with dots:
``("links", 1, "length")`` is ``links.1.length``. Keys may themselves contain dots
(``uncertainty.parameters`` is keyed by parameter paths such as ``links.1.length``); the
tuple form keeps them apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import yaml

from motionuq.errors import SpecError

KeyPath = tuple[str | int, ...]

MAX_FILE_CHARACTERS = 1_000_000
"""Largest accepted problem file [characters]."""
MAX_NODES = 100_000
"""Largest number of YAML nodes after expanding aliases."""
MAX_DEPTH = 64
"""Deepest accepted nesting of mappings and lists."""

# libyaml's parser is about 20 times faster and caps nesting at 1000 levels itself; the pure
# Python one is the fallback where PyYAML was built without it. Both give the same nodes.
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

_STR_TAG = "tag:yaml.org,2002:str"
_SEQ_TAG = "tag:yaml.org,2002:seq"
_MAP_TAG = "tag:yaml.org,2002:map"


def format_path(path: KeyPath) -> str:
    """Dotted text of a key path: ``("links", 1, "length")`` -> ``links.1.length``."""
    return ".".join(str(part) for part in path)


@dataclass
class YamlDocument:
    """A loaded problem document: plain data, the line of every key path, and its origin.

    ``lines[path]`` is the 1-based line of a mapping key (for mapping entries) or of a list
    item. ``origins[path]`` names the override (``"uncertainty.order=3"``) that set a value,
    which then has no line.
    """

    data: dict[str, Any]
    source: str
    lines: dict[KeyPath, int] = field(default_factory=dict)
    origins: dict[KeyPath, str] = field(default_factory=dict)

    def line(self, path: KeyPath) -> int | None:
        """Line of ``path``, or of its nearest ancestor with a line; None if set by an override."""
        if self.origin(path) is not None:
            return None
        for end in range(len(path), -1, -1):
            line = self.lines.get(path[:end])
            if line is not None:
                return line
        return None

    def origin(self, path: KeyPath) -> str | None:
        """The override that set ``path`` or one of its ancestors, if any."""
        for end in range(len(path), -1, -1):
            origin = self.origins.get(path[:end])
            if origin is not None:
                return origin
        return None

    def error(self, path: KeyPath, message: str) -> SpecError:
        """A SpecError at ``path`` naming this document's file and the line (or override)."""
        origin = self.origin(path)
        if origin is not None:
            message = f"{message} (set by override {origin!r})"
        return SpecError(
            message, key_path=format_path(path), file=self.source, line=self.line(path)
        )


def _mark_line(error: yaml.YAMLError, text: str) -> int | None:
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    if mark is not None:
        return mark.line + 1
    position = getattr(error, "position", None)  # yaml.reader.ReaderError
    if isinstance(position, int):
        return text.count("\n", 0, position) + 1
    return None


def _yaml_message(error: yaml.YAMLError) -> str:
    problem = getattr(error, "problem", None)
    if problem:
        context = getattr(error, "context", None)
        return f"{context}: {problem}" if context else str(problem)
    return str(error).splitlines()[0] if str(error) else type(error).__name__


def compose(text: str, source: str) -> yaml.Node | None:
    """The YAML node tree of ``text`` (None for an empty document); SpecError if malformed."""
    if len(text) > MAX_FILE_CHARACTERS:
        raise SpecError(
            f"file larger than {MAX_FILE_CHARACTERS} characters; is this a problem file?",
            file=source,
        )
    try:
        return yaml.compose(text, Loader=_LOADER)
    except yaml.YAMLError as error:
        line = _mark_line(error, text)
        message = f"malformed YAML: {_yaml_message(error)}"
        lines = text.splitlines()
        if line is not None and 0 < line <= len(lines) and "\t" in lines[line - 1]:
            message += " (a tab on this line: YAML indents with spaces)"
        raise SpecError(message, file=source, line=line) from None
    except RecursionError:
        raise SpecError("malformed YAML: nesting too deep", file=source) from None


class _Converter:
    """Turns a node tree into plain data, recording lines and refusing what YAML allows but a
    problem file does not (non-string keys, duplicate keys, recursive or exploding aliases)."""

    def __init__(self, source: str, base: KeyPath = (), line_offset: int = 0) -> None:
        self.source = source
        self.base = base
        self.line_offset = line_offset
        self.lines: dict[KeyPath, int] = {}
        self.constructor = yaml.SafeLoader("")
        self.n_nodes = 0
        self.active: set[int] = set()

    def line(self, node: yaml.Node) -> int:
        return node.start_mark.line + 1 + self.line_offset

    def error(self, path: KeyPath, node: yaml.Node, message: str) -> SpecError:
        return SpecError(
            message, key_path=format_path(self.base + path), file=self.source, line=self.line(node)
        )

    def convert(self, node: yaml.Node, path: KeyPath = ()) -> Any:
        self.n_nodes += 1
        if self.n_nodes > MAX_NODES:
            raise self.error(path, node, f"more than {MAX_NODES} YAML nodes (aliases expanded)")
        if len(path) > MAX_DEPTH:
            raise self.error(path, node, f"nested deeper than {MAX_DEPTH} levels")
        if id(node) in self.active:
            raise self.error(path, node, "recursive alias")
        if isinstance(node, yaml.ScalarNode):
            try:
                return self.constructor.construct_object(node, deep=True)
            except (yaml.YAMLError, ValueError, OverflowError) as error:
                message = _yaml_message(error) if isinstance(error, yaml.YAMLError) else error
                raise self.error(path, node, f"malformed YAML value: {message}") from None
        if node.tag not in (_SEQ_TAG, _MAP_TAG):
            raise self.error(path, node, f"unsupported YAML tag {node.tag!r}")
        self.active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                items = []
                for index, item in enumerate(node.value):
                    self.lines[(*path, index)] = self.line(item)
                    items.append(self.convert(item, (*path, index)))
                return items
            if isinstance(node, yaml.MappingNode):
                return self.convert_mapping(node, path)
        finally:
            self.active.discard(id(node))
        raise self.error(path, node, f"unsupported YAML node {type(node).__name__}")

    def convert_mapping(self, node: yaml.MappingNode, path: KeyPath) -> dict[str, Any]:
        mapping: dict[str, Any] = {}
        first_line: dict[str, int] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise self.error(path, key_node, "merge keys ('<<') are not supported")
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag != _STR_TAG:
                shown = key_node.value if isinstance(key_node, yaml.ScalarNode) else "a collection"
                raise self.error((*path, str(shown)), key_node,
                                 f"keys must be strings, found {shown!r}")
            key = key_node.value
            if key in first_line:
                raise self.error(
                    (*path, key),
                    key_node,
                    f"duplicate key {key!r} (first given at line {first_line[key]})",
                )
            first_line[key] = self.line(key_node)
            self.lines[(*path, key)] = self.line(key_node)
            mapping[key] = self.convert(value_node, (*path, key))
        return mapping


def load_yaml(text: str, source: str = "<string>") -> YamlDocument:
    """Parse a problem document: its top level must be a non-empty mapping."""
    node = compose(text, source)
    if node is None:
        raise SpecError("empty problem file; expected a mapping of keys such as 'system'",
                        file=source, line=1)
    converter = _Converter(source)
    data = converter.convert(node)
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else f"{data!r}"
        raise SpecError(
            f"expected a mapping of keys (system:, task:, ...) at the top level, found {kind}",
            file=source,
            line=node.start_mark.line + 1,
        )
    if not data:
        raise SpecError("empty problem file; expected a mapping of keys such as 'system'",
                        file=source, line=1)
    document = YamlDocument(data=data, source=source, lines=converter.lines)
    document.lines[()] = node.start_mark.line + 1
    return document


def load_yaml_value(text: str, source: str, path: KeyPath) -> Any:
    """A YAML scalar or flow collection (``2``, ``[0.1, 0.2]``, ``{low: 1, high: 2}``) as
    plain data; errors name ``source`` and ``path``. An empty text is null."""
    try:
        node = compose(text, source)
    except SpecError as error:
        raise SpecError(error.message, key_path=format_path(path), file=source) from None
    if node is None:
        return None
    value = _Converter(source, base=path).convert(node)
    return value
