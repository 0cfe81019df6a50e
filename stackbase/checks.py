"""Checks of configuration values, in one wording for every node setting, library parameter and message field.

A *kind* (:class:`Number`, :class:`Integer`, :class:`Boolean`, :class:`Choice`, :class:`Vector`,
:class:`Text`, :class:`Items`, :class:`OrNone`) declares what a value may be: type, unit, bounds (each end
open or closed), choices. :meth:`Kind.parse` returns the value normalised (a number becomes a ``float``, a
sequence a tuple) or raises :class:`~stackbase.errors.SettingError` whose text names the field, quotes the
value and says what is valid: ``watchdog_s 0.001: expected a finite number >= 0.008 [s]``; its ``path``
attribute names the field. A kind also describes itself (:meth:`Kind.expected`, :meth:`Kind.bounds`) and gives
its JSON Schema. The kinds are strict where YAML and Python are loose: ``true`` is not a number, ``"false"`` is
not a boolean and ``2.0`` is not an integer.

The functions (:func:`number`, :func:`positive`, :func:`integer`, ...) are the same checks for one value::

    positive("rate_hz", self.rate_hz, unit="Hz")

Settings classes declare their fields with kinds (:mod:`stackbase.settings`); the messages' schema builds
on the same kinds.
"""

from __future__ import annotations

import math
import numbers
import re
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from stackbase.errors import SettingError

__all__ = ["Boolean", "Choice", "Integer", "Items", "Kind", "Number", "OrNone", "Text", "Vector", "boolean",
           "choice", "finite_vector", "integer", "non_negative", "number", "positive"]

T = TypeVar("T")


class Kind(ABC):
    """What a value may be; subclasses are frozen dataclasses (a kind is a value, shared freely)."""

    type_name = "value"
    """The kind's name in listings: ``number``, ``integer``, ``boolean``, ``choice``, ``vector``, ``text``, ..."""
    unit = ""
    """The value's unit (``s``, ``m/s``, ``Hz``), quoted in errors and listings; empty when it has none."""

    @abstractmethod
    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Any:
        """``value`` normalised, or :class:`SettingError` at ``name`` (a field name, or its path)."""

    @abstractmethod
    def expected(self) -> str:
        """What a valid value is, as the errors say it: ``a finite number >= 0.008 [s]``."""

    def bounds(self) -> str:
        """The bounds or choices, short, for listings (``> 0``, ``[1, 99]``, ``measured | commanded``)."""
        return ""

    def json_schema(self) -> dict[str, Any]:
        """JSON Schema (draft 2020-12) of the value."""
        return {}

    def fail(self, name: str | int | tuple[str | int, ...], value: object, why: str = "") -> SettingError:
        """The error for ``value`` at ``name``: ``<name> <value>: expected <what>[; <why>]``."""
        return SettingError(name, f"{_clip(value)}: expected {self.expected()}{f'; {why}' if why else ''}")


@dataclass(frozen=True)
class Number(Kind):
    """A finite real number from ``lo`` to ``hi`` (ends included unless ``*_open``); integers become floats."""

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    type_name = "number"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> float:
        if type(value) is float:  # the common case first: messages carry thousands of numbers a second
            x = value
        elif _is_bool(value) or not isinstance(value, numbers.Real):
            raise self.fail(name, value)
        else:
            try:
                x = float(value)
            except OverflowError:
                raise self.fail(name, value) from None
        below = x <= self.lo if self.lo_open else x < self.lo
        above = x >= self.hi if self.hi_open else x > self.hi
        if not math.isfinite(x) or below or above:
            raise self.fail(name, value)
        return x

    def expected(self) -> str:
        lo, hi = self.lo, self.hi
        if lo == -math.inf and hi == math.inf:
            text = "a finite number"
        elif hi == math.inf:
            text = f"a finite number {'>' if self.lo_open else '>='} {lo:g}"
        elif lo == -math.inf:
            text = f"a finite number {'<' if self.hi_open else '<='} {hi:g}"
        else:
            text = f"a number in {self.bounds()}"
        return text + _unit(self.unit)

    def bounds(self) -> str:
        lo, hi = self.lo, self.hi
        if lo == -math.inf and hi == math.inf:
            return ""
        if hi == math.inf:
            return f"{'>' if self.lo_open else '>='} {lo:g}"
        if lo == -math.inf:
            return f"{'<' if self.hi_open else '<='} {hi:g}"
        return f"{'(' if self.lo_open else '['}{lo:g}, {hi:g}{')' if self.hi_open else ']'}"

    def json_schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "number"}
        for key, end, is_open in (("minimum", self.lo, self.lo_open), ("maximum", self.hi, self.hi_open)):
            if math.isfinite(end):
                schema[f"exclusive{key.title()}" if is_open else key] = end
        return schema


