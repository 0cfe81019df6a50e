"""The socketcand ASCII protocol (raw mode), as python-can's ``socketcand`` interface speaks it.

Every message is one element ``< ... >``. Facts from python-can 4.6
``can/interfaces/socketcand/socketcand.py``:

- on connect the server greets ``< hi >``; the client sends ``< open CHANNEL >`` and then ``< rawmode >``
  and expects exactly ``< ok >`` after each (one ``recv`` each: nothing may follow an ``< ok >`` at once);
- the client transmits ``< send ID DLC B0 B1 ... >``: ID ``%08X`` (extended) or ``%03X`` (standard), DLC
  one hex digit, each data byte in lower-case hex without padding (``{x:x}``), space separated (no data:
  ``< send ID 0  >``);
- the server delivers ``< frame ID SECS.USECS DATAHEX >`` (extended when the ID is not 3 digits) and
  ``< error ID SECS.USECS >``, which python-can turns into an error frame of arbitration id ``ID``.

Error classes (Linux ``include/uapi/linux/can/error.h``): :data:`CAN_ERR_BUSOFF` 0x40,
:data:`CAN_ERR_RESTARTED` 0x100.
"""

from __future__ import annotations

import math
import string
from dataclasses import dataclass
from typing import Final

from protocols.can_frame import CanFrame, CanFrameError
from protocols.socketcand.errors import SocketcandError

HI: Final = b"< hi >"
OK: Final = b"< ok >"
MAX_ELEMENT: Final = 200
"""Longest element accepted (python-can discards an incomplete one beyond 200 characters)."""
CAN_ERR_BUSOFF: Final = 0x40
CAN_ERR_RESTARTED: Final = 0x100

_HEX: Final = frozenset(string.hexdigits)


@dataclass(frozen=True)
class SocketcandCommand:
    """An element that is not a frame: its verb and arguments (``< open can0 >`` -> "open", ("can0",))."""

    verb: str
    args: tuple[str, ...] = ()


@dataclass(frozen=True)
class SocketcandElementError:
    """An element (or stray bytes) that could not be decoded; the stream goes on."""

    text: bytes
    reason: str


SocketcandItem = CanFrame | SocketcandCommand | SocketcandElementError


def _stamp(timestamp: float) -> str:
    if not math.isfinite(timestamp) or timestamp < 0:
        raise SocketcandError(f"a timestamp is finite and non-negative, got {timestamp!r}")
    secs = int(timestamp)
    usecs = min(int(round((timestamp - secs) * 1e6)), 999_999)
    return f"{secs}.{usecs:06d}"


def _id(frame_id: int, extended: bool) -> str:
    return f"{frame_id:08X}" if extended else f"{frame_id:03X}"


def encode_frame(frame: CanFrame, timestamp: float) -> bytes:
    """``< frame ID SECS.USECS DATAHEX >`` (a remote frame cannot be expressed: SocketcandError)."""
    if frame.is_remote:
        raise SocketcandError("socketcand raw mode carries no remote frames")
    return f"< frame {_id(frame.arbitration_id, frame.is_extended)} {_stamp(timestamp)} {frame.data.hex().upper()} >" \
        .encode("ascii")


def encode_error(error_class: int, timestamp: float) -> bytes:
    """``< error ID SECS.USECS >``: an error frame whose id is the Linux error class."""
    if not 0 <= error_class <= 0x1FFF_FFFF:
        raise SocketcandError(f"an error class is a 29-bit value, got {error_class!r}")
    return f"< error {error_class:08X} {_stamp(timestamp)} >".encode("ascii")


def encode_send(frame: CanFrame) -> bytes:
    """The client's ``< send ID DLC bytes >`` (byte-exact with python-can)."""
    if frame.is_remote:
        raise SocketcandError("socketcand raw mode carries no remote frames")
    data = " ".join(f"{x:x}" for x in frame.data)
    return f"< send {_id(frame.arbitration_id, frame.is_extended)} {len(frame.data):X} {data} >".encode("ascii")


