"""Checks of configuration values, in one wording for every node setting and library parameter.

Each check returns the value, normalised (a number becomes a ``float``, a vector a tuple of floats),
or raises :class:`~stackbase.errors.ConfigError` whose text names the field, quotes the value and
says what is valid: ``watchdog_s 0.001: expected a finite number >= 0.008 [s]``. The checks are
strict where YAML and Python are loose: ``true`` is not a number, ``"false"`` is not a boolean and
``2.0`` is not an integer.

Usage, in a frozen configuration dataclass::

    def __post_init__(self) -> None:
        positive("rate_hz", self.rate_hz, unit="Hz")
        boolean("lockstep", self.lockstep)
        choice("velocity_state", self.velocity_state, ("measured", "commanded"))
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import TypeVar

from stackbase.errors import ConfigError

__all__ = ["boolean", "choice", "finite_vector", "integer", "non_negative", "number", "positive"]

T = TypeVar("T")


def number(name: str, value: object, *, lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False,
           hi_open: bool = False, unit: str = "") -> float:
    """A finite real number in the interval from ``lo`` to ``hi`` (ends included unless ``*_open``).

    ``unit`` (e.g. ``"s"``, ``"m/s"``) is quoted in the error text.
    """
    if _is_bool(value) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{name} {value!r}: expected {_interval(lo, hi, lo_open, hi_open)}{_unit(unit)}")
    x = float(value)
    below = x <= lo if lo_open else x < lo
    above = x >= hi if hi_open else x > hi
    if not math.isfinite(x) or below or above:
        raise ConfigError(f"{name} {value!r}: expected {_interval(lo, hi, lo_open, hi_open)}{_unit(unit)}")
    return x


def positive(name: str, value: object, *, unit: str = "") -> float:
    """A finite number > 0."""
    return number(name, value, lo=0.0, lo_open=True, unit=unit)


def non_negative(name: str, value: object, *, unit: str = "") -> float:
    """A finite number >= 0."""
    return number(name, value, lo=0.0, unit=unit)


def boolean(name: str, value: object) -> bool:
    """``True`` or ``False`` exactly: the strings ``"false"`` or ``"no"`` and the number 0 are refused."""
    if not _is_bool(value):
        raise ConfigError(f"{name} {value!r}: expected true or false")
    return bool(value)


def integer(name: str, value: object, *, lo: int | None = None, hi: int | None = None, unit: str = "") -> int:
    """An integer (not a bool, not a float such as 2.0) in [lo, hi]; a ``None`` bound is open."""
    if _is_bool(value) or not isinstance(value, numbers.Integral):
        raise ConfigError(f"{name} {value!r}: expected {_integer_range(lo, hi)}{_unit(unit)}")
    whole = int(value)
    if (lo is not None and whole < lo) or (hi is not None and whole > hi):
        raise ConfigError(f"{name} {value!r}: expected {_integer_range(lo, hi)}{_unit(unit)}")
    return whole


def choice(name: str, value: object, choices: Sequence[T]) -> T:
    """One of ``choices``; the error lists them all."""
    for candidate in choices:
        if type(value) is type(candidate) and value == candidate:
            return candidate
    raise ConfigError(f"{name} {value!r}: expected one of {', '.join(map(repr, choices))}")


def finite_vector(name: str, value: object, length: int | None = None, *, unit: str = "") -> tuple[float, ...]:
    """A sequence (list, tuple, NumPy array) of finite numbers, of exactly ``length`` items if given."""
    items: object = _as_list(value)
    expected = f"{length} finite numbers" if length is not None else "a sequence of finite numbers"
    if not isinstance(items, list | tuple) or (length is not None and len(items) != length):
        raise ConfigError(f"{name} {_clip(value)}: expected {expected}{_unit(unit)}")
    result = []
    for item in items:
        if isinstance(item, bool) or not isinstance(item, numbers.Real) or not math.isfinite(float(item)):
            raise ConfigError(f"{name} {_clip(value)}: expected {expected}{_unit(unit)}; {item!r} is not one")
        result.append(float(item))
    return tuple(result)


def _is_bool(value: object) -> bool:
    """A Python or NumPy boolean (NumPy's is recognised by name: this package does not import numpy)."""
    kind = type(value)
    return isinstance(value, bool) or (kind.__module__ == "numpy" and kind.__name__ in ("bool", "bool_"))


def _as_list(value: object) -> object:
    """An array (anything with ``tolist`` and ``ndim``, as a NumPy array) as a list; any other value as is."""
    tolist = getattr(value, "tolist", None)
    return tolist() if callable(tolist) and hasattr(value, "ndim") else value


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    if lo == -math.inf and hi == math.inf:
        return "a finite number"
    if hi == math.inf:
        return f"a finite number {'>' if lo_open else '>='} {lo:g}"
    if lo == -math.inf:
        return f"a finite number {'<' if hi_open else '<='} {hi:g}"
    return f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _integer_range(lo: int | None, hi: int | None) -> str:
    if lo is None and hi is None:
        return "an integer"
    if hi is None:
        return f"an integer >= {lo}"
    if lo is None:
        return f"an integer <= {hi}"
    return f"an integer in [{lo}, {hi}]"


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _clip(value: object, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}..."
