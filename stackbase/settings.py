"""Declarative settings: each field of a frozen dataclass declares its kind, unit, bounds, default and doc once.

The class validates itself from those declarations on construction, a listing
(``htmpc-stack settings``, docs/SETTINGS.md) and command-line parsers are derived from them, and an error
names the failing setting in its ``path`` attribute (:class:`~stackbase.errors.SettingError`), from which
a profile loader reports ``file:line``. Example::

    from dataclasses import dataclass

    from stackbase.checks import Choice, Integer, Number, Text
    from stackbase.settings import Settings, setting

    @dataclass(frozen=True, kw_only=True)
    class RtdeSettings(Settings):
        \"\"\"The RTDE backend's settings.\"\"\"

        host: str = setting(Text(), "127.0.0.1", "the controller's address")
        port: int = setting(Integer(lo=1, hi=65535), 30004, "its RTDE port")
        watchdog_s: float = setting(Number(lo=0.008, unit="s"), 0.1, "stop when no command arrives within this")
        mode: str = setting(Choice(("servo", "speed")), "speed", "how commands reach the arm")

        def _check(self) -> None:  # only what the declarations cannot say: relations between fields
            ...

    RtdeSettings(watchdog_s=0.001)   # SettingError: watchdog_s 0.001: expected a finite number >= 0.008 [s]

A group of settings nests in another with :class:`Group` (``rtde: RtdeSettings = setting(Group(RtdeSettings),
doc="...")``): a mapping becomes the nested class, its errors name ``rtde.port`` (path ``("rtde", "port")``)
and the listing shows its rows under the prefix ``rtde.``. A subclass may redeclare a field's default with a
plain annotation (``name: str = "htmpc"``): the kind and doc are inherited. A field declared without
:func:`setting` (e.g. a session object the node's loader fills in) is not a setting: neither checked nor
listed. :func:`same_as` declares a field as another class declares it (a node's setting passed on to a library's
settings class).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from stackbase.checks import Kind
from stackbase.errors import SettingError

__all__ = ["Declared", "Group", "Settings", "entries", "markdown_table", "rows", "same_as", "setting",
           "show", "text_table"]

_KEY = "stackbase.setting"


def setting(kind: Kind, default: Any = dataclasses.MISSING, doc: str = "", *,
            factory: Callable[[], Any] | Any = dataclasses.MISSING) -> Any:
    """Declare a setting: its kind (type, unit, bounds, choices), its default (none: required) and a doc line.

    ``factory`` makes the default of a mutable or costly value, as ``dataclasses.field(default_factory=...)``.
    """
    return dataclasses.field(default=default, default_factory=factory, metadata={_KEY: (kind, doc)})


def same_as(cls: type, name: str, default: Any = dataclasses.MISSING) -> Any:
    """Declare a setting as ``cls`` declares its field ``name`` (kind and doc; its default unless ``default``):
    a node's setting that it hands to a library's settings class keeps one declaration."""
    entry = next((e for e in entries(cls) if e.name == name), None)
    if entry is None:
        raise TypeError(f"{cls.__name__} declares no setting {name!r}")
    chosen = entry.default if default is dataclasses.MISSING else default
    return setting(entry.kind, chosen, entry.doc)


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Base of a frozen dataclass of settings; validates each declared field on construction, then :meth:`_check`.

    A subclass's own ``__post_init__``, if any, calls ``super().__post_init__()`` first.
    """

    def __post_init__(self) -> None:
        for entry in entries(type(self)):
            object.__setattr__(self, entry.name, entry.kind.parse(entry.name, getattr(self, entry.name)))
        self._check()

    def _check(self) -> None:
        """Raise :class:`SettingError` if the fields, each valid, are inconsistent together."""


@dataclass(frozen=True)
class Group(Kind):
    """A nested group of settings: an instance of ``cls`` (a :class:`Settings` class) or the mapping of its
    fields; an error inside it names ``<this field>.<its field>``."""

    cls: type[Settings]
    type_name = "group"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Settings:
        if isinstance(value, self.cls):
            return value
        if not isinstance(value, Mapping):
            raise self.fail(name, value)
        path = name if isinstance(name, tuple) else (name,)
        known = {f.name for f in dataclasses.fields(self.cls) if f.init}
        unknown = sorted(set(map(str, value)) - known)
        if unknown:
            valid = ", ".join(sorted(known))
            raise SettingError((*path, unknown[0]), f"is not a setting of {path[-1]}; valid: {valid}")
        try:
            return self.cls(**value)
        except SettingError as exc:
            raise exc.within(*path) from None

    def expected(self) -> str:
        return f"a mapping of the settings {', '.join(e.name for e in entries(self.cls))}"