@dataclass(frozen=True)
class Integer(Kind):
    """An integer (not a bool, not a float such as 2.0) in [lo, hi]; a ``None`` bound is open."""

    lo: int | None = None
    hi: int | None = None
    unit: str = ""
    type_name = "integer"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> int:
        if _is_bool(value) or not isinstance(value, numbers.Integral):
            raise self.fail(name, value)
        whole = int(value)
        if (self.lo is not None and whole < self.lo) or (self.hi is not None and whole > self.hi):
            raise self.fail(name, value)
        return whole

    def expected(self) -> str:
        bounds = self.bounds()
        where = f" in {bounds}" if bounds.startswith("[") else f" {bounds}" if bounds else ""
        return f"an integer{where}{_unit(self.unit)}"

    def bounds(self) -> str:
        if self.lo is None and self.hi is None:
            return ""
        if self.hi is None:
            return f">= {self.lo}"
        if self.lo is None:
            return f"<= {self.hi}"
        return f"[{self.lo}, {self.hi}]"

    def json_schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "integer"}
        if self.lo is not None:
            schema["minimum"] = self.lo
        if self.hi is not None:
            schema["maximum"] = self.hi
        return schema


@dataclass(frozen=True)
class Boolean(Kind):
    """``True`` or ``False`` exactly: the strings ``"false"`` or ``"no"`` and the number 0 are refused."""

    type_name = "boolean"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> bool:
        if not _is_bool(value):
            raise self.fail(name, value)
        return bool(value)

    def expected(self) -> str:
        return "true or false"

    def json_schema(self) -> dict[str, Any]:
        return {"type": "boolean"}


@dataclass(frozen=True)
class Choice(Kind):
    """One of ``choices`` (of the same type: the bool ``True`` is not the choice ``1``); the error lists them."""

    choices: tuple[Any, ...]
    type_name = "choice"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Any:
        for candidate in self.choices:
            if type(value) is type(candidate) and value == candidate:
                return candidate
        raise self.fail(name, value)

    def expected(self) -> str:
        return f"one of {', '.join(map(repr, self.choices))}"

    def bounds(self) -> str:
        return " | ".join(map(str, self.choices))

    def json_schema(self) -> dict[str, Any]:
        return {"enum": list(self.choices)}


@dataclass(frozen=True)
class Vector(Kind):
    """A sequence (list, tuple, NumPy array) of finite numbers, of exactly ``length`` items if given."""

    length: int | None = None
    unit: str = ""
    type_name = "vector"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> tuple[float, ...]:
        items = _as_list(value)
        if not isinstance(items, list | tuple) or (self.length is not None and len(items) != self.length):
            raise self.fail(name, value)
        for item in items:
            if _is_bool(item) or not isinstance(item, numbers.Real) or not math.isfinite(float(item)):
                raise self.fail(name, value, f"{item!r} is not one")
        return tuple(float(item) for item in items)

    def expected(self) -> str:
        what = f"{self.length} finite numbers" if self.length is not None else "a sequence of finite numbers"
        return what + _unit(self.unit)

    def bounds(self) -> str:
        return f"{self.length} items" if self.length is not None else ""

    def json_schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "array", "items": {"type": "number"}}
        if self.length is not None:
            schema.update(minItems=self.length, maxItems=self.length)
        return schema


@dataclass(frozen=True)
class Text(Kind):
    """A string; with ``pattern``, one that matches it whole (``what`` says it in words in the errors)."""

    pattern: str = ""
    what: str = ""
    type_name = "text"

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> str:
        if not isinstance(value, str) or (self.pattern and re.fullmatch(self.pattern, value) is None):
            raise self.fail(name, value)
        return value

    def expected(self) -> str:
        if not self.pattern:
            return "a string"
        return f"a string {self.what}" if self.what else f"a string matching {self.pattern!r}"

    def bounds(self) -> str:
        return self.what or (f"matches {self.pattern}" if self.pattern else "")

    def json_schema(self) -> dict[str, Any]:
        return {"type": "string", "pattern": f"^(?:{self.pattern})$"} if self.pattern else {"type": "string"}


