"""Motion-capture backend ``natnet``: an OptiTrack Motive NatNet client, unicast (never multicast), written on
:mod:`protocols.natnet` (no third-party client: see docs/MOCAP_EMULATOR.md).

One UDP socket on a free port (bound to 127.0.0.1 when Motive is on loopback, as in the tests and the hil
profile; to every interface for a Motive on the lab network) talks to Motive's command port (``natnet_command_port``):
it sends CONNECT with the wanted bitstream (``natnet_version``; ``server``: whatever the server streams), settles
the bitstream (below), asks for the model definitions (rigid body names by id) and receives the frames Motive
sends to that address (the SDK's PacketClient reads unicast frames on its command socket too,
whoenig/NatNetSDKCrossplatform@a2eb0c0 ``samples/PacketClient/PacketClient.cpp:478-480``). A receive thread does
it all; it sends KEEPALIVE every second, CONNECT again every second while there is no SERVERINFO or no packet for
``RECONNECT_AFTER_S`` (a restarted Motive has forgotten its unicast clients), and asks for the model definitions
again when a frame holds an id it does not know or flags "tracked models changed" (params bit 1); a body no
longer in the definitions is dropped at once (a body renamed in Motive is published under its new name).

The bitstream: SERVERINFO names the server's own NatNet version S (the SDK's PacketClient keeps it apart from the
stream's, PacketClient.cpp:418-430). With ``natnet_version: server`` and S one this bridge decodes (3.0, 3.1, 4.0,
4.1), S is streamed; with a version W set and S the same, W. Otherwise the bridge asks for a bitstream with the
REQUEST ``Bitstream,M.m`` (as the SDK's Python sample does, Vortex5Root/NatNetSDK_4.1.0@6764d86
``natnetsdk/NatNetClient.py:158``): W first when set and not newer than S, then 4.1 and down, each not newer
than S, until one is answered 0 (a RESPONSE string also counts as success, as in PacketClient.cpp:445-453). A
request unanswered for ``REQUEST_TIMEOUT_S`` is sent again, ``REQUEST_TRIES`` times in all, then counts as
refused. When every candidate is refused the bridge logs an error naming S and what it decodes, and connects again
only after ``NEGOTIATION_RETRY_S``. Frames are not decoded until the bitstream is settled.

Frames: rigid bodies are mapped by NAME. Each pose is converted once from the capture frame (``up_axis``,
:func:`mocap_bridge.axes.capture_to_world`) to the world frame; ``base_body`` becomes the planar base
pose (x, y and the yaw of its orientation), the others (``bodies``, or all when empty) tracked bodies. A body
whose params bit 0 is clear, or which was not updated for ``stale_after_s``, is lost: named in the frame's
``lost``, and for the base ``base`` is None, so the bridge withholds the pose. When the stream stops, once
``stale_after_s`` has passed :meth:`read` returns one frame with every known body lost, then None.

Stamps: NatNet >= 3 carries the camera mid-exposure and transmit stamps in ticks of the server's clock
(SERVERINFO's frequency), so a frame is stamped at its arrival on the stack clock minus the latency the
server reports (transmit - mid-exposure); the network delay on loopback is not corrected for.
"""

from __future__ import annotations

import ipaddress
import math
import socket
import threading
import time
from dataclasses import dataclass

from htmpc_stack.node import Node
from mocap_bridge.axes import capture_to_world
from mocap_bridge.backend import MocapBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.errors import MocapError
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

KEEPALIVE_PERIOD_S = 1.0
RECONNECT_PERIOD_S = 1.0
RECONNECT_AFTER_S = 2.0
"""No packet for this long: CONNECT again (the server may have restarted) [s]."""
MODELDEF_RETRY_S = 0.5
REQUEST_TIMEOUT_S = 0.5
"""A Bitstream request unanswered for this long is sent again [s]."""
REQUEST_TRIES = 3
NEGOTIATION_RETRY_S = 10.0
"""After the server refused every bitstream this bridge decodes, CONNECT again after this long [s]."""
DECODABLE: tuple[Version, ...] = tuple((major, minor, 0, 0)
                                       for major, minor in sorted(SUPPORTED_VERSIONS, reverse=True))
"""The bitstreams this bridge decodes, newest first."""


