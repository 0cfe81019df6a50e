"""The decisions of the motion-capture backend ``vrpn``: one VRPN connection's stream fed bytes and their arrival, no
socket, thread or clock.

:class:`VrpnSession` is told when a connection starts (:meth:`~VrpnSession.start`, which gives the cookie to send)
and what arrives on it (:meth:`~VrpnSession.feed`, with the arrival on the stack clock); :meth:`~VrpnSession.take_frame`
gives the frame of the reports that arrived since the last one. ``vrpn_backend.py`` is the thin shell: the TCP
connection, a receive thread and a lock. The rules (trackers by name, sensor 0, the up axis, stamps, staleness) are
in :mod:`mocap_bridge.vrpn_backend`'s docstring. Times are nanoseconds on the stack clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from htmpc_stack.runtime.clock_mapping import ClockMapping
from mocap_bridge.axes import capture_to_world
from mocap_bridge.backend_settings import VrpnSettings
from mocap_bridge.frame import BodyPose, MocapFrame
from protocols.vrpn import POS_QUAT, Cookie, NameTable, TrackerPose, VrpnDecoder, decode_pos_quat, encode_cookie

SENSOR: Final = 0
"""Vicon Tracker and Motive serve each rigid body as sensor 0 of a tracker named after it."""
CLOCK_WINDOW: Final = 200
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


class VrpnSession:
    """The ``vrpn`` backend's decisions (see the module docstring). Not thread-safe: the shell holds a lock."""

    def __init__(self, config: VrpnSettings) -> None:
        self._base = config.base_body
        self._bodies = config.bodies
        self._stale_ns = round(config.stale_after_s * 1e9)
        self._up_axis = config.up_axis
        self._reports: dict[str, _Report] = {}
        self._fresh = False
        self._last_stamp_ns: int | None = None
        self._clock = ClockMapping(CLOCK_WINDOW, strictly_increasing=False)  # one server time per frame
        self._decoder = VrpnDecoder()
        self._names = NameTable()
        self.connections = 0
        """Connections on which the server's cookie arrived (each reconnection adds one)."""

    @property
    def cookie(self) -> Cookie | None:
        """The server's cookie on this connection (None until it arrived)."""
        return self._decoder.cookie

    def start(self) -> bytes:
        """A new connection: what to send first (this client's cookie). The server's names and clock start anew."""
        self._decoder = VrpnDecoder()
        self._names = NameTable()
        self._clock.reset()
        return encode_cookie()

    def feed(self, data: bytes, arrival_ns: int) -> None:
        """Bytes off the connection, arrived at ``arrival_ns`` (the server's cookie counts a connection).
        Raises :class:`protocols.vrpn.VrpnProtocolError` for a stream that is not VRPN."""
        had_cookie = self._decoder.cookie is not None
        messages = self._decoder.feed(data)
        if not had_cookie and self._decoder.cookie is not None:
            self.connections += 1
        for message in messages:
            if self._names.learn(message) or self._names.types.get(message.type) != POS_QUAT:
                continue
            name = self._names.senders.get(message.sender)
            if name is None or (self._bodies and name != self._base and name not in self._bodies):
                continue
            pose = decode_pos_quat(message.payload)
            if pose.sensor != SENSOR:
                continue
            if self._up_axis != "z":
                pose = TrackerPose(pose.sensor, *capture_to_world(pose.position, pose.quaternion, self._up_axis))
            self._reports[name] = _Report(pose, self._clock.stamp(message.time_ns, arrival_ns), arrival_ns)
            self._fresh = True

    def take_frame(self, now_ns: int) -> MocapFrame | None:
        """The frame of the reports since the last one (None: none, or no newer capture); a tracker not reported for
        ``stale_after_s`` is lost."""
        if not self._fresh:
            return None
        self._fresh = False
        reports = self._reports
        names = (self._base, *(self._bodies or sorted(n for n in reports if n != self._base)))
        fresh = {n: reports[n] for n in names if n in reports and now_ns - reports[n].arrival_ns <= self._stale_ns}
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
