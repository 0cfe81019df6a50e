"""A stand-in for pyserial's ``socket://`` URL handler, for python-can's ``slcan`` interface in tests.

python-can's ``slcan`` imports ``serial`` (pyserial), which the project's environment may not have; this
module offers the few names it uses (``serial_for_url``, ``Timeout``) over a plain TCP socket, so the
tests run python-can's real SLCAN code against ``emulators.can_bus.SlcanBusServer``. With pyserial
installed, the tests use pyserial itself.
"""

from __future__ import annotations

import select
import socket
import time
from urllib.parse import urlparse


class Timeout:
    """pyserial's ``serial.Timeout``: ``None`` never expires."""

    def __init__(self, duration: float | None) -> None:
        self.duration = duration
        self.deadline = None if duration is None else time.monotonic() + duration

    def expired(self) -> bool:
        return self.deadline is not None and time.monotonic() >= self.deadline

    def time_left(self) -> float | None:
        return None if self.deadline is None else max(0.0, self.deadline - time.monotonic())


class SocketSerial:
    """The subset of ``serial.Serial`` python-can's slcan uses, on ``socket://host:port``."""

    def __init__(self, url: str, baudrate: int = 115200, rtscts: bool = False, timeout: float | None = None) -> None:
        parsed = urlparse(url)
        if parsed.scheme != "socket" or parsed.hostname is None or parsed.port is None:
            raise ValueError(f"only socket://host:port is supported, got {url!r}")
        self._sock = socket.create_connection((parsed.hostname, parsed.port), timeout=5.0)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._buffer = bytearray()
        self.timeout = timeout
        self.write_timeout: float | None = None

    def _pull(self, wait: float | None) -> None:
        readable, _, _ = select.select([self._sock], [], [], wait)
        if readable:
            chunk = self._sock.recv(4096)
            if not chunk:
                raise OSError("connection closed")
            self._buffer.extend(chunk)

    @property
    def in_waiting(self) -> int:
        self._pull(0)
        return len(self._buffer)

    def read(self, size: int = 1) -> bytes:
        if not self._buffer:
            self._pull(self.timeout)
        data = bytes(self._buffer[:size])
        del self._buffer[:size]
        return data

    def write(self, data: bytes) -> int:
        self._sock.sendall(data)
        return len(data)

    def flush(self) -> None:
        pass

    def reset_input_buffer(self) -> None:
        self._buffer.clear()

    def fileno(self) -> int:
        return self._sock.fileno()

    def close(self) -> None:
        self._sock.close()


def serial_for_url(url: str, baudrate: int = 115200, rtscts: bool = False, timeout: float | None = None,
                   **_: object) -> SocketSerial:
    return SocketSerial(url, baudrate, rtscts, timeout)
