"""Top-level messages: the stamped, sequenced :class:`Message` base, the registry of wire type names, the
codec and the schema bytes for MCAP.

Wire format: ``{"type": "<ClassName>", "stamp_ns": ..., "seq": ..., <fields>...}``. ``stamp_ns`` is
the stack clock [ns since the Unix epoch]: wall time when the plant runs in real time, the plant's
simulated time in lockstep. ``seq`` counts the messages of one publisher from 0.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, TypeVar, cast

from htmpc_stack.keys import MAX_DECODED_BYTES
from htmpc_stack.messages.schema import Int, MessageError, Struct, _describe, spec

ENCODING = "json"
"""MCAP message encoding of every message."""
SCHEMA_ENCODING = "jsonschema"
"""MCAP schema encoding of :func:`schema_json`."""
MAX_PAYLOAD_BYTES = MAX_DECODED_BYTES
"""Payloads larger than this are rejected before parsing [bytes]; a subscription drops a payload above its key's
own, smaller cap (:func:`htmpc_stack.keys.payload_cap`) before it gets here."""

STAMP = Int()
COUNT = Int()

_REGISTRY: dict[str, type[Message]] = {}
MESSAGE_TYPES: Mapping[str, type[Message]] = MappingProxyType(_REGISTRY)
"""Every message type by its wire name (the class name)."""


@dataclass(frozen=True, kw_only=True)
class Message(Struct):
    """A top-level message: stamped, sequenced, registered under its class name."""

    stamp_ns: int = spec(STAMP, "time of the data, stack clock [ns since the Unix epoch]")
    seq: int = spec(COUNT, "sequence number of this message from its publisher, from 0")

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__name__ in _REGISTRY:
            raise TypeError(f"message type {cls.__name__} is defined twice")
        _REGISTRY[cls.__name__] = cls

    def encode(self) -> bytes:
        """Compact UTF-8 JSON bytes, ``type`` first."""
        obj = {"type": type(self).__name__, **self.to_json()}
        return json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        schema = super().json_schema()
        schema["properties"] = {
            "type": {"const": cls.__name__, "description": "message type name"},
            **schema["properties"],
        }
        schema["required"] = ["type", *schema["required"]]
        return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


M = TypeVar("M", bound=Message)


def decode(payload: bytes | bytearray | memoryview, expected_type: type[M]) -> M:
    """Parse and validate a payload as ``expected_type`` (``Message`` accepts any registered type).

    Raises MessageError for anything but a valid message of that type: bytes that are not UTF-8
    JSON, non-finite numbers (``NaN``, ``Infinity``), duplicate, missing or extra fields, another
    type name, wrong shapes and out-of-range values.
    """
    owner = expected_type.__name__
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageError("", f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}", owner)
    try:
        obj = json.loads(bytes(payload).decode("utf-8"), parse_constant=_reject_constant, object_pairs_hook=_object)
    except MessageError as error:
        raise MessageError(error.field, error.reason, owner) from None
    except UnicodeDecodeError as error:
        raise MessageError("", f"payload is not UTF-8 ({error.reason} at byte {error.start})", owner) from None
    except (ValueError, RecursionError) as error:  # JSONDecodeError, oversized integer literals, deep nesting
        raise MessageError("", f"payload is not valid JSON ({error})", owner) from None
    if not isinstance(obj, dict):
        raise MessageError("", f"expected a JSON object, got {_describe(obj)}", owner)
    if "type" not in obj:
        raise MessageError("type", "missing", owner)
    type_name = obj.pop("type")
    cls = _REGISTRY.get(type_name) if isinstance(type_name, str) else None
    if cls is None:
        raise MessageError("type", f"unknown message type {type_name!r}; known: {', '.join(_REGISTRY)}", owner)
    if not issubclass(cls, expected_type):
        raise MessageError("type", f"expected {owner}, got {type_name}", owner)
    return cast(M, cls._from_json(obj))


def _reject_constant(name: str) -> None:
    raise MessageError("", f"{name} is not a finite number")


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj: dict[str, Any] = {}
    for key, value in pairs:
        if key in obj:
            raise MessageError(key, "duplicate field")
        obj[key] = value
    return obj


def schema_json(cls: type[Message]) -> bytes:
    """The schema as UTF-8 JSON bytes: MCAP ``register_schema(cls.__name__, SCHEMA_ENCODING, ...)``."""
    return json.dumps(cls.json_schema(), separators=(",", ":")).encode()
