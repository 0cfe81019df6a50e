"""NatNet's bytes: the header, message ids, versions, and the little-endian reading and writing every packet uses.

See :mod:`protocols.natnet.packets` for the packets and the SDK facts they follow.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from enum import IntEnum

from protocols.natnet.errors import NatNetProtocolError

COMMAND_PORT = 1510
DATA_PORT = 1511
MAX_NAME = 256
"""Bytes of a fixed-length name (``sSender.szName``)."""
MAX_PAYLOAD = 0xFFFF
TRACKED = 0x01
"""Rigid body params bit 0: tracked in this frame."""
MODELS_CHANGED = 0x02
"""Frame params bit 1: the list of tracked models changed (clients should ask for the model definitions)."""
BITSTREAM_CHANGED = 0x04
"""Frame params bit 2: the bitstream version changed (SDK 4.1 ``PacketClient.cpp:2891``)."""

Version = tuple[int, int, int, int]
SUPPORTED_VERSIONS: tuple[tuple[int, int], ...] = ((3, 0), (3, 1), (4, 0), (4, 1))
"""The (major, minor) bitstream versions this codec reads and writes."""
NO_VERSION: Version = (0, 0, 0, 0)


class MessageId(IntEnum):
    CONNECT = 0
    SERVERINFO = 1
    REQUEST = 2
    RESPONSE = 3
    REQUEST_MODELDEF = 4
    MODELDEF = 5
    REQUEST_FRAMEOFDATA = 6
    FRAMEOFDATA = 7
    MESSAGESTRING = 8
    DISCONNECT = 9
    KEEPALIVE = 10
    UNRECOGNIZED_REQUEST = 100


class DatasetType(IntEnum):
    MARKER_SET = 0
    RIGID_BODY = 1
    SKELETON = 2
    FORCE_PLATE = 3
    DEVICE = 4
    CAMERA = 5
    ASSET = 6


def check_version(version: Sequence[int]) -> Version:
    """``version`` as 4 bytes, if its (major, minor) is supported; else NatNetProtocolError."""
    parts = tuple(int(v) for v in version)
    if len(parts) < 2 or len(parts) > 4 or any(not 0 <= v <= 255 for v in parts):
        raise NatNetProtocolError(f"NatNet version {version!r}: expected 2 to 4 numbers 0-255")
    full = (parts + (0, 0, 0, 0))[:4]
    if full[:2] not in SUPPORTED_VERSIONS:
        supported = ", ".join(f"{a}.{b}" for a, b in SUPPORTED_VERSIONS)
        raise NatNetProtocolError(f"NatNet version {format_version(full)} is not supported (supported: {supported})")
    return (full[0], full[1], full[2], full[3])


def parse_version(text: str, *, supported_only: bool = True) -> Version:
    """"4.1" or "3.1.0.0" as a supported version; NatNetProtocolError otherwise. With ``supported_only`` False
    any version 2 to 4 numbers 0-255 is returned (what a newer server may announce)."""
    try:
        parts = [int(p) for p in text.strip().split(".")]
    except ValueError:
        raise NatNetProtocolError(f"NatNet version {text!r}: expected numbers such as 4.1") from None
    if supported_only:
        return check_version(parts)
    if len(parts) < 2 or len(parts) > 4 or any(not 0 <= v <= 255 for v in parts):
        raise NatNetProtocolError(f"NatNet version {text!r}: expected 2 to 4 numbers 0-255")
    full = (*parts, 0, 0, 0, 0)[:4]
    return (full[0], full[1], full[2], full[3])


def is_supported(version: Sequence[int]) -> bool:
    """Whether this codec reads and writes ``version``'s (major, minor)."""
    return tuple(version[:2]) in SUPPORTED_VERSIONS


def format_version(version: Sequence[int]) -> str:
    return ".".join(str(v) for v in version)



# -- reading and writing ------------------------------------------------------------------------------------

