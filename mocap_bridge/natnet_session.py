"""The decisions of the motion-capture backend ``natnet``: a NatNet client session fed datagrams and time, no
socket, thread or clock.

:class:`NatNetSession` is told each turn of the receive loop (:meth:`~NatNetSession.tick`) and each datagram
(:meth:`~NatNetSession.datagram`, with its arrival); it answers with the packets to send to the server's command
port. :meth:`~NatNetSession.take_frame` gives the newest frame not taken yet (or, once, every body lost after
``stale_after_s`` of silence). ``natnet_backend.py`` is the thin shell: one UDP socket, a receive thread and a lock.
Times are monotonic seconds; stamps nanoseconds on the stack clock. The rules (connection, the bitstream, rigid
bodies by name, stamps) are in :mod:`mocap_bridge.natnet_backend`'s docstring.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Final

from drivers.device_link import RetryTimer
from mocap_bridge.axes import capture_to_world
from mocap_bridge.backend_settings import NatNetSettings
from mocap_bridge.frame import BodyPose, MocapFrame
from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import (
    MODELS_CHANGED,
    NO_VERSION,
    SUPPORTED_VERSIONS,
    ConnectRequest,
    FrameOfData,
    MessageId,
    NatNetSender,
    Version,
    decode_frame,
    decode_model_definitions,
    decode_packet,
    decode_response,
    decode_server_info,
    encode_connect,
    encode_empty,
    encode_request,
    format_version,
    is_supported,
    parse_version,
)

KEEPALIVE_PERIOD_S: Final = 1.0
RECONNECT_PERIOD_S: Final = 1.0
RECONNECT_AFTER_S: Final = 2.0
"""No packet for this long: CONNECT again (the server may have restarted) [s]."""
MODELDEF_RETRY_S: Final = 0.5
REQUEST_TIMEOUT_S: Final = 0.5
"""A Bitstream request unanswered for this long is sent again [s]."""
REQUEST_TRIES: Final = 3
NEGOTIATION_RETRY_S: Final = 10.0
"""After the server refused every bitstream this bridge decodes, CONNECT again after this long [s]."""
DECODABLE: Final[tuple[Version, ...]] = tuple((major, minor, 0, 0)
                                              for major, minor in sorted(SUPPORTED_VERSIONS, reverse=True))
"""The bitstreams this bridge decodes, newest first."""


@dataclass
class _Body:
    pose: BodyPose
    updated_s: float  # monotonic time of its newest tracked pose


class NatNetSession:
    """The ``natnet`` backend's decisions (see the module docstring). Not thread-safe: the shell holds a lock."""

    def __init__(self, settings: NatNetSettings, log: logging.Logger) -> None:
        self._log = log
        self._config = settings
        self._wanted: Version = NO_VERSION if settings.version == "server" else parse_version(settings.version)
        self._server = (settings.host, settings.command_port)
        self.version: Version | None = None
        """The bitstream version streamed to this client (None until settled)."""
        self.server_version: Version | None = None
        """The server's own NatNet version, from SERVERINFO."""
        self._candidates: list[Version] = []
        self._asking: Version | None = None  # the Bitstream request awaiting its RESPONSE
        self._asked_s = -math.inf
        self._tries = 0
        self._last_packet_s = -math.inf
        self._connect = RetryTimer(RECONNECT_PERIOD_S)  # postponed NEGOTIATION_RETRY_S after a failed negotiation
        self._keepalive = RetryTimer(KEEPALIVE_PERIOD_S)
        self._modeldef = RetryTimer(MODELDEF_RETRY_S)
        self.clock_frequency_hz = 0
        self.names: dict[int, str] = {}
        """The rigid bodies' names by id, from the model definitions."""
        self._bodies: dict[str, _Body] = {}
        self._pending: MocapFrame | None = None
        self._newest_s = -math.inf  # arrival of the newest frame
        self._stale_reported = True  # nothing to report before the first frame
        self.frames_received = 0
        self.rejected_packets = 0

    # -- the shell's calls ----------------------------------------------------------------------------------
    def tick(self, now_s: float) -> list[bytes]:
        """One turn of the receive loop: what to send now (CONNECT, a request again, KEEPALIVE)."""
        out: list[bytes] = []
        if self.version is not None and now_s - self._last_packet_s > RECONNECT_AFTER_S:
            self._log.warning("natnet: nothing from %s:%d for %g s: connecting again", *self._server,
                              RECONNECT_AFTER_S)
            self.version = self.server_version = None
        if self._asking is not None:
            if now_s - self._asked_s >= REQUEST_TIMEOUT_S:
                if self._tries < REQUEST_TRIES:
                    self._ask(self._asking, self._tries + 1, now_s, out)
                else:
                    self._log.warning("natnet: no answer to Bitstream,%d.%d", *self._asking[:2])
                    self._ask_next(now_s, out)
        elif self.version is None and self._connect.due(now_s):
            out.append(encode_connect(ConnectRequest(NatNetSender("htmpc mocap_bridge"), False, self._wanted)))
        elif self.version is not None and self._keepalive.due(now_s):
            out.append(encode_empty(MessageId.KEEPALIVE))
        return out

    def datagram(self, data: bytes, now_s: float, arrival_ns: int, sender: object = None) -> list[bytes]:
        """A datagram from the server, arrived at ``now_s`` [s] (``arrival_ns`` on the stack clock): what to send.
        A packet that does not decode is counted (and logged, at the 1st, 2nd, 4th, 8th, ...)."""
        self._last_packet_s = now_s
        out: list[bytes] = []
        try:
            self._handle(data, now_s, arrival_ns, out)
        except NatNetProtocolError as error:
            self.rejected_packets += 1
            if self.rejected_packets & (self.rejected_packets - 1) == 0:
                self._log.warning("natnet: rejected packet %d from %s: %s", self.rejected_packets, sender, error)
        return out

    def take_frame(self, now_s: float, now_ns: int) -> MocapFrame | None:
        """The newest frame not taken before; once the stream has been silent for ``stale_after_s``, one frame with
        every known body lost; else None."""
        frame, self._pending = self._pending, None
        if frame is None and not self._stale_reported and now_s - self._newest_s > self._config.stale_after_s:
            self._stale_reported = True
            lost = sorted({*self._bodies, *self._configured()})
            return MocapFrame(stamp_ns=now_ns, base=None, bodies={}, lost=tuple(lost))
        return frame

    # -- packets --------------------------------------------------------------------------------------------
    def _handle(self, datagram: bytes, now_s: float, arrival_ns: int, out: list[bytes]) -> None:
        message_id, payload = decode_packet(datagram)
        if message_id == MessageId.SERVERINFO:
            info = decode_server_info(payload)
            self.clock_frequency_hz = info.clock_frequency_hz
            if self.version is None and self._asking is None:
                self._log.info("natnet: %s %s serves NatNet %s", info.sender.name,
                               format_version(info.sender.app_version), format_version(info.sender.natnet_version))
                self._negotiate(info.sender.natnet_version, now_s, out)
        elif message_id == MessageId.RESPONSE and self._asking is not None:
            result = decode_response(payload)
            if result == 0 or isinstance(result, str):
                self._settled(self._asking, now_s, out)
            else:
                self._log.warning("natnet: the server refused Bitstream,%d.%d (%s)", *self._asking[:2], result)
                self._ask_next(now_s, out)
        elif self.version is None:
            return  # frames before the bitstream is settled: the layout is unknown
        elif message_id == MessageId.MODELDEF:
            definitions = decode_model_definitions(payload, self.version)
            self.names = {body.body_id: body.name for body in definitions.rigid_bodies}
            for name in [n for n in self._bodies if n not in self.names.values()]:
                del self._bodies[name]  # renamed or removed in Motive
            self._log.info("natnet: rigid bodies %s", ", ".join(f"{n} ({i})" for i, n in sorted(self.names.items())))
        elif message_id == MessageId.FRAMEOFDATA:
            if self._on_frame(decode_frame(payload, self.version), now_s, arrival_ns):
                self._ask_model_definitions(now_s, out)

    # -- the bitstream --------------------------------------------------------------------------------------
    def _negotiate(self, server: Version, now_s: float, out: list[bytes]) -> None:
        """Settle the bitstream with a server whose own NatNet version is ``server`` (see the backend's module)."""
        self.server_version = server
        wanted = self._wanted
        if wanted == NO_VERSION and is_supported(server):
            self._settled(server, now_s, out)
            return
        if wanted != NO_VERSION and wanted[:2] == server[:2]:
            self._settled(wanted, now_s, out)
            return
        if wanted != NO_VERSION and wanted[:2] > server[:2]:
            self._log.warning("natnet: natnet.version %s is newer than the server's NatNet %s", format_version(wanted),
                              format_version(server))
            if is_supported(server):
                self._settled(server, now_s, out)
                return
        first = [wanted] if wanted != NO_VERSION and wanted[:2] < server[:2] else []
        self._candidates = first + [v for v in DECODABLE if v[:2] <= server[:2] and v[:2] != wanted[:2]]
        self._ask_next(now_s, out)

    def _ask_next(self, now_s: float, out: list[bytes]) -> None:
        if not self._candidates:
            server = format_version(self.server_version or NO_VERSION)
            decodable = ", ".join(f"{v[0]}.{v[1]}" for v in reversed(DECODABLE))
            self._log.error("natnet: %s:%d streams NatNet %s and gave none of the bitstreams this bridge decodes "
                            "(%s); set Motive's streaming bitstream or natnet.version; connecting again in %g s",
                            *self._server, server, decodable, NEGOTIATION_RETRY_S)
            self._asking = self.server_version = None
            self._connect.postpone(now_s, NEGOTIATION_RETRY_S)
            return
        self._ask(self._candidates.pop(0), 1, now_s, out)

    def _ask(self, version: Version, attempt: int, now_s: float, out: list[bytes]) -> None:
        self._asking, self._tries, self._asked_s = version, attempt, now_s
        out.append(encode_request(f"Bitstream,{version[0]}.{version[1]}"))

    def _settled(self, version: Version, now_s: float, out: list[bytes]) -> None:
        self._asking, self._candidates = None, []
        self.version = version
        self._log.info("natnet: streaming NatNet %s (server NatNet %s)", format_version(version),
                       format_version(self.server_version or version))
        self._ask_model_definitions(now_s, out, force=True)

    def _ask_model_definitions(self, now_s: float, out: list[bytes], force: bool = False) -> None:
        if force:
            self._modeldef.postpone(now_s)
        elif not self._modeldef.due(now_s):
            return
        out.append(encode_empty(MessageId.REQUEST_MODELDEF))

    # -- frames ---------------------------------------------------------------------------------------------
    def _configured(self) -> tuple[str, ...]:
        return (self._config.base_body, *self._config.bodies)

    def _on_frame(self, data: FrameOfData, now_s: float, arrival_ns: int) -> bool:
        """Keep the frame's poses; True when it names an unknown id or flags changed models."""
        latency_ns = 0
        if self.clock_frequency_hz > 0 and data.transmit_ticks >= data.camera_mid_exposure_ticks > 0:
            latency_ns = (data.transmit_ticks - data.camera_mid_exposure_ticks) * 1_000_000_000 \
                // self.clock_frequency_hz
        config = self._config
        names = self.names
        unknown = bool(data.params & MODELS_CHANGED) or any(body.body_id not in names for body in data.rigid_bodies)
        untracked: set[str] = set()
        for body in data.rigid_bodies:
            name = names.get(body.body_id)
            if name is None:
                continue
            if not body.tracked:
                untracked.add(name)
                self._bodies.pop(name, None)
                continue
            position, quaternion = capture_to_world(body.position, body.quaternion, config.up_axis)
            self._bodies[name] = _Body(BodyPose(position, quaternion), now_s)
        fresh = {name: body.pose for name, body in self._bodies.items()
                 if now_s - body.updated_s <= config.stale_after_s}
        for name in [n for n in self._bodies if n not in fresh]:
            del self._bodies[name]
        wanted = set(config.bodies) if config.bodies else set(names.values()) - {config.base_body}
        lost = sorted((set(self._configured()) - set(fresh)) | (untracked & (wanted | {config.base_body})))
        base_pose = fresh.get(config.base_body)
        base = None
        if base_pose is not None:
            x, y, _ = base_pose.position
            base = (x, y, _yaw(base_pose.quaternion))
        bodies = {name: pose for name, pose in fresh.items() if name in wanted}
        self._pending = MocapFrame(stamp_ns=arrival_ns - latency_ns, base=base, bodies=bodies, lost=tuple(lost))
        self._newest_s = now_s
        self._stale_reported = False
        self.frames_received += 1
        return unknown


def _yaw(q: tuple[float, ...]) -> float:
    """The heading about world z of orientation ``q`` (x, y, z, w), in [-pi, pi] [rad]."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