def encode_command(verb: str, *args: str) -> bytes:
    """``< verb args... >`` (``< open can0 >``, ``< rawmode >``, ``< ok >``)."""
    tokens = (verb, *args)
    if not all(t and t.isascii() and t.isprintable() and " " not in t and "<" not in t and ">" not in t
               for t in tokens):
        raise SocketcandError(f"socketcand tokens are printable ASCII words, got {tokens!r}")
    return ("< " + " ".join(tokens) + " >").encode("ascii")


def _hex(token: str, what: str) -> int:
    if not token or not set(token) <= _HEX:
        raise SocketcandError(f"{what} is not hexadecimal: {token!r}")
    return int(token, 16)


def parse_element(element: bytes) -> CanFrame | SocketcandCommand:
    """One ``< ... >`` element: a ``send`` becomes its CanFrame, anything else a SocketcandCommand."""
    try:
        text = bytes(element).decode("ascii")
    except UnicodeDecodeError as exc:
        raise SocketcandError(f"socketcand is ASCII: {bytes(element)!r}") from exc
    if not (text.startswith("<") and text.endswith(">")):
        raise SocketcandError(f"an element is '< ... >': {text!r}")
    tokens = text[1:-1].split()
    if not tokens:
        raise SocketcandError("an empty element")
    verb, args = tokens[0], tokens[1:]
    if verb != "send":
        return SocketcandCommand(verb, tuple(args))
    if len(args) < 2:
        raise SocketcandError(f"send needs an id and a length: {text!r}")
    id_token, dlc_token, data_tokens = args[0], args[1], args[2:]
    if len(id_token) not in (3, 8):
        raise SocketcandError(f"an id is 3 (standard) or 8 (extended) hex digits, got {id_token!r}")
    frame_id = _hex(id_token, "the id")
    dlc = _hex(dlc_token, "the length")
    if dlc > 8 or len(data_tokens) != dlc:
        raise SocketcandError(f"length {dlc} needs {dlc} data bytes (at most 8), got {len(data_tokens)}: {text!r}")
    if any(len(t) > 2 for t in data_tokens):
        raise SocketcandError(f"a data byte is 1 or 2 hex digits: {text!r}")
    data = bytes(_hex(t, "a data byte") for t in data_tokens)
    try:
        return CanFrame(frame_id, data, is_extended=len(id_token) == 8)
    except CanFrameError as exc:
        raise SocketcandError(str(exc)) from exc


class SocketcandDecoder:
    """Streaming decoder: bytes in, one item per ``< ... >`` element; never raises on its input.

    Bytes outside an element (other than whitespace) become one :class:`SocketcandElementError` when the
    next element starts; an element that is never closed (a ``<`` comes first) or longer than
    :data:`MAX_ELEMENT` is reported and dropped.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[SocketcandItem]:
        self._buffer.extend(data)
        items: list[SocketcandItem] = []
        while True:
            start = self._buffer.find(b"<")
            if start < 0:  # stray bytes: reported when the next element starts, or when too many
                if not bytes(self._buffer).strip():
                    self._buffer.clear()
                elif len(self._buffer) > MAX_ELEMENT:
                    items.append(SocketcandElementError(bytes(self._buffer).strip(), "bytes outside an element"))
                    self._buffer.clear()
                break
            if bytes(self._buffer[:start]).strip():
                items.append(SocketcandElementError(bytes(self._buffer[:start]).strip(), "bytes outside an element"))
            del self._buffer[:start]
            end = self._buffer.find(b">")
            nested = self._buffer.find(b"<", 1)
            if 0 < nested and (end < 0 or nested < end):  # an element never closed: drop it, resync at '<'
                items.append(SocketcandElementError(bytes(self._buffer[:nested]), "an element without '>'"))
                del self._buffer[:nested]
                continue
            if end < 0:
                if len(self._buffer) > MAX_ELEMENT:
                    items.append(SocketcandElementError(bytes(self._buffer), "element too long"))
                    self._buffer.clear()
                break
            element = bytes(self._buffer[:end + 1])
            del self._buffer[:end + 1]
            try:
                items.append(parse_element(element))
            except SocketcandError as exc:
                items.append(SocketcandElementError(element, str(exc)))
        return items
