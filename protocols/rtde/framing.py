"""RTDE's framing: every package is a big-endian header (uint16 size, header included; uint8 package type) and
its payload. :class:`PacketReader` splits a TCP byte stream into packages."""

from __future__ import annotations

import struct
from collections.abc import Iterator

from protocols.rtde.errors import RTDEProtocolError

HEADER = struct.Struct(">HB")
HEADER_SIZE = HEADER.size
MAX_PACKET_SIZE = 0xFFFF
"""Largest packet the uint16 size field can describe [bytes], header included."""


class PacketReader:
    """Splits a byte stream into (type, payload) frames; a size below the header or above ``max_size`` is an error.

    ``feed(chunk)`` returns every frame completed by the chunk; a partial frame waits for the next chunk.
    After an error the stream has lost its framing: the caller closes the connection.
    """

    def __init__(self, max_size: int = MAX_PACKET_SIZE) -> None:
        if not HEADER_SIZE <= max_size <= MAX_PACKET_SIZE:
            raise RTDEProtocolError(f"max_size {max_size} outside {HEADER_SIZE}..{MAX_PACKET_SIZE}")
        self._max = max_size
        self._buffer = bytearray()

    @property
    def pending(self) -> int:
        """Bytes held back waiting for the rest of a frame."""
        return len(self._buffer)

    def feed(self, chunk: bytes) -> list[tuple[int, bytes]]:
        self._buffer.extend(chunk)
        return list(self._frames())

    def _frames(self) -> Iterator[tuple[int, bytes]]:
        while len(self._buffer) >= HEADER_SIZE:
            size, kind = HEADER.unpack_from(self._buffer)
            if size < HEADER_SIZE or size > self._max:
                raise RTDEProtocolError(f"frame size {size} outside {HEADER_SIZE}..{self._max}: stream out of sync")
            if len(self._buffer) < size:
                return
            payload = bytes(self._buffer[HEADER_SIZE:size])
            del self._buffer[:size]
            yield kind, payload
