"""The emulator's TCP servers: RTDE (one :class:`RTDESession` per client), the Dashboard (line based) and the
secondary interface (URScript in).

Each accepted connection gets a reader thread; writes to a connection go through its lock, since the
control tick writes data packages while the reader writes replies. A client that cannot take a data
package within :data:`SEND_TIMEOUT_S` is dropped, so a stalled client never stalls the tick.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import socket
import threading
from collections.abc import Callable

from emulators.service import JOIN_TIMEOUT_S, EmulatorService
from emulators.ur.controller import URController
from emulators.ur.dashboard import GREETING, reply
from emulators.ur.rtde_session import RTDESession
from protocols.rtde.errors import RTDEProtocolError
from protocols.rtde.protocol import ControllerVersion, MessageLevel

log = logging.getLogger(__name__)

SEND_TIMEOUT_S = 1.0
_client_ids = itertools.count(1)


class Connection:
    """A socket with a send lock; ``close`` is idempotent and safe from any thread."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self._lock = threading.Lock()
        self.closed = threading.Event()
        sock.settimeout(SEND_TIMEOUT_S)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    def send(self, data: bytes) -> bool:
        if not data or self.closed.is_set():
            return not self.closed.is_set()
        with self._lock:
            try:
                self.sock.sendall(data)
                return True
            except OSError:
                self.close()
                return False

    def close(self) -> None:
        if self.closed.is_set():
            return
        self.closed.set()
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            self.sock.close()


class TCPServer(EmulatorService):
    """Accepts connections on ``host:port`` (bound at construction) and, once started, runs ``serve(connection)``
    on a thread per client (the life cycle of :class:`~emulators.service.EmulatorService`)."""

    def __init__(self, name: str, host: str, port: int, serve: Callable[[Connection], None]) -> None:
        super().__init__()
        self.name = self.thread_name = name
        self._serve = serve
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind((host, port))
        self._listener.listen(8)
        self._listener.settimeout(0.2)
        self.port: int = self._listener.getsockname()[1]
        self.connections: list[Connection] = []
        self._lock = threading.Lock()
        self._client_threads: list[threading.Thread] = []

    def _open(self) -> None:
        self._on_close(self._join_clients)
        self._spawn(self._accept, "accept")

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                sock, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            connection = Connection(sock)
            with self._lock:
                self.connections = [c for c in self.connections if not c.closed.is_set()] + [connection]
            thread = threading.Thread(target=self._run, args=(connection,), name=f"{self.name}-client", daemon=True)
            self._client_threads = [t for t in self._client_threads if t.is_alive()] + [thread]
            thread.start()

    def _run(self, connection: Connection) -> None:
        try:
            self._serve(connection)
        except Exception:  # a client must never take the server down
            log.exception("%s: client handler failed", self.name)
        finally:
            connection.close()

    def disconnect_all(self) -> None:
        with self._lock:
            connections = list(self.connections)
        for connection in connections:
            connection.close()

    def _wake(self) -> None:
        """Stop accepting and close every connection, so that every thread ends."""
        with contextlib.suppress(OSError):
            self._listener.close()
        self.disconnect_all()

    def _join_clients(self) -> None:
        for thread in self._client_threads:
            thread.join(timeout=JOIN_TIMEOUT_S)


def _recv(connection: Connection) -> bytes | None:
    """Next chunk from the client; b"" on a read timeout, None once the connection is gone."""
    try:
        chunk = connection.sock.recv(4096)
    except TimeoutError:
        return b""
    except OSError:
        return None
    return chunk or None


class RTDEServer:
    """RTDE on TCP: sessions by connection, data packages pushed by :meth:`send_due` on each control tick."""

    def __init__(self, controller: URController, host: str, port: int, *, rate_hz: float,
                 version: ControllerVersion, max_protocol: int = 2) -> None:
        self._controller = controller
        self._rate_hz = rate_hz
        self._version = version
        self._max_protocol = max_protocol
        self._sessions: dict[Connection, RTDESession] = {}
        self._lock = threading.Lock()
        self.server = TCPServer("rtde", host, port, self._serve)

    @property
    def port(self) -> int:
        return self.server.port

    def sessions(self) -> list[RTDESession]:
        with self._lock:
            return list(self._sessions.values())

    def _serve(self, connection: Connection) -> None:
        session = RTDESession(self._controller, next(_client_ids), rate_hz=self._rate_hz, version=self._version,
                              max_protocol=self._max_protocol)
        with self._lock:
            self._sessions[connection] = session
        try:
            while not connection.closed.is_set():
                chunk = _recv(connection)
                if chunk is None:
                    return
                if not chunk:
                    continue
                try:
                    out = session.receive(chunk)
                except RTDEProtocolError as error:
                    log.warning("rtde client %d: %s; closing", session.client_id, error)
                    connection.send(session.text(str(error), MessageLevel.EXCEPTION))
                    return
                connection.send(out)
        finally:
            with self._lock:
                self._sessions.pop(connection, None)
            session.close()

    def send_due(self, tick: int) -> None:
        with self._lock:
            pairs = list(self._sessions.items())
        for connection, session in pairs:
            connection.send(session.due(tick))

    def broadcast_raw(self, data: bytes) -> None:
        """Bytes as they are to every client (fault injection: packages a controller of another version sends)."""
        with self._lock:
            connections = list(self._sessions)
        for connection in connections:
            connection.send(data)

    def broadcast_text(self, message: str, level: MessageLevel) -> None:
        with self._lock:
            pairs = list(self._sessions.items())
        for connection, session in pairs:
            connection.send(session.text(message, level))


