"""``can: {interface: slcan_tcp}``: an SLCAN adapter reached over TCP, read in chunks, each frame stamped at the
adapter.

Why not python-can's own ``slcan`` with a ``socket://`` channel: it reads the socket one byte at a time (pyserial's
``socket://`` ``in_waiting`` is the socket's readiness, 0 or 1, not a count, so python-can 4.6 ``slcan._read``
does a ``select`` and a one-byte ``recv`` per byte): about 190 us of CPU a frame here, so on a loaded machine it
falls behind the bus and its replies are processed seconds after they arrive (issue 20; on the robot the kernel's
``slcand`` line discipline reads the MCU's SLCAN stream instead, and ``socketcan`` stamps each frame in the kernel).

This bus (a :class:`can.BusABC`) connects to ``socket://HOST:PORT`` (or ``HOST:PORT``), sends python-can's open
sequence with receive timestamps on (``C``, ``S<n>``, ``Z1``, ``O``), reads whatever has arrived in one ``recv``
and decodes the lines with :mod:`protocols.slcan.codec`. Each frame's ``timestamp`` (wall clock, seconds) is the
time the adapter received it: its 16-bit millisecond stamp (``Z1``, 0..59999, rolling over every minute) mapped
onto the local clock by :class:`AdapterClock`; a frame without a stamp (an adapter that refused ``Z1``) is stamped
when its chunk was read. So a frame read late carries its arrival, and the reader's lag is visible to the driver.
Acknowledgements (``z``/``Z``), ``\\r`` and ``\\a`` (error) replies are not frames and are dropped; other lines
are counted in :attr:`SlcanTcpBus.skipped_lines` (the first five logged).
"""

from __future__ import annotations

import logging
import select
import socket
import time
from collections import deque
from typing import Any, Final

import can

from protocols.can_frame import CanFrame
from protocols.slcan.codec import (
    BITRATE_CODES,
    TIMESTAMP_MODULO_MS,
    SlcanDecoder,
    SlcanLineError,
    StampedFrame,
    encode_command,
    encode_frame,
)
from protocols.slcan.errors import SlcanError

log = logging.getLogger(__name__)

INTERFACE: Final = "slcan_tcp"
"""The ``interface`` name of this bus (the ``can`` section's)."""
CHUNK_BYTES: Final = 65536
CONNECT_TIMEOUT_S: Final = 5.0
BITRATE_CODE: Final = {rate: code for code, rate in BITRATE_CODES.items()}
"""bit/s -> the ``S<n>`` digit."""


class AdapterClock:
    """Maps an adapter's millisecond stamps (modulo 60 000) onto the local clock.

    The adapter's counter has its own origin: the offset between it and the local clock is learnt from the frames,
    as the smallest delay seen (the quickest delivery): ``offset = local - stamp`` modulo one minute, lowered
    whenever a frame comes quicker. A frame's arrival is then ``local - (its delay beyond that offset)``; its age at
    the read is that excess. Exact while every delay is below 30 s.
    """

    def __init__(self) -> None:
        self._offset_ms: float | None = None

    def arrival(self, timestamp_ms: int, local_s: float) -> float:
        """The local time [s] at which the adapter stamped ``timestamp_ms``, for a frame read at ``local_s`` [s]."""
        local_ms = local_s * 1000.0
        if self._offset_ms is None:
            self._offset_ms = (local_ms - timestamp_ms) % TIMESTAMP_MODULO_MS
        excess = (local_ms - timestamp_ms - self._offset_ms + TIMESTAMP_MODULO_MS / 2) % TIMESTAMP_MODULO_MS \
            - TIMESTAMP_MODULO_MS / 2
        if excess < 0.0:  # quicker than any before: the offset was too large
            self._offset_ms = (self._offset_ms + excess) % TIMESTAMP_MODULO_MS
            excess = 0.0
        return local_s - excess / 1000.0


def parse_channel(channel: str) -> tuple[str, int]:
    """``socket://HOST:PORT`` or ``HOST:PORT`` -> (host, port); :class:`can.CanInitializationError` otherwise."""
    text = channel.removeprefix("socket://")
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise can.CanInitializationError(f"an {INTERFACE} channel is socket://HOST:PORT, got {channel!r}")
    return host, int(port)


