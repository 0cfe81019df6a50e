"""Motion-capture backend ``vrpn``: the trackers of a VRPN server (Vicon Tracker, Motive) by name.

Its own client, on :mod:`protocols.vrpn`: a thread connects directly over TCP to ``vrpn.host:vrpn.port`` (the
``tcp://`` way; VRPN servers accept on their listen port, so no UDP call-back is needed), exchanges cookies,
learns the server's sender and type names from its descriptions and keeps the newest ``vrpn_Tracker Pos_Quat``
report (sensor 0) of each tracker it wants: ``base_body`` and ``bodies`` (empty: every tracker the server
reports). Each pose is converted once from the server's ``up_axis`` (``z`` by default, Vicon's convention; ``y``
for Motive's VRPN output in its default setting) to the z-up world (:func:`mocap_bridge.axes.capture_to_world`).
Each report is stamped on the stack clock: its server time plus the least-delay offset
(:class:`htmpc_stack.runtime.clock_mapping.ClockMapping`), reset on every connection.

:meth:`VrpnMocapBackend.read` returns a frame when a report arrived since the last read: the base's planar pose
(x, y and the yaw of its z-up quaternion) and the other bodies; a tracker not reported for ``stale_after_s`` (or
never) is lost (VRPN servers just stop reporting a body they lose): with the base lost the frame has no base
pose. A server that goes away (or sends garbage) is reconnected every ``RECONNECT_S`` (the device link,
:class:`drivers.device_link.DeviceLink`; the first failure after a loss is logged as a warning, the rest at debug).

The decisions are :class:`~mocap_bridge.vrpn_session.VrpnSession` (bytes and their arrival in, frames out); this
module is the shell around it: the connection, the receive thread and a lock.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Callable

from drivers.device_link import DeviceLink
from htmpc_stack.node import Node
from htmpc_stack.runtime.clock import SystemClock
from mocap_bridge.backend_settings import VrpnSettings
from mocap_bridge.capture_backend import CaptureBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import MocapFrame
from mocap_bridge.vrpn_session import VrpnSession, planar
from protocols.vrpn import VrpnProtocolError

__all__ = ["VrpnMocapBackend", "planar"]

RECONNECT_S = 0.5
"""Between connection attempts [s]."""
CONNECT_TIMEOUT_S = 2.0
RECEIVE_POLL_S = 0.2
"""How often the receive thread looks at the stop flag while the server is silent [s]."""
JOIN_TIMEOUT_S = 5.0


class VrpnMocapBackend(CaptureBackend):
    """See the module docstring. ``connections`` counts the connections made (each reconnection adds one)."""

    Settings = VrpnSettings

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._log: logging.Logger = node.log
        self._now_ns: Callable[[], int] = node.now_ns
        settings = VrpnSettings.of(config)
        self._address = (settings.host, settings.port)
        self._lock = threading.Lock()  # the session, against the receive thread
        self._session = VrpnSession(settings)
        self._stop = threading.Event()
        self._clock = SystemClock()
        self._link = DeviceLink(f"VRPN server {settings.host}:{settings.port}",
                                lambda: socket.create_connection(self._address, timeout=CONNECT_TIMEOUT_S),
                                period_s=RECONNECT_S, log=self._log, clock=self._clock, wait=self._stop.wait,
                                failed="unreachable", first_level=logging.WARNING)
        self._sock: socket.socket | None = None
        self.connected = threading.Event()
        """Set while connected with the cookies exchanged."""
        self._thread = threading.Thread(target=self._run, name="vrpn-backend", daemon=True)
        self._thread.start()

    @property
    def connections(self) -> int:
        return self._session.connections

    def read(self) -> MocapFrame | None:
        with self._lock:
            return self._session.take_frame(self._now_ns())

    def close(self) -> None:
        self._stop.set()
        sock = self._sock
        if sock is not None:
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self._thread.join(JOIN_TIMEOUT_S)

    # The receive thread.
    def _run(self) -> None:
        while not self._stop.is_set():
            sock = self._link.reconnect(self._clock.monotonic_s())
            if sock is None:
                self._stop.wait(self._link.wait_s(self._clock.monotonic_s()))
                continue
            self._sock = sock
            try:
                why = self._serve(sock)
            except Exception as error:  # whatever fails, the thread reconnects
                self._log.exception("VRPN connection failed")
                why = str(error)
            finally:
                self.connected.clear()
                self._sock = None
                sock.close()
            if not self._stop.is_set():
                self._log.warning("VRPN server %s:%d: connection lost (%s); reconnecting", *self._address, why)
                self._link.lost(self._clock.monotonic_s())

    def _serve(self, sock: socket.socket) -> str:
        """One connection, until it ends: why it ended."""
        sock.settimeout(RECEIVE_POLL_S)
        with self._lock:
            cookie = self._session.start()
        sock.sendall(cookie)
        while not self._stop.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as error:
                return str(error)
            if not data:
                return "closed by the server"
            try:
                with self._lock:
                    self._session.feed(data, self._now_ns())
            except VrpnProtocolError as error:
                return f"not VRPN: {error}"
            finally:
                self._on_cookie()
        return "closing"

    def _on_cookie(self) -> None:
        """The server's cookie arrived on this connection: connected (once per connection)."""
        cookie = self._session.cookie
        if cookie is not None and not self.connected.is_set():
            self.connected.set()
            self._log.info("VRPN server %s:%d connected (VRPN %02d.%02d)", *self._address, cookie.major,
                           cookie.minor)
