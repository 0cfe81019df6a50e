"""Argparse types for numbers and lists, shared by every command line (``htmpc``, ``htmpc-stack``).

Each factory returns a function from the option's text to its value that raises
:class:`argparse.ArgumentTypeError` (argparse then exits 2 naming the option). NaN and infinities are refused,
so ``--noise nan`` is an error instead of a silent run.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any


def number(low: float | None = None, high: float | None = None, *, strict: bool = False, integer: bool = False,
           unit: str = "", kind: str | None = None, words: dict[str, Any] | None = None) -> Callable[[str], Any]:
    """A finite number (an integer if ``integer``) at least ``low`` (above it if ``strict``), at most ``high``.

    ``kind`` names what is expected in the errors (default "an integer" or "a finite number"), ``unit`` follows
    the bound ("[s]"); ``words`` maps words accepted beside the numbers to their values (``{"max": None}``).
    """
    kind = kind or ("an integer" if integer else "a finite number")
    if low is not None and high is not None:
        bound = f" {low:g}-{high:g}"
    elif low is not None:
        bound = f" {'>' if strict else '>='} {low:g}"
    else:
        bound = "" if high is None else f" <= {high:g}"
    bound += f" {unit}" if unit else ""
    alternatives = "".join(f" (or {word!r})" for word in words or {})

    def parse(text: str) -> Any:
        if words and text.strip().lower() in words:
            return words[text.strip().lower()]
        try:
            value: float | int = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {kind}{alternatives}") from None
        below = low is not None and (value < low or (strict and value == low))
        if not math.isfinite(value) or below or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"{text} is not {kind}{bound}{alternatives}")
        return value

    return parse


def numbers(low: float | None = None, *, strict: bool = False, unit: str = "") -> Callable[[str], tuple[float, ...]]:
    """Comma-separated :func:`number` values, none twice."""
    one = number(low, strict=strict, unit=unit)

    def parse(text: str) -> tuple[float, ...]:
        values = tuple(one(part.strip()) for part in text.split(","))
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"{text!r} lists a value twice")
        return values

    return parse


def names(text: str) -> tuple[str, ...]:
    """A comma-separated list of at least one non-empty name."""
    items = tuple(item.strip() for item in text.split(",") if item.strip())
    if not items:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a comma-separated list")
    return items


SECONDS = number(0.0, strict=True, unit="[s]")
"""A duration > 0 [s]."""
COUNT = number(1, integer=True, kind="a whole number")
"""A whole number >= 1."""
PORT = number(0, 65535, integer=True, kind="a port")
"""A TCP or UDP port number, 0-65535."""
