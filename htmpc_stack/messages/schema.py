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
import math
import numbers
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from stackbase.errors import InputError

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
# Field specs: each validates and normalises a value, encodes it and describes it as JSON Schema.


class Spec(ABC):
    """Type, shape and range of one field."""

    @abstractmethod
    def parse(self, value: object, path: str) -> Any:
        """Return ``value`` normalised (e.g. a list becomes a tuple), or raise MessageError at ``path``."""

    def to_json(self, value: Any) -> Any:
        return value

    @abstractmethod
    def schema(self) -> dict[str, Any]:
        """JSON Schema of the field's JSON value."""


@dataclass(frozen=True)
class Int(Spec):
    """An integer in [lo, hi]."""

    lo: int = 0
    hi: int = INT64_MAX

    def parse(self, value: object, path: str) -> int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise MessageError(path, f"expected an integer, got {_describe(value)}")
        number = int(value)
        if not self.lo <= number <= self.hi:
            raise MessageError(path, f"{number} is outside [{self.lo}, {self.hi}]")
        return number

    def schema(self) -> dict[str, Any]:
        return {"type": "integer", "minimum": self.lo, "maximum": self.hi}


@dataclass(frozen=True)
class Float(Spec):
    """A finite number in [lo, hi]; integers are accepted and converted."""

    lo: float
    hi: float

    def parse(self, value: object, path: str) -> float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise MessageError(path, f"expected a number, got {_describe(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise MessageError(path, f"{number} is not finite")
        if not self.lo <= number <= self.hi:
            raise MessageError(path, f"{number} is outside [{self.lo}, {self.hi}]")
        return number

    def schema(self) -> dict[str, Any]:
        return {"type": "number", "minimum": self.lo, "maximum": self.hi}


@dataclass(frozen=True)
class Str(Spec):
    """A string: one of ``choices`` if given, else a full match of ``pattern``."""

    pattern: str = r"[^\x00-\x1f]{0,200}"
    choices: tuple[str, ...] = ()

    def parse(self, value: object, path: str) -> str:
        if not isinstance(value, str):
            raise MessageError(path, f"expected a string, got {_describe(value)}")
        if self.choices and value not in self.choices:
            raise MessageError(path, f"{_clip(value)} is not one of {', '.join(map(repr, self.choices))}")
        if not self.choices and re.fullmatch(self.pattern, value) is None:
            raise MessageError(path, f"{_clip(value)} does not match {self.pattern!r}")
        return value

    def schema(self) -> dict[str, Any]:
        if self.choices:
            return {"type": "string", "enum": list(self.choices)}
        return {"type": "string", "pattern": f"^(?:{self.pattern})$"}


@dataclass(frozen=True)
class Opt(Spec):
    """``item`` or ``None`` (JSON ``null``)."""

    item: Spec

    def parse(self, value: object, path: str) -> Any:
        return None if value is None else self.item.parse(value, path)

    def to_json(self, value: Any) -> Any:
        return None if value is None else self.item.to_json(value)

    def schema(self) -> dict[str, Any]:
        schema = self.item.schema()
        schema["type"] = [schema["type"], "null"]
        if "enum" in schema:
            schema["enum"] = [*schema["enum"], None]
        return schema


@dataclass(frozen=True)
class Array(Spec):
    """A sequence (list, tuple, NumPy array) of ``min_len``..``max_len`` items, stored as a tuple."""

    item: Spec
    min_len: int
    max_len: int

    def parse(self, value: object, path: str) -> tuple[Any, ...]:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, list | tuple):
            raise MessageError(path, f"expected an array, got {_describe(value)}")
        if not self.min_len <= len(value) <= self.max_len:
            expected = self.min_len if self.min_len == self.max_len else f"{self.min_len}-{self.max_len}"
            raise MessageError(path, f"expected {expected} items, got {len(value)}")
        return tuple(self.item.parse(item, f"{path}[{i}]") for i, item in enumerate(value))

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

    def parse(self, value: object, path: str) -> Struct:
        if isinstance(value, self.cls):
            return value
        try:
            return self.cls._from_json(value)
        except MessageError as error:
            raise MessageError(".".join(p for p in (path, error.field) if p), error.reason) from None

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


def _clip(text: str, limit: int = 40) -> str:
    """``repr(text)``, shortened: error messages end up in logs."""
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} characters)"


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
                object.__setattr__(self, name, field_spec.parse(getattr(self, name), name))
            self._check()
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
