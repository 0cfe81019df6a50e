"""The SLCAN (Lawicel CANUSB) ASCII protocol, as python-can's ``slcan`` interface speaks it.

Every message is one ASCII line ended by a carriage return ``\\r``. Facts from python-can 4.6
``can/interfaces/slcan.py`` (what the host sends and what it waits for):

- frames, upper-case hex, no timestamp: extended ``T%08X%d<data hex>``, standard ``t%03X%d<data hex>``,
  remote ``R%08X%d`` / ``r%03X%d`` (CAN FD ``D d B b`` exist; this codec refuses them: classic CAN only);
- on open: ``C`` (close), then ``S0``..``S9`` (10k, 20k, 50k, 100k, 125k, 250k, 500k, 750k, 1M, 83.3k
  bit/s; 1 Mbit/s is ``S8``) or ``s<BTR0BTR1>`` (4 hex digits), then the data-bitrate code (``Y2``/``Y5``,
  or an *empty line* for classic CAN), then ``O`` (open) or ``L`` (listen only); on shutdown ``C``;
  ``V`` (version, reply ``V<hw 2 digits><sw 2 digits>``) and ``N`` (serial number, reply ``N<serial>``);
- the host reads the device's output up to a ``\\r`` (OK) or a ``\\a`` (BEL, error) byte; a reply that is
  not a frame, ``V`` or ``N`` is ignored by it.

Lawicel facts (the CANUSB manual): ``F`` returns the status flags ``F%02X``; a transmitted frame is
acknowledged ``Z\\r`` (extended) or ``z\\r`` (standard); ``Z0``/``Z1`` switch the receive timestamps off/on.
With timestamps on, the adapter appends four upper-case hex digits to each frame it delivers: a 16-bit counter of
milliseconds that rolls over at 60 000 (0x0000..0xEA5F; the EasySYNC USB2-F-7x01 guide, a Lawicel-compatible
adapter, section 4.1.5 "Enable Time Stamp (Z)"). A frame line of the host never carries one.

The :class:`SlcanDecoder` is streaming: bytes in, items out, one per line; a malformed line becomes a
:class:`SlcanLineError` item (never an exception) and decoding resumes at the next ``\\r``.
"""

from __future__ import annotations

import string
from dataclasses import dataclass
from typing import Final

from protocols.can_frame import CanFrame, CanFrameError
from protocols.slcan.errors import SlcanError

CR: Final = b"\r"
"""Line terminator, and the device's OK reply."""
BEL: Final = b"\a"
"""The device's error reply."""
MAX_LINE: Final = 64
"""Longest line accepted (a classic extended frame is 26 characters); longer is garbage."""

BITRATE_CODES: Final = {"0": 10_000, "1": 20_000, "2": 50_000, "3": 100_000, "4": 125_000, "5": 250_000,
                        "6": 500_000, "7": 750_000, "8": 1_000_000, "9": 83_300}
"""``S<n>`` -> bit/s (python-can's table)."""

COMMAND_CODES: Final = frozenset("OLCSsVvNFZYXMmWUQAP")
"""Lawicel command letters this codec parses (the adapter decides which it supports)."""

_HEX: Final = frozenset(string.hexdigits)


@dataclass(frozen=True)
class SlcanCommand:
    """A command line: its letter and the rest of the line (``code`` "" = an empty line)."""

    code: str
    argument: str = ""


@dataclass(frozen=True)
class SlcanLineError:
    """A line that could not be decoded (the stream goes on at the next line)."""

    line: bytes
    reason: str


TIMESTAMP_MODULO_MS: Final = 60_000
"""An adapter's receive timestamp counts milliseconds and rolls over at this (0..59999)."""


@dataclass(frozen=True)
class StampedFrame:
    """A frame an adapter delivered with its receive timestamp (``Z1``): milliseconds, 0..59999, rolling over."""

    frame: CanFrame
    timestamp_ms: int


SlcanItem = CanFrame | StampedFrame | SlcanCommand | SlcanLineError


def encode_frame(frame: CanFrame, timestamp_ms: int | None = None) -> bytes:
    """The line of a frame, with its ``\\r`` (byte-exact with what python-can sends); with ``timestamp_ms`` (an
    adapter's delivery, timestamps on) the four hex digits of the timestamp follow the data."""
    if frame.is_extended:
        head = f"{'R' if frame.is_remote else 'T'}{frame.arbitration_id:08X}{frame.length:d}"
    else:
        head = f"{'r' if frame.is_remote else 't'}{frame.arbitration_id:03X}{frame.length:d}"
    stamp = ""
    if timestamp_ms is not None:
        if isinstance(timestamp_ms, bool) or not isinstance(timestamp_ms, int) \
                or not 0 <= timestamp_ms < TIMESTAMP_MODULO_MS:
            raise SlcanError(f"a timestamp is an integer in 0..{TIMESTAMP_MODULO_MS - 1} ms, got {timestamp_ms!r}")
        stamp = f"{timestamp_ms:04X}"
    return (head + frame.data.hex().upper() + stamp).encode("ascii") + CR


def encode_command(code: str, argument: str = "") -> bytes:
    """The line of a command (a host's ``O``, ``S8``, ... or a device's ``V0101``, ``F00`` reply)."""
    if code and code not in COMMAND_CODES:
        raise SlcanError(f"unknown SLCAN command {code!r}")
    line = code + argument
    if any(c in "\r\a" for c in line) or not line.isascii():
        raise SlcanError(f"an SLCAN command is one line of ASCII, got {line!r}")
    return line.encode("ascii") + CR


