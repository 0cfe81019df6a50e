"""The schema machinery of the messages: field specs, the validated ``Struct`` base and its JSON Schema.

Every message is a frozen dataclass whose fields each declare a :class:`Spec` (type, shape, range,
description with units). One generic mechanism derives from those specs the validation (run on
construction, so an invalid message can be neither decoded nor built and sent), the JSON encoding
and the JSON Schema (draft 2020-12) that the recorder writes into MCAP files for Foxglove. The
top-level :class:`~htmpc_stack.messages.message.Message`, its registry and the codec are in
:mod:`htmpc_stack.messages.message`.
"""

from __future__ import annotations

import dataclasses
from abc import abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from stackbase.checks import Choice, Integer, Items, Kind, Number, OrNone, Text
from stackbase.errors import InputError, SettingError

INT64_MAX = 2**63 - 1


class MessageError(InputError):
    """A message that fails decoding or validation; the text names the offending field.

    ``field`` is the dotted path inside the message (e.g. ``tasks[0].reference.t_s[3]``),
    ``reason`` what is wrong with it.
    """

    def __init__(self, field: str, reason: str, owner: str = "") -> None:
        self.field = field
        self.reason = reason
        self.owner = owner
        where = ".".join(part for part in (owner, field) if part)
        super().__init__(f"{where}: {reason}" if where else reason)


# ---------------------------------------------------------------------------------------------
# Field specs: the kinds of stackbase.checks (one validation system for settings and messages), each with its
# JSON encoding and its JSON Schema. A failing value raises SettingError at its path; Struct turns it into a
# MessageError naming the message type and the path (``ArmJointState.q[0]: 13.0: expected a number in [...]``).


class Spec(Kind):
    """Type, shape and range of one field: :meth:`parse` (a kind's check), :meth:`to_json`, :meth:`schema`."""

    def to_json(self, value: Any) -> Any:
        return value

    @abstractmethod
    def schema(self) -> dict[str, Any]:
        """JSON Schema of the field's JSON value."""

    def json_schema(self) -> dict[str, Any]:
        return self.schema()


class _Checked(Spec):
    """A field checked by a stackbase kind (:attr:`kind`, made once per spec)."""

    @cached_property
    def kind(self) -> Kind:
        raise NotImplementedError

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Any:
        return self.kind.parse(name, value)

    def expected(self) -> str:
        return self.kind.expected()


@dataclass(frozen=True)
class Int(_Checked):
    """An integer in [lo, hi]."""

    lo: int = 0
    hi: int = INT64_MAX

    @cached_property
    def kind(self) -> Kind:
        return Integer(self.lo, self.hi)

    def schema(self) -> dict[str, Any]:
        return {"type": "integer", "minimum": self.lo, "maximum": self.hi}


@dataclass(frozen=True)
class Float(_Checked):
    """A finite number in [lo, hi]; integers are accepted and converted."""

    lo: float
    hi: float

    @cached_property
    def kind(self) -> Kind:
        return Number(self.lo, self.hi)

    def schema(self) -> dict[str, Any]:
        return {"type": "number", "minimum": self.lo, "maximum": self.hi}


@dataclass(frozen=True)
class Str(_Checked):
    """A string: one of ``choices`` if given, else a full match of ``pattern``."""

    pattern: str = r"[^\x00-\x1f]{0,200}"
    choices: tuple[str, ...] = ()

    @cached_property
    def kind(self) -> Kind:
        return Choice(self.choices) if self.choices else Text(self.pattern)

    def schema(self) -> dict[str, Any]:
        if self.choices:
            return {"type": "string", "enum": list(self.choices)}
        return {"type": "string", "pattern": f"^(?:{self.pattern})$"}


@dataclass(frozen=True)
class Opt(_Checked):
    """``item`` or ``None`` (JSON ``null``)."""

    item: Spec

    @cached_property
    def kind(self) -> Kind:
        return OrNone(self.item)

    def to_json(self, value: Any) -> Any:
        return None if value is None else self.item.to_json(value)

    def schema(self) -> dict[str, Any]:
        schema = self.item.schema()
        schema["type"] = [schema["type"], "null"]
        if "enum" in schema:
            schema["enum"] = [*schema["enum"], None]
        return schema