class PayloadReader:
    """Reads a payload front to back; running out of bytes is a NatNetProtocolError naming ``what``."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data = memoryview(data)
        self.offset = 0
        self.what = what

    def _take(self, size: int, item: str) -> memoryview:
        end = self.offset + size
        if size < 0 or end > len(self.data):
            raise NatNetProtocolError(f"truncated {self.what}: {item} needs {size} bytes at offset {self.offset}, "
                                      f"the payload has {len(self.data)}")
        chunk = self.data[self.offset:end]
        self.offset = end
        return chunk

    def unpack(self, fmt: str, item: str) -> tuple:
        layout = struct.Struct("<" + fmt)
        return layout.unpack(self._take(layout.size, item))

    def count(self, item: str, size_each: int = 1) -> int:
        """An int32 count of items of at least ``size_each`` bytes: negative or beyond the payload is garbage."""
        (n,) = self.unpack("i", f"{item} count")
        if n < 0 or n * size_each > len(self.data) - self.offset:
            raise NatNetProtocolError(f"{self.what}: {item} count {n} at offset {self.offset - 4} does not fit "
                                      f"the {len(self.data)}-byte payload")
        return n

    def cstring(self, item: str) -> str:
        end = bytes(self.data[self.offset:]).find(b"\0")
        if end < 0:
            raise NatNetProtocolError(f"truncated {self.what}: {item} at offset {self.offset} has no NUL terminator")
        raw = bytes(self._take(end + 1, item))[:-1]
        return decode_text(raw, self.what, item)

    def fixed_string(self, size: int, item: str) -> str:
        raw = bytes(self._take(size, item)).split(b"\0", 1)[0]
        return decode_text(raw, self.what, item)

    def remaining(self) -> int:
        return len(self.data) - self.offset


def decode_text(raw: bytes, what: str, item: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise NatNetProtocolError(f"{what}: {item} is not UTF-8 ({error})") from None


def encode_cstring(text: str, item: str) -> bytes:
    raw = text.encode("utf-8")
    if b"\0" in raw:
        raise NatNetProtocolError(f"{item} {text!r} contains a NUL character")
    return raw + b"\0"


def encode_fixed_string(text: str, size: int, item: str) -> bytes:
    raw = text.encode("utf-8")
    if b"\0" in raw or len(raw) >= size:
        raise NatNetProtocolError(f"{item} {text!r}: at most {size - 1} UTF-8 bytes without NUL")
    return raw.ljust(size, b"\0")


def pack(fmt: str, *values: object, item: str) -> bytes:
    try:
        return struct.pack("<" + fmt, *values)
    except (struct.error, OverflowError) as error:
        raise NatNetProtocolError(f"{item}: cannot encode {values!r} ({error})") from None


def version_bytes(version: Sequence[int], item: str) -> bytes:
    if len(version) != 4:
        raise NatNetProtocolError(f"{item} {version!r}: expected 4 numbers")
    return pack("4B", *version, item=item)


# -- header -------------------------------------------------------------------------------------------------

def encode_packet(message_id: int, payload: bytes = b"") -> bytes:
    """The packet of ``payload`` under the header (message id, payload size)."""
    if len(payload) > MAX_PAYLOAD:
        raise NatNetProtocolError(f"payload of {len(payload)} bytes exceeds the header's {MAX_PAYLOAD}")
    return pack("HH", int(message_id), len(payload), item="packet header") + payload


def decode_packet(data: bytes) -> tuple[int, bytes]:
    """(message id, payload) of one datagram; the header's size must match the bytes that follow it, except
    that a size of 0 followed by exactly one NUL byte (the SDK Python samples' empty requests) is an empty
    payload."""
    if len(data) < 4:
        raise NatNetProtocolError(f"truncated packet: {len(data)} bytes, a header has 4")
    message_id, size = struct.unpack_from("<HH", data)
    if size == 0 and bytes(data[4:]) == b"\0":
        return message_id, b""
    if size != len(data) - 4:
        raise NatNetProtocolError(f"packet (message id {message_id}): the header announces a {size}-byte payload, "
                                  f"{len(data) - 4} bytes follow")
    return message_id, bytes(data[4:])

