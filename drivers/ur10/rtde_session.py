"""The RTDE session of the UR10's ``rtde`` backend: connect and set it up (a blocking request/reply on the socket,
bounded by the connect timeout), the packages skipped, the URScript sent on the secondary interface.

:func:`connect` negotiates protocol version 2 (falling back to 1), asks for the controller's version, checks the
output rate against it (:func:`max_rate_hz`), sets up both recipes and starts; a refused field (``NOT_FOUND``,
``IN_USE``) is a :class:`DriverError` naming it, a controller that does not answer an :class:`UnreachableError`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
import threading
import time
from collections import deque
from typing import TypeVar

from drivers.errors import DriverError, UnreachableError
from protocols import rtde
from protocols.rtde.protocol import Packet

CB3_MAX_RATE_HZ = 125.0
E_SERIES_MAX_RATE_HZ = 500.0
"""RTDE's highest output rate: a controller before major version 5 (CB3) 125 Hz, from 5 (e-Series, PolyScope X)
500 Hz (Universal_Robots_Client_Library@c5d1e26c include/ur_client_library/rtde/rtde_client.h:345-346, chosen by
the major version in src/rtde/rtde_client.cpp:306-323)."""


def max_rate_hz(controller: rtde.ControllerVersion) -> float:
    """The controller's highest RTDE output rate [Hz]."""
    return CB3_MAX_RATE_HZ if controller.major < 5 else E_SERIES_MAX_RATE_HZ


def check_rate(where: str, frequency_hz: float, controller: rtde.ControllerVersion) -> None:
    limit = max_rate_hz(controller)
    if frequency_hz > limit:
        raise DriverError(f"{where}: rtde_rate_hz {frequency_hz:g} Hz exceeds the controller's maximum {limit:g} Hz "
                          f"(controller {version_text(controller)}: CB3 {CB3_MAX_RATE_HZ:g} Hz, e-Series "
                          f"{E_SERIES_MAX_RATE_HZ:g} Hz)")


SKIP_LOG_PERIOD_S = 1.0
"""Skipped packages are logged as a warning at most this often [s] (the rest at debug, all counted)."""
RECV_TIMEOUT_S = 0.2
"""The receive timeout of a set-up session's socket [s]: how soon its reader notices a close."""

P = TypeVar("P")