def _loopback(host: str) -> bool:
    """Whether ``host`` names this machine's loopback (a name that does not resolve is not)."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


@dataclass

class _Body:
    pose: BodyPose
    updated_s: float  # monotonic time of its newest tracked pose


class NatNetMocapBackend(MocapBackend):
    """The ``natnet`` backend (see the module): built by the bridge as ``NatNetMocapBackend(node, config)``."""

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._log = node.log
        self._now_ns = node.now_ns
        self._config = config
        self._wanted: Version = NO_VERSION if config.natnet_version == "server" else parse_version(
            config.natnet_version)
        self._server = (config.natnet_host, config.natnet_command_port)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        local = "127.0.0.1" if _loopback(config.natnet_host) else ""
        try:
            self._socket.bind((local, 0))
            self._socket.settimeout(0.1)
        except OSError as error:
            self._socket.close()
            raise MocapError(f"natnet: cannot open a UDP socket on {local or 'any interface'}: {error}") from None
        self.version: Version | None = None
        """The bitstream version streamed to this client (None until settled)."""
        self.server_version: Version | None = None
        """The server's own NatNet version, from SERVERINFO."""
        self._candidates: list[Version] = []
        self._asking: Version | None = None  # the Bitstream request awaiting its RESPONSE
        self._asked_s = -math.inf
        self._tries = 0
        self._connect_after_s = -math.inf  # no CONNECT before this monotonic time (after a failed negotiation)
        self.clock_frequency_hz = 0
        self._names: dict[int, str] = {}
        self._bodies: dict[str, _Body] = {}
        self._pending: MocapFrame | None = None
        self._newest_s = -math.inf  # monotonic arrival of the newest frame
        self._stale_reported = True  # nothing to report before the first frame
        self._modeldef_asked_s = -math.inf
        self.frames_received = 0
        self.rejected_packets = 0
        self._thread = threading.Thread(target=self._run, name="natnet-backend", daemon=True)
        self._thread.start()

    # -- the bridge's side ----------------------------------------------------------------------------------
    def read(self) -> MocapFrame | None:
        with self._lock:
            frame, self._pending = self._pending, None
            if frame is None and not self._stale_reported and \
                    time.monotonic() - self._newest_s > self._config.stale_after_s:
                self._stale_reported = True
                lost = sorted({*self._bodies, *self._configured()})
                return MocapFrame(stamp_ns=self._now_ns(), base=None, bodies={}, lost=tuple(lost))
            return frame

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        try:
            self._socket.sendto(encode_empty(MessageId.DISCONNECT), self._server)
        except OSError:
            pass
        self._socket.close()

    @property
    def connected(self) -> bool:
        """SERVERINFO received (and not lost to silence since)."""
        return self.version is not None

    @property
    def body_names(self) -> dict[int, str]:
        with self._lock:
            return dict(self._names)

    # -- the receive thread -----------------------------------------------------------------------------
    def _run(self) -> None:
        last_packet_s = -math.inf
        last_connect_s = -math.inf
        last_keepalive_s = -math.inf
        while not self._stop.is_set():
            now_s = time.monotonic()
            if self.version is not None and now_s - last_packet_s > RECONNECT_AFTER_S:
                self._log.warning("natnet: nothing from %s:%d for %g s: connecting again", *self._server,
                                  RECONNECT_AFTER_S)
                self.version = self.server_version = None
            if self._asking is not None:
                if now_s - self._asked_s >= REQUEST_TIMEOUT_S:
                    if self._tries < REQUEST_TRIES:
                        self._ask(self._asking, self._tries + 1)
                    else:
                        self._log.warning("natnet: no answer to Bitstream,%d.%d", *self._asking[:2])
                        self._ask_next()
            elif self.version is None and now_s >= self._connect_after_s \
                    and now_s - last_connect_s >= RECONNECT_PERIOD_S:
                self._send(encode_connect(ConnectRequest(NatNetSender("htmpc mocap_bridge"), False, self._wanted)))
                last_connect_s = now_s
            elif self.version is not None and now_s - last_keepalive_s >= KEEPALIVE_PERIOD_S:
                self._send(encode_empty(MessageId.KEEPALIVE))
                last_keepalive_s = now_s
            try:
                datagram, address = self._socket.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:  # ICMP port unreachable from a server that is down, or the socket closed
                if self._stop.wait(0.1):
                    return
                continue
            last_packet_s = time.monotonic()
            try:
                self._handle(datagram)
            except NatNetProtocolError as error:
                self.rejected_packets += 1
                if self.rejected_packets & (self.rejected_packets - 1) == 0:
                    self._log.warning("natnet: rejected packet %d from %s: %s", self.rejected_packets, address, error)

    def _send(self, packet: bytes) -> None:
        try:
            self._socket.sendto(packet, self._server)
        except OSError as error:
            self._log.debug("natnet: send failed: %s", error)

    def _handle(self, datagram: bytes) -> None:
        arrival_ns = self._now_ns()
        message_id, payload = decode_packet(datagram)
        if message_id == MessageId.SERVERINFO:
            info = decode_server_info(payload)
            self.clock_frequency_hz = info.clock_frequency_hz
            if self.version is None and self._asking is None:
                self._log.info("natnet: %s %s serves NatNet %s", info.sender.name,
                               format_version(info.sender.app_version), format_version(info.sender.natnet_version))
                self._negotiate(info.sender.natnet_version)
        elif message_id == MessageId.RESPONSE and self._asking is not None:
            result = decode_response(payload)
            if result == 0 or isinstance(result, str):
                self._settled(self._asking)
            else:
                self._log.warning("natnet: the server refused Bitstream,%d.%d (%s)", *self._asking[:2], result)
                self._ask_next()
        elif self.version is None:
            return  # frames before the bitstream is settled: the layout is unknown
        elif message_id == MessageId.MODELDEF:
            definitions = decode_model_definitions(payload, self.version)
            with self._lock:
                self._names = {body.body_id: body.name for body in definitions.rigid_bodies}
                for name in [n for n in self._bodies if n not in self._names.values()]:
                    del self._bodies[name]  # renamed or removed in Motive
            self._log.info("natnet: rigid bodies %s", ", ".join(f"{n} ({i})" for i, n in sorted(self._names.items())))
        elif message_id == MessageId.FRAMEOFDATA:
            self._on_frame(decode_frame(payload, self.version), arrival_ns)

    # -- the bitstream ------------------------------------------------------------------------------------
    def _negotiate(self, server: Version) -> None:
        """Settle the bitstream with a server whose own NatNet version is ``server`` (see the module)."""
        self.server_version = server
        wanted = self._wanted
        if wanted == NO_VERSION and is_supported(server):
            self._settled(server)
            return
        if wanted != NO_VERSION and wanted[:2] == server[:2]:
            self._settled(wanted)
            return
        if wanted != NO_VERSION and wanted[:2] > server[:2]:
            self._log.warning("natnet: natnet_version %s is newer than the server's NatNet %s", format_version(wanted),
                              format_version(server))
            if is_supported(server):
                self._settled(server)
                return
        first = [wanted] if wanted != NO_VERSION and wanted[:2] < server[:2] else []
        self._candidates = first + [v for v in DECODABLE if v[:2] <= server[:2] and v[:2] != wanted[:2]]
        self._ask_next()

    def _ask_next(self) -> None:
        if not self._candidates:
            server = format_version(self.server_version or NO_VERSION)
            decodable = ", ".join(f"{v[0]}.{v[1]}" for v in reversed(DECODABLE))
            self._log.error("natnet: %s:%d streams NatNet %s and gave none of the bitstreams this bridge decodes "
                            "(%s); set Motive's streaming bitstream or natnet_version; connecting again in %g s",
                            *self._server, server, decodable, NEGOTIATION_RETRY_S)
            self._asking = self.server_version = None
            self._connect_after_s = time.monotonic() + NEGOTIATION_RETRY_S
            return
        self._ask(self._candidates.pop(0), 1)

    def _ask(self, version: Version, attempt: int) -> None:
        self._asking, self._tries, self._asked_s = version, attempt, time.monotonic()
        self._send(encode_request(f"Bitstream,{version[0]}.{version[1]}"))

    def _settled(self, version: Version) -> None:
        self._asking, self._candidates = None, []
        self.version = version
        self._log.info("natnet: streaming NatNet %s (server NatNet %s)", format_version(version),
                       format_version(self.server_version or version))
        self._ask_model_definitions(force=True)

    def _ask_model_definitions(self, force: bool = False) -> None:
        now_s = time.monotonic()
        if force or now_s - self._modeldef_asked_s >= MODELDEF_RETRY_S:
            self._modeldef_asked_s = now_s
            self._send(encode_empty(MessageId.REQUEST_MODELDEF))

    def _configured(self) -> tuple[str, ...]:
        return (self._config.base_body, *self._config.bodies)

    def _on_frame(self, data: FrameOfData, arrival_ns: int) -> None:
        now_s = time.monotonic()
        latency_ns = 0
        if self.clock_frequency_hz > 0 and data.transmit_ticks >= data.camera_mid_exposure_ticks > 0:
            latency_ns = (data.transmit_ticks - data.camera_mid_exposure_ticks) * 1_000_000_000 \
                // self.clock_frequency_hz
        config = self._config
        with self._lock:
            names = self._names
            unknown = data.params & MODELS_CHANGED or any(body.body_id not in names for body in data.rigid_bodies)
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
        if unknown:
            self._ask_model_definitions()


def _yaw(q: tuple[float, ...]) -> float:
    """The heading about world z of orientation ``q`` (x, y, z, w), in [-pi, pi] [rad]."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