class DashboardServer:
    """The Dashboard on TCP: greeting on connect, one reply line per command line."""

    def __init__(self, controller: URController, host: str, port: int, *, series: str) -> None:
        self._controller = controller
        self._series = series
        self.server = TCPServer("dashboard", host, port, self._serve)

    @property
    def port(self) -> int:
        return self.server.port

    def _serve(self, connection: Connection) -> None:
        remote_session = self._controller.remote_control  # a connection opened in Local mode stays restricted
        connection.send((GREETING + "\n").encode())
        buffer = b""
        while not connection.closed.is_set():
            chunk = _recv(connection)
            if chunk is None:
                return
            buffer += chunk
            while b"\n" in buffer:
                raw, buffer = buffer.split(b"\n", 1)
                answer = reply(self._controller, raw.decode("utf-8", "replace").rstrip("\r"), series=self._series,
                               remote_session=remote_session)
                connection.send((answer.text + "\n").encode())
                if answer.close:
                    return
            if len(buffer) > 4096:  # no newline in 4 kB: not a Dashboard client
                return


class SecondaryServer:
    """The secondary interface (30002): URScript in. Each received script goes to ``on_script(text)``.

    A script is complete at its closing ``end`` line (a ``def``), at the first newline (a single statement),
    or when the client closes the connection. A real controller also streams its state to the client; the
    emulator sends nothing back on this port (its verdicts go out as RTDE text messages). A connection opened
    while ``writable()`` is false (an e-Series in Local mode) is read-only for its lifetime: its scripts go to
    ``on_ignored(text)`` instead (Universal_Robots_Client_Library@c5d1e26c
    include/ur_client_library/primary/primary_client.h:132-135).
    """

    def __init__(self, host: str, port: int, on_script: Callable[[str], object], *,
                 writable: Callable[[], bool] = lambda: True,
                 on_ignored: Callable[[str], object] = lambda _text: None, max_bytes: int = 64 * 1024) -> None:
        self._on_script = on_script
        self._writable = writable
        self._on_ignored = on_ignored
        self._max_bytes = max_bytes
        self.server = TCPServer("secondary", host, port, self._serve)

    @property
    def port(self) -> int:
        return self.server.port

    def _serve(self, connection: Connection) -> None:
        handle = self._on_script if self._writable() else self._on_ignored
        buffer = b""
        while not connection.closed.is_set():
            chunk = _recv(connection)
            if chunk is None:
                break
            buffer += chunk
            while True:
                script, buffer = _split_script(buffer)
                if script is None:
                    break
                handle(script)
            if len(buffer) > self._max_bytes:
                handle(buffer.decode("utf-8", "replace"))  # refused: too long for a program
                return
        if buffer.strip():
            handle(buffer.decode("utf-8", "replace"))


def _split_script(buffer: bytes) -> tuple[str | None, bytes]:
    """The first complete script in ``buffer`` and the rest, or (None, buffer) if none is complete yet."""
    text = buffer.decode("utf-8", "replace")
    stripped = text.lstrip()
    if not stripped:
        return None, buffer
    if not stripped.startswith("def ") and not stripped.startswith("sec "):
        if "\n" not in stripped:
            return None, buffer
        line, rest = stripped.split("\n", 1)
        return line, rest.encode("utf-8")
    lines = stripped.split("\n")
    for i, line in enumerate(lines[1:], start=1):
        if line.rstrip() == "end" and i + 1 < len(lines):  # the closing end line, newline included
            return "\n".join(lines[:i + 1]) + "\n", "\n".join(lines[i + 1:]).encode("utf-8")
    return None, buffer
