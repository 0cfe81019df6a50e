"""URScript's values and operators, as the URScript manual describes them: truth of a condition, list indexing,
numbers (``/`` divides as floats), lists that add, subtract and scale element-wise, copied when assigned."""

from __future__ import annotations

import math
from typing import Any

from emulators.ur.urscript.errors import ScriptValueError

Value = Any
"""A URScript value: int, float, bool, str, list of values, or a thread handle."""


def truth(value: Value) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float):
        return value != 0
    raise ScriptValueError(f"a condition must be a boolean or a number, got {type_name(value)}")


def type_name(value: Value) -> str:
    return "list" if isinstance(value, list) else type(value).__name__


def copy_value(value: Value) -> Value:
    return [copy_value(v) for v in value] if isinstance(value, list) else value


def list_position(items: list[Value], index: Value) -> int:
    if isinstance(index, bool) or not isinstance(index, int):
        raise ScriptValueError(f"a list index must be an integer, got {type_name(index)}")
    if not 0 <= index < len(items):
        raise ScriptValueError(f"index {index} out of range for a list of {len(items)}")
    return index


def number(value: Value) -> int | float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScriptValueError(f"expected a number, got {type_name(value)}")
    return value


def arith(op: str, a: Value, b: Value) -> Value:
    if isinstance(a, list) or isinstance(b, list):
        if isinstance(a, list) and isinstance(b, list):
            if len(a) != len(b):
                raise ScriptValueError(f"lists of {len(a)} and {len(b)} cannot be combined")
            return [arith(op, x, y) for x, y in zip(a, b, strict=True)]
        if op in ("+", "-", "%"):
            raise ScriptValueError(f"{op} of a list and a number")
        if isinstance(a, list):
            return [arith(op, x, b) for x in a]
        return [arith(op, a, y) for y in b]
    x, y = number(a), number(b)
    match op:
        case "+":
            return x + y
        case "-":
            return x - y
        case "*":
            return x * y
        case "/":
            if y == 0:
                raise ScriptValueError("division by zero")
            return x / y
        case "%":
            if y == 0:
                raise ScriptValueError("modulo by zero")
            return math.fmod(x, y) if isinstance(x, float) or isinstance(y, float) else x % y
    raise ScriptValueError(f"unknown operator {op}")  # pragma: no cover


def negate(value: Value) -> Value:
    if isinstance(value, list):
        return [negate(v) for v in value]
    return -number(value)


def operate(op: str, a: Value, b: Value) -> Value:
    match op:
        case "==":
            return a == b
        case "!=":
            return a != b
        case "<" | "<=" | ">" | ">=":
            x, y = number(a), number(b)
            return {"<": x < y, "<=": x <= y, ">": x > y, ">=": x >= y}[op]
    if op in ("+", "-") and isinstance(a, str) and isinstance(b, str):
        raise ScriptValueError("strings are joined with str_cat(), not +")
    return arith(op, a, b)