@dataclass(frozen=True)
class Declared:
    """One declared setting of a class: name, kind, default (``dataclasses.MISSING``: required) and doc."""

    name: str
    kind: Kind
    default: Any
    doc: str

    @property
    def required(self) -> bool:
        return self.default is dataclasses.MISSING


_ENTRIES: dict[type, tuple[Declared, ...]] = {}


def entries(cls: type) -> tuple[Declared, ...]:
    """The declared settings of ``cls`` in field order, a redeclared default taking its kind and doc from the
    nearest base class that declares it."""
    found = _ENTRIES.get(cls)
    if found is None:
        found = tuple(entry for f in dataclasses.fields(cls) if (entry := _entry(cls, f)) is not None)
        _ENTRIES[cls] = found
    return found


def _entry(cls: type, f: dataclasses.Field[Any]) -> Declared | None:
    declared = next((vars(base)["__dataclass_fields__"][f.name].metadata[_KEY] for base in cls.__mro__
                     if f.name in vars(base).get("__dataclass_fields__", {})
                     and _KEY in vars(base)["__dataclass_fields__"][f.name].metadata), None)
    if declared is None:
        return None
    default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
    return Declared(f.name, declared[0], default, declared[1])


def rows(cls: type, prefix: str = "", *, skip: tuple[str, ...] = ()) -> list[dict[str, str]]:
    """One row per field of ``cls`` but those in ``skip`` (a nested :class:`Group`'s rows follow under
    ``prefix.``): name, type, unit, default, bounds, doc, as text. A field not declared with :func:`setting`
    (a configuration not yet declared with the spec) shows its annotation as its type, and no bounds or doc."""
    declared = {entry.name: entry for entry in entries(cls)}
    table = []
    for f in dataclasses.fields(cls):
        if f.name in skip or not f.init:
            continue
        entry = declared.get(f.name)
        name = f"{prefix}{f.name}"
        if entry is None:
            default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
            table.append(dict(name=name, type=str(f.type), unit="", bounds="", doc="",
                              default="(required)" if default is dataclasses.MISSING else show(default)))
        elif isinstance(entry.kind, Group):
            table.append(dict(name=name, type="group", unit="", default="", bounds="", doc=entry.doc))
            table.extend(rows(entry.kind.cls, f"{name}."))
        else:
            table.append(dict(name=name, type=entry.kind.type_name, unit=entry.kind.unit, bounds=entry.kind.bounds(),
                              default="(required)" if entry.required else show(entry.default), doc=entry.doc))
    return table


COLUMNS = ("name", "type", "unit", "default", "bounds", "doc")


def markdown_table(cls: type, *, skip: tuple[str, ...] = (), prefix: str = "") -> str:
    """The settings of ``cls`` as a Markdown table (docs/SETTINGS.md), without the fields in ``skip``; each name
    after ``prefix`` (a section's: ``rtde.``)."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for row in rows(cls, prefix, skip=skip):
        cells = [row[c].replace("|", "\\|") for c in COLUMNS]
        cells[0] = f"`{cells[0]}`"
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def text_table(cls: type, *, skip: tuple[str, ...] = (), prefix: str = "") -> str:
    """The settings of ``cls`` as aligned columns for a terminal, without the fields in ``skip``; each name after
    ``prefix``."""
    table = [dict(zip(COLUMNS, COLUMNS, strict=True)), *rows(cls, prefix, skip=skip)]
    widths = {c: max(len(row[c]) for row in table) for c in COLUMNS[:-1]}
    return "\n".join("  ".join([*(row[c].ljust(widths[c]) for c in COLUMNS[:-1]), row["doc"]]).rstrip()
                     for row in table)


def show(value: object) -> str:
    """A default as a profile writes it: ``true``, ``null``, ``[ee, base]``, ``0.5``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, tuple | list):
        return "[" + ", ".join(show(item) for item in value) + "]"
    if isinstance(value, Settings):
        return ""
    return str(value)
