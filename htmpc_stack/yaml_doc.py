"""YAML files with the line of every value, so an error can point at the bad line.

One mechanism for every file a user edits (profiles, missions): :func:`load_yaml` parses the file once
into plain Python data and a table of line numbers by key path; :meth:`YamlDoc.where` turns a path such
as ``("processes", "htmpc", "settings", "lease_ms")`` into ``profiles/sim.yaml:31: processes.htmpc.
settings.lease_ms``, the line of the nearest part of that path the file has.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from stackbase.errors import dotted

Key = str | int
"""A mapping key or a sequence index."""


@dataclass(frozen=True)
class YamlDoc:
    """A parsed YAML file: its data and the (1-based) line of each value, by key path."""

    source: str
    data: Any
    lines: Mapping[tuple[Key, ...], int] = field(default_factory=dict)

    def line(self, *path: Key) -> int | None:
        """Line of the value at ``path``, or of the nearest enclosing value the file has; None if none."""
        for end in range(len(path), -1, -1):
            if path[:end] in self.lines:
                return self.lines[path[:end]]
        return None

    def where(self, *path: Key) -> str:
        """``source:line: a.b[2].c`` for error messages (``source: ...`` when no line is known)."""
        line = self.line(*path)
        location = self.source if line is None else f"{self.source}:{line}"
        return f"{location}: {dotted(path)}" if path else location


    def where_key(self, *path: Key) -> str:
        """As :meth:`where`, for a message that names the last key itself: the line of ``path``, the
        label of its parent (``source:line: processes.a`` for ``nice -40: expected ...``)."""
        line = self.line(*path)
        location = self.source if line is None else f"{self.source}:{line}"
        return f"{location}: {dotted(path[:-1])}" if len(path) > 1 else location


@dataclass(frozen=True)
class At:
    """A place in a :class:`YamlDoc`: ``at / "tasks" / 2`` goes deeper; ``str(at)`` is ``file:line: tasks[2]``."""

    doc: YamlDoc
    path: tuple[Key, ...] = ()

    def __truediv__(self, key: Key) -> At:
        return At(self.doc, (*self.path, key))

    def __str__(self) -> str:
        return self.doc.where(*self.path)

    @property
    def key(self) -> str:
        """``file:line: parent`` for a message that names the last key itself."""
        return self.doc.where_key(*self.path)


def mapping(value: object, at: At, required: tuple[str, ...], optional: tuple[str, ...],
            error: Callable[[str], Exception], *, what: str = "") -> dict[str, Any]:
    """``value`` (the YAML value at ``at``) as a mapping that has every ``required`` key and no key beyond
    ``optional``; otherwise ``error(message)``: ``file:line: steps[0]: missing target``, ``file:line:
    tasks[0].colour: unknown colour; valid: kind, name, position``. ``what`` describes the mapping expected."""
    if not isinstance(value, dict):
        raise error(f"{at}: expected a mapping{f' {what}' if what else ''}, got {value!r}")
    missing = [key for key in required if key not in value]
    if missing:
        raise error(f"{at}: missing {', '.join(missing)}")
    unknown = sorted(str(key) for key in value if key not in required + optional)
    if unknown:
        raise error(f"{at / unknown[0]}: unknown {', '.join(unknown)}; valid: {', '.join(required + optional)}")
    return value


PLACEHOLDER = re.compile(r"<[^<>]+>")
"""A setting written ``<what to fill in>`` (e.g. ``host: <UR10 controller address>``) is a placeholder: a profile
with one is refused, naming each one, until it is filled (the ``hardware`` profile)."""


def placeholders(value: object, path: tuple[Key, ...], *, within: bool = False) -> list[tuple[tuple[Key, ...], str]]:
    """Every placeholder string under ``value`` with its path, in file order: a whole ``<...>`` string, or with
    ``within`` one that holds a placeholder (an endpoint ``tls/<the robot's address>:7447``)."""
    if isinstance(value, str):
        found = PLACEHOLDER.search(value) if within else PLACEHOLDER.fullmatch(value.strip())
        return [(path, value)] if found else []
    if isinstance(value, dict):
        return [found for key, item in value.items() for found in placeholders(item, (*path, key), within=within)]
    if isinstance(value, list):
        return [found for i, item in enumerate(value) for found in placeholders(item, (*path, i), within=within)]
    return []


def load_yaml(path: str | Path, error: Callable[[str], Exception], what: str = "file") -> YamlDoc:
    """Read and parse ``path`` (a ``what``, for messages); a missing file or bad YAML raises
    ``error(message)``, with the line for bad YAML."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc}") from exc
    return parse_yaml(text, str(path), error)


def parse_yaml(text: str, source: str, error: Callable[[str], Exception]) -> YamlDoc:
    """:func:`load_yaml` for text already read; ``source`` names it in messages."""
    try:
        data = yaml.safe_load(text)
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}" if mark is not None else source
        raise error(f"{where}: not valid YAML: {exc}") from exc
    lines: dict[tuple[Key, ...], int] = {}
    if node is not None:
        _index(node, (), lines)
    return YamlDoc(source, data, lines)


def _index(node: yaml.Node, path: tuple[Key, ...], lines: dict[tuple[Key, ...], int]) -> None:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node.value)
            _index(value_node, (*path, key), lines)
            lines[(*path, key)] = key_node.start_mark.line + 1  # the key's line: where a reader looks
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _index(item, (*path, i), lines)