class SlcanTcpBus(can.BusABC):
    """SLCAN over TCP, read in chunks, frames stamped at the adapter (see the module docstring)."""

    def __init__(self, channel: str, bitrate: int = 1_000_000, connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 **kwargs: Any) -> None:
        if bitrate not in BITRATE_CODE:
            raise can.CanInitializationError(f"{INTERFACE}: bitrate {bitrate} is not one of SLCAN's "
                                             f"{', '.join(str(r) for r in sorted(BITRATE_CODE))}")
        host, port = parse_channel(channel)
        try:
            self._socket = socket.create_connection((host, port), timeout=connect_timeout_s)
        except OSError as error:
            raise can.CanInitializationError(f"{INTERFACE}: cannot connect to {host}:{port}: {error}") from error
        self._socket.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._socket.settimeout(connect_timeout_s)  # for sendall; reads wait in select
        self._decoder = SlcanDecoder()
        self._clock = AdapterClock()
        self._frames: deque[can.Message] = deque()
        self.channel_info = f"SLCAN over TCP {host}:{port}"
        self.skipped_lines = 0
        """Lines that are neither a frame nor an empty reply (counted, the first logged)."""
        try:
            for code, argument in (("C", ""), ("S", BITRATE_CODE[bitrate]), ("Z", "1"), ("O", "")):
                self._socket.sendall(encode_command(code, argument))
        except OSError as error:
            self._socket.close()
            raise can.CanInitializationError(f"{INTERFACE}: the adapter at {host}:{port} failed: {error}") from error
        super().__init__(channel=channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if msg.is_fd:
            raise can.CanOperationError(f"{INTERFACE}: classic CAN only")
        try:
            frame = CanFrame(msg.arbitration_id, b"" if msg.is_remote_frame else bytes(msg.data),
                             msg.is_extended_id, msg.is_remote_frame, msg.dlc if msg.is_remote_frame else None)
            self._socket.sendall(encode_frame(frame))
        except (SlcanError, ValueError) as error:
            raise can.CanOperationError(f"{INTERFACE}: cannot send {msg}: {error}") from error
        except OSError as error:
            raise can.CanOperationError(f"{INTERFACE}: send failed: {error}") from error

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self._frames:
            return self._frames.popleft(), False
        try:
            ready, _, _ = select.select([self._socket], [], [], timeout)
            if not ready:
                return None, False
            chunk = self._socket.recv(CHUNK_BYTES)
        except (OSError, ValueError) as error:
            raise can.CanOperationError(f"{INTERFACE}: receive failed: {error}") from error
        if not chunk:
            raise can.CanOperationError(f"{INTERFACE}: the adapter closed the connection")
        read_s = time.time()
        for item in self._decoder.feed(chunk.replace(b"\a", b"")):  # an error reply has no line end of its own
            self._on_item(item, read_s)
        return (self._frames.popleft() if self._frames else None), False

    def _on_item(self, item: object, read_s: float) -> None:
        stamp_s = read_s
        if isinstance(item, StampedFrame):
            stamp_s = self._clock.arrival(item.timestamp_ms, read_s)
            item = item.frame
        if isinstance(item, CanFrame):
            self._frames.append(can.Message(
                timestamp=stamp_s, arbitration_id=item.arbitration_id, is_extended_id=item.is_extended,
                is_remote_frame=item.is_remote, dlc=item.length, data=item.data, channel=self.channel_info))
        elif isinstance(item, SlcanLineError) and item.line != b"z":  # a standard frame's ack ("Z" is a command)
            self.skipped_lines += 1
            if self.skipped_lines <= 5:
                log.warning("%s: skipped a line from the adapter: %s", INTERFACE, item.reason)

    def fileno(self) -> int:
        return self._socket.fileno()

    def shutdown(self) -> None:
        super().shutdown()
        try:
            self._socket.sendall(encode_command("C"))
        except OSError:
            pass
        self._socket.close()