@dataclass(frozen=True)
class Array(_Checked):
    """A sequence (list, tuple, NumPy array) of ``min_len``..``max_len`` items, stored as a tuple."""

    item: Spec
    min_len: int
    max_len: int

    @cached_property
    def kind(self) -> Kind:
        return Items(self.item, self.min_len, self.max_len)

    def to_json(self, value: tuple[Any, ...]) -> list[Any]:
        return [self.item.to_json(item) for item in value]

    def schema(self) -> dict[str, Any]:
        return {
            "type": "array",
            "items": self.item.schema(),
            "minItems": self.min_len,
            "maxItems": self.max_len,
        }


@dataclass(frozen=True)
class Nested(Spec):
    """A nested :class:`Struct`, given as an instance or as its JSON object."""

    cls: type[Struct]

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Struct:
        if isinstance(value, self.cls):
            return value
        path = name if isinstance(name, tuple) else (name,)
        try:
            return self.cls._from_json(value)
        except MessageError as error:
            raise SettingError((*path, error.field) if error.field else path, error.reason) from None

    def expected(self) -> str:
        return f"a {self.cls.__name__} object"

    def to_json(self, value: Struct) -> dict[str, Any]:
        return value.to_json()

    def schema(self) -> dict[str, Any]:
        return self.cls.json_schema()


def spec(field_spec: Spec, description: str, default: Any = dataclasses.MISSING) -> Any:
    """Declare a message field: its spec and a description with units (shown in the schema).

    A ``default`` only lets Python code omit the field; the wire format always carries it.
    """
    return dataclasses.field(default=default, metadata={"spec": field_spec, "description": description})


def _describe(value: object) -> str:
    return "null" if value is None else type(value).__name__


# ---------------------------------------------------------------------------------------------
# The generic mechanism.


@dataclass(frozen=True, kw_only=True)
class Struct:
    """A frozen dataclass whose fields are all declared with :func:`spec`; validated on construction.

    Subclasses add cross-field invariants in :meth:`_check`.
    """

    def __post_init__(self) -> None:
        try:
            for name, field_spec, _ in _fields(type(self)):
                object.__setattr__(self, name, field_spec.parse(name, getattr(self, name)))
            self._check()
        except SettingError as error:
            raise MessageError(error.field, error.detail, type(self).__name__) from None
        except MessageError as error:
            raise MessageError(error.field, error.reason, type(self).__name__) from None

    def _check(self) -> None:
        """Raise MessageError if the fields, each valid, are inconsistent together."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object of this value."""
        return {name: field_spec.to_json(getattr(self, name)) for name, field_spec, _ in _fields(type(self))}

    @classmethod
    def _from_json(cls, obj: object) -> Struct:
        owner = cls.__name__
        if not isinstance(obj, dict):
            raise MessageError("", f"expected an object, got {_describe(obj)}", owner)
        names = [name for name, _, _ in _fields(cls)]
        for name in names:
            if name not in obj:
                raise MessageError(name, "missing", owner)
        for name in obj:
            if name not in names:
                raise MessageError(name[:64], f"unexpected field; expected {', '.join(names)}", owner)
        return cls(**obj)

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """JSON Schema (draft 2020-12) of the JSON object of this type."""
        properties = {}
        for name, field_spec, description in _fields(cls):
            properties[name] = {**field_spec.schema(), "description": description}
        return {
            "title": cls.__name__,
            "description": _summary(cls),
            "type": "object",
            "properties": properties,
            "required": list(properties),
            "additionalProperties": False,
        }


_FIELDS: dict[type[Struct], tuple[tuple[str, Spec, str], ...]] = {}


def _fields(cls: type[Struct]) -> tuple[tuple[str, Spec, str], ...]:
    """(name, spec, description) of every field of ``cls``, checked once per class."""
    fields = _FIELDS.get(cls)
    if fields is None:
        params = getattr(cls, "__dataclass_params__", None)
        if params is None or not params.frozen or "__dataclass_fields__" not in vars(cls):
            raise TypeError(f"{cls.__name__} must be decorated with @dataclass(frozen=True, kw_only=True)")
        for field in dataclasses.fields(cls):
            if "spec" not in field.metadata:
                raise TypeError(f"{cls.__name__}.{field.name} must be declared with spec(...)")
        fields = tuple((f.name, f.metadata["spec"], f.metadata["description"]) for f in dataclasses.fields(cls))
        _FIELDS[cls] = fields
    return fields


def _summary(cls: type) -> str:
    return (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