class PackageSkips:
    """Packages read whole but not understood: an unknown package type, a text message level outside 0-3, a
    payload with bytes its layout does not account for. Each is counted and logged (a warning at most every
    :data:`SKIP_LOG_PERIOD_S`, the rest at debug) and skipped; the stream keeps its framing, so the connection
    stays. UR's own clients do the same: RTDE_Python_Client_Library@647788c rtde/rtde.py:274-275 logs an
    unknown command and goes on, rtde.py:443-451 has no branch for another level, and its struct.unpack_from
    leaves trailing bytes unread (rtde/serialize.py:85-94, 211); Universal_Robots_Client_Library@c5d1e26c
    src/rtde/rtde_parser.cpp:149-154 logs a package "not parsed completely" and skips it."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._lock = threading.Lock()
        self.count = 0
        self._last_warning_s = -math.inf

    def skip(self, where: str, kind: int, error: rtde.RTDEProtocolError, now_s: float | None = None) -> None:
        """Count and log one package skipped; ``now_s`` [s, monotonic] (None: now)."""
        now = time.monotonic() if now_s is None else now_s
        with self._lock:
            self.count += 1
            count = self.count
            warn = now - self._last_warning_s >= SKIP_LOG_PERIOD_S
            if warn:
                self._last_warning_s = now
        name = chr(kind) if 32 <= kind < 127 else "?"
        self._log.log(logging.WARNING if warn else logging.DEBUG, "%s: package type %d (%r) skipped: %s (%d skipped "
                      "so far)", where, kind, name, error, count)


class RTDEConnection:
    """One RTDE session, set up: the socket, the protocol version, both recipes and the controller's version.

    ``pending``: frames (type, payload) that arrived with the last set-up reply, read before the socket."""

    def __init__(self, sock: socket.socket, version: int, controller: rtde.ControllerVersion, outputs: rtde.Recipe,
                 inputs: rtde.Recipe, reader: rtde.PacketReader, pending: list[tuple[int, bytes]],
                 skips: PackageSkips) -> None:
        self.sock = sock
        self.version = version
        self.controller = controller
        self.outputs = outputs
        self.inputs = inputs
        self.reader = reader
        self.pending = pending
        self.skips = skips

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            self.sock.close()


def connect(host: str, port: int, *, outputs: tuple[str, ...], inputs: tuple[str, ...], frequency_hz: float,
            timeout_s: float, log: logging.Logger, skips: PackageSkips | None = None) -> RTDEConnection:
    """Connect and set up both recipes, then start; a refusal is a :class:`DriverError` that says why."""
    where = f"UR controller at {host}:{port}"
    skips = skips if skips is not None else PackageSkips(log)
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except OSError as error:
        raise UnreachableError(f"{where}: cannot connect ({error})") from None
    try:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        session = Handshake(sock, where, log, skips)
        version = session.negotiate()
        controller = session.ask(rtde.GetControllerVersion(), rtde.ControllerVersion)
        check_rate(where, frequency_hz, controller)
        out_reply = session.ask(rtde.SetupOutputs(outputs, frequency_hz if version == 2 else None),
                                rtde.SetupOutputsReply)
        in_reply = session.ask(rtde.SetupInputs(inputs), rtde.SetupInputsReply)
        try:
            out_recipe = rtde.Recipe.from_reply(outputs, out_reply)
        except rtde.RTDEProtocolError as error:
            raise DriverError(f"{where}: output recipe refused: {error} (NOT_FOUND: the controller has no such "
                              f"field; check its software version {version_text(controller)})") from None
        try:
            in_recipe = rtde.Recipe.from_reply(inputs, in_reply)
        except rtde.RTDEProtocolError as error:
            raise DriverError(f"{where}: input recipe refused: {error} (IN_USE: another RTDE client or a fieldbus "
                              "writes these registers; NOT_FOUND: no such field)") from None
        if not session.ask(rtde.Start(), rtde.StartReply).accepted:
            raise DriverError(f"{where}: refused to start the data synchronisation")
    except BaseException:
        with contextlib.suppress(OSError):
            sock.close()
        raise
    sock.settimeout(RECV_TIMEOUT_S)
    log.info("%s: RTDE protocol %d, controller %s, outputs at %.0f Hz", where, version, version_text(controller),
             frequency_hz)
    return RTDEConnection(sock, version, controller, out_recipe, in_recipe, session.reader, session.pending, skips)


_REPLY_KINDS: dict[type, rtde.PackageType] = {
    rtde.ProtocolVersionReply: rtde.PackageType.REQUEST_PROTOCOL_VERSION,
    rtde.ControllerVersion: rtde.PackageType.GET_URCONTROL_VERSION,
    rtde.SetupOutputsReply: rtde.PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS,
    rtde.SetupInputsReply: rtde.PackageType.CONTROL_PACKAGE_SETUP_INPUTS,
    rtde.StartReply: rtde.PackageType.CONTROL_PACKAGE_START,
    rtde.DataPackage: rtde.PackageType.DATA_PACKAGE,
}
"""The package type each awaited reply comes as: a malformed one of that type is a refusal, any other skipped."""


class Handshake:
    """Request/reply during set-up; text messages in between are logged, data packages kept for later, packages
    not understood skipped (:class:`PackageSkips`)."""

    def __init__(self, sock: socket.socket, where: str, log: logging.Logger, skips: PackageSkips) -> None:
        self.sock = sock
        self.where = where
        self.log = log
        self.skips = skips
        self.version = 1
        self.reader = rtde.PacketReader()
        self.pending: list[tuple[int, bytes]] = []
        self.frames: deque[tuple[int, bytes]] = deque()

    def negotiate(self) -> int:
        """Protocol version 2, else 1 (set on the session and returned); neither is a :class:`DriverError`."""
        for version in (2, 1):
            if self.ask(rtde.RequestProtocolVersion(version), rtde.ProtocolVersionReply, version=1).accepted:
                self.version = version
                return version
        raise DriverError(f"{self.where}: refuses RTDE protocol versions 2 and 1")

    def ask(self, request: Packet | None, reply_type: type[P], *, version: int | None = None) -> P:
        """Send ``request`` (None: nothing) and wait for the first packet of ``reply_type``."""
        v = self.version if version is None else version
        try:
            if request is not None:
                self.sock.sendall(rtde.encode(request, v))
            while True:
                while not self.frames:
                    chunk = self.sock.recv(65536)
                    if not chunk:
                        raise UnreachableError(f"{self.where}: closed the connection during set-up")
                    self.frames.extend(self.reader.feed(chunk))
                kind, payload = self.frames.popleft()
                if kind == rtde.PackageType.DATA_PACKAGE and reply_type is not rtde.DataPackage:
                    self.pending.append((kind, payload))  # read by the receive thread, with the recipe
                    continue
                try:
                    packet = rtde.decode_payload(kind, payload, rtde.Sender.CONTROLLER, v)
                except rtde.RTDEProtocolError as error:
                    if kind == _REPLY_KINDS.get(reply_type):
                        raise
                    self.skips.skip(self.where, kind, error)
                    continue
                if isinstance(packet, reply_type):
                    self.pending.extend(self.frames)
                    self.frames.clear()
                    return packet
                if isinstance(packet, rtde.TextMessage):
                    self.log.log(log_level(packet.level), "%s says: %s", self.where, packet.message)
                    if packet.level <= rtde.MessageLevel.ERROR:
                        raise DriverError(f"{self.where}: {packet.message}")
                else:
                    raise DriverError(f"{self.where}: expected {reply_type.__name__}, got {type(packet).__name__}")
        except TimeoutError:
            raise UnreachableError(f"{self.where}: no {reply_type.__name__} within the connect timeout") from None
        except rtde.RTDEProtocolError as error:
            raise DriverError(f"{self.where}: {error}") from None
        except OSError as error:
            raise UnreachableError(f"{self.where}: {error}") from None


def version_text(v: rtde.ControllerVersion) -> str:
    return f"{v.major}.{v.minor}.{v.bugfix}.{v.build}"


def log_level(level: rtde.MessageLevel) -> int:
    return {rtde.MessageLevel.EXCEPTION: logging.ERROR, rtde.MessageLevel.ERROR: logging.ERROR,
            rtde.MessageLevel.WARNING: logging.WARNING}.get(level, logging.INFO)


def send_script(host: str, port: int, program: str, timeout_s: float) -> None:
    """Send a URScript program on the secondary interface; the controller runs it in place of the current one."""
    with socket.create_connection((host, port), timeout=timeout_s) as sock:
        sock.sendall(program.encode("utf-8"))
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_WR)