def _hex(text: str, what: str) -> int:
    if not text or not set(text) <= _HEX:
        raise SlcanError(f"{what} is not hexadecimal: {text!r}")
    return int(text, 16)


def _parse_frame(text: str) -> CanFrame | StampedFrame:
    kind = text[0]
    extended = kind in "TR"
    remote = kind in "Rr"
    width = 8 if extended else 3
    if len(text) < 1 + width + 1:
        raise SlcanError(f"a {kind} frame needs {width} id digits and a length: {text!r}")
    arbitration_id = _hex(text[1:1 + width], "the id")
    dlc_text = text[1 + width]
    if dlc_text not in "012345678":
        raise SlcanError(f"the length must be a digit 0..8, got {dlc_text!r}")
    dlc = int(dlc_text)
    rest = text[2 + width:]
    size = 0 if remote else 2 * dlc
    if len(rest) not in (size, size + 4):
        what = "a remote frame carries no data" if remote else f"length {dlc} needs {size} hex digits"
        raise SlcanError(f"{what} (and at most a 4-digit timestamp), got {len(rest)}: {text!r}")
    if rest and not set(rest) <= _HEX:
        raise SlcanError(f"the data is not hexadecimal: {rest!r}")
    frame = _frame(arbitration_id, b"" if remote else bytes.fromhex(rest[:size]), extended, remote,
                   dlc if remote else None)
    if len(rest) == size:
        return frame
    timestamp_ms = int(rest[size:], 16)
    if timestamp_ms >= TIMESTAMP_MODULO_MS:
        raise SlcanError(f"a timestamp is at most {TIMESTAMP_MODULO_MS - 1} ms (0xEA5F), got 0x{rest[size:]}: {text!r}")
    return StampedFrame(frame, timestamp_ms)


def _frame(arbitration_id: int, data: bytes, extended: bool, remote: bool, dlc: int | None) -> CanFrame:
    try:
        return CanFrame(arbitration_id, data, extended, remote, dlc)
    except CanFrameError as exc:
        raise SlcanError(str(exc)) from exc


def parse_line(line: bytes) -> CanFrame | StampedFrame | SlcanCommand:
    """One line without its ``\\r`` as a frame (stamped if it carries a timestamp) or a command; SlcanError when it
    is neither."""
    try:
        text = bytes(line).decode("ascii")
    except UnicodeDecodeError as exc:
        raise SlcanError(f"an SLCAN line is ASCII: {bytes(line)!r}") from exc
    if len(text) > MAX_LINE:
        raise SlcanError(f"an SLCAN line is at most {MAX_LINE} characters, got {len(text)}")
    if not text:
        return SlcanCommand("")
    if not text.isprintable():
        raise SlcanError(f"an SLCAN line is printable ASCII: {text!r}")
    code = text[0]
    if code in "TtRr":
        return _parse_frame(text)
    if code in "DdBbx":
        raise SlcanError(f"CAN FD and CANDapter frames ({code!r}) are not supported: {text!r}")
    if code not in COMMAND_CODES:
        raise SlcanError(f"unknown SLCAN command {code!r}: {text!r}")
    argument = text[1:]
    if code == "S" and argument not in BITRATE_CODES:
        raise SlcanError(f"S takes one bit-rate digit 0..9, got {argument!r}")
    if code == "s" and (len(argument) != 4 or not set(argument) <= _HEX):
        raise SlcanError(f"s takes 4 hex digits (BTR0 BTR1), got {argument!r}")
    return SlcanCommand(code, argument)


class SlcanDecoder:
    """Streaming decoder: :meth:`feed` bytes as they arrive, get the complete lines' items.

    A line ends at ``\\r``; a ``\\n`` (from a terminal) is ignored. Garbage yields one
    :class:`SlcanLineError` per line; a line longer than :data:`MAX_LINE` is reported once and skipped up
    to its ``\\r``. The decoder never raises on its input.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._overlong = False

    def feed(self, data: bytes) -> list[SlcanItem]:
        items: list[SlcanItem] = []
        *lines, rest = bytes(data).replace(b"\n", b"").split(CR)
        for line in lines:  # each complete line (the chunk's pieces between \r)
            if self._overlong:  # the end of an overlong line, already reported
                self._overlong = False
                self._buffer.clear()
                continue
            if self._buffer:
                line = bytes(self._buffer) + line
                self._buffer.clear()
            if len(line) > MAX_LINE:
                items.append(SlcanLineError(line[:MAX_LINE + 1], f"line longer than {MAX_LINE} characters"))
                continue
            items.append(self._decode(line))
        if not self._overlong:
            self._buffer += rest
            if len(self._buffer) > MAX_LINE:
                overlong = bytes(self._buffer[:MAX_LINE + 1])
                items.append(SlcanLineError(overlong, f"line longer than {MAX_LINE} characters"))
                self._buffer.clear()
                self._overlong = True
        return items

    @property
    def pending(self) -> bytes:
        """Bytes of an incomplete line."""
        return bytes(self._buffer)

    @staticmethod
    def _decode(line: bytes) -> SlcanItem:
        try:
            return parse_line(line)
        except SlcanError as exc:
            return SlcanLineError(line, str(exc))