@dataclass(frozen=True)
class Items(Kind):
    """A sequence of ``min_len`` to ``max_len`` values of kind ``item``, stored as a tuple; an item's error
    names it (``prepare[1]``)."""

    item: Kind
    min_len: int = 0
    max_len: int | None = None

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> tuple[Any, ...]:
        items = _as_list(value)
        if not isinstance(items, list | tuple):
            raise self.fail(name, value)
        if not self._fits(len(items)):
            raise self.fail(name, value, f"got {len(items)}")
        try:  # without a path per item (a tuple each) unless one fails
            return tuple([self.item.parse(name, item) for item in items])
        except SettingError:
            path = name if isinstance(name, tuple) else (name,)
            return tuple([self.item.parse((*path, i), item) for i, item in enumerate(items)])

    def _fits(self, n: int) -> bool:
        return self.min_len <= n and (self.max_len is None or n <= self.max_len)

    @property
    def type_name(self) -> str:  # type: ignore[override]
        return f"list of {self.item.type_name}"

    def expected(self) -> str:
        return f"a list of {self._length() or 'any number of'} items, each {self.item.expected()}"

    def bounds(self) -> str:
        length, each = self._length(), self.item.bounds()
        return "; ".join(part for part in (f"{length} items" if length else "", f"each {each}" if each else "") if part)

    def _length(self) -> str:
        if self.max_len is None:
            return f">= {self.min_len}" if self.min_len else ""
        return str(self.max_len) if self.min_len == self.max_len else f"{self.min_len}-{self.max_len}"

    @property
    def unit(self) -> str:  # type: ignore[override]
        return self.item.unit

    def json_schema(self) -> dict[str, Any]:
        schema: dict[str, Any] = {"type": "array", "items": self.item.json_schema(), "minItems": self.min_len}
        if self.max_len is not None:
            schema["maxItems"] = self.max_len
        return schema


@dataclass(frozen=True)
class OrNone(Kind):
    """``None`` (YAML ``null``), or a value of kind ``item``."""

    item: Kind

    @property
    def type_name(self) -> str:  # type: ignore[override]
        return f"{self.item.type_name} or null"

    @property
    def unit(self) -> str:  # type: ignore[override]
        return self.item.unit

    def parse(self, name: str | int | tuple[str | int, ...], value: object) -> Any:
        if value is None:
            return None
        try:
            return self.item.parse(name, value)
        except SettingError as exc:
            if len(exc.path) > (len(name) if isinstance(name, tuple) else 1):
                raise  # an error inside the value (an item of a list, a field of a group) names itself
            raise self.fail(name, value) from None

    def expected(self) -> str:
        return f"null or {self.item.expected()}"

    def bounds(self) -> str:
        return self.item.bounds()

    def json_schema(self) -> dict[str, Any]:
        return {"anyOf": [self.item.json_schema(), {"type": "null"}]}


# ---------------------------------------------------------------------------------------------
# The same checks as functions of one value.


def number(name: str, value: object, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
           hi_open: bool = False, unit: str = "") -> float:
    """A finite real number in the interval from ``lo`` to ``hi`` (ends included unless ``*_open``).

    ``unit`` (e.g. ``"s"``, ``"m/s"``) is quoted in the error text.
    """
    return Number(lo, hi, lo_open, hi_open, unit).parse(name, value)


def positive(name: str, value: object, *, unit: str = "") -> float:
    """A finite number > 0."""
    return Number(lo=0.0, lo_open=True, unit=unit).parse(name, value)


def non_negative(name: str, value: object, *, unit: str = "") -> float:
    """A finite number >= 0."""
    return Number(lo=0.0, unit=unit).parse(name, value)


def boolean(name: str, value: object) -> bool:
    """``True`` or ``False`` exactly: the strings ``"false"`` or ``"no"`` and the number 0 are refused."""
    return Boolean().parse(name, value)


def integer(name: str, value: object, *, lo: int | None = None, hi: int | None = None, unit: str = "") -> int:
    """An integer (not a bool, not a float such as 2.0) in [lo, hi]; a ``None`` bound is open."""
    return Integer(lo, hi, unit).parse(name, value)


def choice(name: str, value: object, choices: Sequence[T]) -> T:
    """One of ``choices``; the error lists them all."""
    return Choice(tuple(choices)).parse(name, value)  # type: ignore[no-any-return]


def finite_vector(name: str, value: object, length: int | None = None, *, unit: str = "") -> tuple[float, ...]:
    """A sequence (list, tuple, NumPy array) of finite numbers, of exactly ``length`` items if given."""
    return Vector(length, unit).parse(name, value)


def _is_bool(value: object) -> bool:
    """A Python or NumPy boolean (NumPy's is recognised by name: this package does not import numpy)."""
    kind = type(value)
    return isinstance(value, bool) or (kind.__module__ == "numpy" and kind.__name__ in ("bool", "bool_"))


def _as_list(value: object) -> object:
    """An array (anything with ``tolist`` and ``ndim``, as a NumPy array) as a list; any other value as is."""
    tolist = getattr(value, "tolist", None)
    return tolist() if callable(tolist) and hasattr(value, "ndim") else value


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _clip(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}..."
