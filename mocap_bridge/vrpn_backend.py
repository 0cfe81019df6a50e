"""Motion-capture backend ``vrpn``: the trackers of a VRPN server (Vicon Tracker, Motive) by name.

Its own client, on :mod:`protocols.vrpn`: a thread connects directly over TCP to ``vrpn_host:vrpn_port`` (the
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
pose. A server that goes away (or sends garbage) is reconnected every ``RECONNECT_S``.
"""

from __future__ import annotations

import logging
import math
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass

from htmpc_stack.node import Node
from htmpc_stack.runtime.clock_mapping import ClockMapping
from mocap_bridge.axes import capture_to_world
from mocap_bridge.backend import MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.frame import BodyPose, MocapFrame
from protocols.vrpn import (
    POS_QUAT,
    NameTable,
    TrackerPose,
    VrpnDecoder,
    VrpnProtocolError,
    decode_pos_quat,
    encode_cookie,
)

RECONNECT_S = 0.5
"""Between connection attempts [s]."""
CONNECT_TIMEOUT_S = 2.0
RECEIVE_POLL_S = 0.2
"""How often the receive thread looks at the stop flag while the server is silent [s]."""
JOIN_TIMEOUT_S = 5.0
SENSOR = 0
"""Vicon Tracker and Motive serve each rigid body as sensor 0 of a tracker named after it."""


CLOCK_WINDOW = 200
"""Reports over which the server clock's offset is the least delay (2 s of one body at 100 Hz)."""


@dataclass(frozen=True)
class _Report:
    pose: TrackerPose
    stamp_ns: int
    arrival_ns: int


def planar(pose: TrackerPose) -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) of a z-up pose: the rotation about z of its quaternion (x, y, z, w)."""
    qx, qy, qz, qw = pose.quaternion
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return pose.position[0], pose.position[1], yaw


class VrpnMocapBackend(MocapBackend):
    """See the module docstring. ``connections`` counts the connections made (each reconnection adds one)."""

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._log: logging.Logger = node.log
        self._now_ns: Callable[[], int] = node.now_ns
        self._address = (config.vrpn_host, config.vrpn_port)
        self._base = config.base_body
        self._bodies = config.bodies
        self._stale_ns = round(config.stale_after_s * 1e9)
        self._up_axis = config.up_axis
        self._lock = threading.Lock()  # the reports, against the receive thread
        self._reports: dict[str, _Report] = {}
        self._fresh = False
        self._last_stamp_ns: int | None = None
        self._clock = ClockMapping(CLOCK_WINDOW, strictly_increasing=False)  # one server time per frame
        self._stop = threading.Event()
        self._sock: socket.socket | None = None
        self.connections = 0
        self.connected = threading.Event()
        """Set while connected with the cookies exchanged."""
        self._thread = threading.Thread(target=self._run, name="vrpn-backend", daemon=True)
        self._thread.start()

    def read(self) -> MocapFrame | None:
        with self._lock:
            if not self._fresh:
                return None
            self._fresh = False
            reports = dict(self._reports)
        now = self._now_ns()
        names = (self._base, *(self._bodies or sorted(n for n in reports if n != self._base)))
        fresh = {n: reports[n] for n in names if n in reports and now - reports[n].arrival_ns <= self._stale_ns}
        if not fresh:
            return None
        base = fresh.get(self._base)
        stamp_ns = base.stamp_ns if base is not None else max(r.stamp_ns for r in fresh.values())
        if self._last_stamp_ns is not None and stamp_ns <= self._last_stamp_ns:
            return None  # no newer capture (or the clock offset just shrank): wait for the next
        self._last_stamp_ns = stamp_ns
        bodies = {n: BodyPose(r.pose.position, r.pose.quaternion) for n, r in fresh.items() if n != self._base}
        lost = tuple(n for n in names if n not in fresh)
        return MocapFrame(stamp_ns, None if base is None else planar(base.pose), bodies, lost)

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
        reported_down = False
        while not self._stop.is_set():
            try:
                sock = socket.create_connection(self._address, timeout=CONNECT_TIMEOUT_S)
            except OSError as error:
                if not reported_down:
                    self._log.warning("VRPN server %s:%d unreachable (%s); retrying every %g s", *self._address,
                                      error, RECONNECT_S)
                    reported_down = True
                self._stop.wait(RECONNECT_S)
                continue
            reported_down = False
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
                self._stop.wait(RECONNECT_S)

    def _serve(self, sock: socket.socket) -> str:
        """One connection, until it ends: why it ended."""
        sock.settimeout(RECEIVE_POLL_S)
        sock.sendall(encode_cookie())
        decoder = VrpnDecoder()
        names = NameTable()
        self._clock.reset()
        while not self._stop.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as error:
                return str(error)
            if not data:
                return "closed by the server"
            arrival_ns = self._now_ns()
            try:
                messages = decoder.feed(data)
                if decoder.cookie is not None and not self.connected.is_set():
                    self.connections += 1
                    self.connected.set()
                    self._log.info("VRPN server %s:%d connected (VRPN %02d.%02d)", *self._address,
                                   decoder.cookie.major, decoder.cookie.minor)
                for message in messages:
                    if names.learn(message) or names.types.get(message.type) != POS_QUAT:
                        continue
                    name = names.senders.get(message.sender)
                    if name is None or (self._bodies and name != self._base and name not in self._bodies):
                        continue
                    pose = decode_pos_quat(message.payload)
                    if pose.sensor != SENSOR:
                        continue
                    if self._up_axis != "z":
                        pose = TrackerPose(pose.sensor, *capture_to_world(pose.position, pose.quaternion,
                                                                          self._up_axis))
                    report = _Report(pose, self._clock.stamp(message.time_ns, arrival_ns), arrival_ns)
                    with self._lock:
                        self._reports[name] = report
                        self._fresh = True
            except VrpnProtocolError as error:
                return f"not VRPN: {error}"
        return "closing"
