"""YAML with line numbers: :func:`load_yaml` and the :class:`LineDict` / :class:`LineList` it builds.

PyYAML forgets where a value came from once it is loaded. Sweep files need that to name the
line of a bad key, so mappings and sequences are loaded as ``dict`` / ``list`` subclasses that
remember the (1-based) line of every key and item, read from PyYAML's node marks.
"""

from __future__ import annotations

from typing import Any

import yaml

__all__ = ["LineDict", "LineList", "YamlError", "load_yaml"]


class YamlError(ValueError):
    """A file that is not valid YAML, or repeats a key; the message names the line."""


class LineDict(dict):
    """A ``dict`` loaded from YAML that knows the line of itself and of each of its keys.

    Attributes:
        line: the line the mapping starts on.
        lines: the line of each key.
    """

    line: int = 0
    lines: dict[Any, int]

    def line_of(self, key: Any) -> int:
        """The line of ``key`` (the mapping's own line for a key it does not hold)."""
        return getattr(self, "lines", {}).get(key, self.line)


class LineList(list):
    """A ``list`` loaded from YAML that knows the line of itself and of each item.

    Attributes:
        line: the line the sequence starts on.
        lines: the line of each item, by index.
    """

    line: int = 0
    lines: list[int]

    def line_of(self, index: int) -> int:
        """The line of item ``index``."""
        lines = getattr(self, "lines", [])
        return lines[index] if 0 <= index < len(lines) else self.line


class _Loader(yaml.SafeLoader):
    """SafeLoader building :class:`LineDict` / :class:`LineList` and refusing repeated keys."""


def _mapping(loader: _Loader, node: yaml.MappingNode) -> LineDict:
    loader.flatten_mapping(node)  # resolves YAML merge keys (<<) as SafeLoader does
    out = LineDict()
    out.line = node.start_mark.line + 1
    out.lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        line = key_node.start_mark.line + 1
        try:
            hash(key)
        except TypeError:
            raise YamlError(f"line {line}: a mapping key must be a scalar, got {key!r}") from None
        if key in out:
            raise YamlError(f"line {line}: key {key!r} repeats the key of line {out.lines[key]}")
        out[key] = loader.construct_object(value_node, deep=True)
        out.lines[key] = line
    return out


def _sequence(loader: _Loader, node: yaml.SequenceNode) -> LineList:
    out = LineList(loader.construct_object(child, deep=True) for child in node.value)
    out.line = node.start_mark.line + 1
    out.lines = [child.start_mark.line + 1 for child in node.value]
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _sequence)


def load_yaml(text: str, *, source: str = "<string>") -> Any:
    """Loads one YAML document (safe types only), keeping the line of every key and item.

    Args:
        text: the YAML text.

    Keyword Args:
        source: the file name used in error messages.

    Raises:
        YamlError: ``"<source>:<line>:<column>: ..."`` for a syntax error, a repeated key
            or several documents.

    Example:
        >>> doc = load_yaml("method: grid\\nparameters:\\n  seed:\\n    values: [0, 1]\\n")
        >>> doc["parameters"]["seed"]["values"], doc.line_of("parameters")
        ([0, 1], 2)
        >>> doc["parameters"].line_of("seed"), doc["parameters"]["seed"].line
        (3, 4)
    """
    try:
        documents = list(yaml.load_all(text, Loader=_Loader))  # a SafeLoader subclass
    except YamlError as exc:
        raise YamlError(f"{source}: {exc}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        raise YamlError(f"{where}: not valid YAML: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise YamlError(f"{source}: not valid YAML: {exc}") from None
    if len(documents) > 1:
        raise YamlError(f"{source}: holds {len(documents)} YAML documents; a sweep file holds one")
    return documents[0] if documents else None
