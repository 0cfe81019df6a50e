"""Motion-capture backend ``natnet``: an OptiTrack Motive NatNet client, unicast (never multicast), written on
:mod:`protocols.natnet` (no third-party client: see docs/MOCAP_EMULATOR.md).

One UDP socket on a free port (bound to 127.0.0.1 when Motive is on loopback, as in the tests and the hil
profile; to every interface for a Motive on the lab network) talks to Motive's command port (``natnet_command_port``):
it sends CONNECT with the wanted bitstream (``natnet_version``; ``server``: whatever the server streams),
takes the version from SERVERINFO, asks for the model definitions (rigid body names by id) and receives
the frames Motive sends to that address. A receive thread does it all; it sends KEEPALIVE every second,
CONNECT again every second while there is no SERVERINFO or no packet for ``RECONNECT_AFTER_S`` (a restarted
Motive has forgotten its unicast clients), and asks for the model definitions again when a frame holds an
id it does not know or flags "tracked models changed".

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
    ConnectRequest,
    FrameOfData,
    MessageId,
    NatNetSender,
    Version,
    check_version,
    decode_frame,
    decode_model_definitions,
    decode_packet,
    decode_server_info,
    encode_connect,
    encode_empty,
    format_version,
    parse_version,
)

KEEPALIVE_PERIOD_S = 1.0
RECONNECT_PERIOD_S = 1.0
RECONNECT_AFTER_S = 2.0
"""No packet for this long: CONNECT again (the server may have restarted) [s]."""
MODELDEF_RETRY_S = 0.5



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
                self.version = None
            if self.version is None and now_s - last_connect_s >= RECONNECT_PERIOD_S:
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
            version = check_version(info.sender.natnet_version)
            if self.version is None:
                self._log.info("natnet: connected to %s %s, NatNet %s", info.sender.name,
                               format_version(info.sender.app_version), format_version(version))
            self.version, self.clock_frequency_hz = version, info.clock_frequency_hz
            self._ask_model_definitions(force=True)
        elif self.version is None:
            return  # frames before SERVERINFO: the layout is unknown
        elif message_id == MessageId.MODELDEF:
            definitions = decode_model_definitions(payload, self.version)
            with self._lock:
                self._names = {body.body_id: body.name for body in definitions.rigid_bodies}
            self._log.info("natnet: rigid bodies %s", ", ".join(f"{n} ({i})" for i, n in sorted(self._names.items())))
        elif message_id == MessageId.FRAMEOFDATA:
            self._on_frame(decode_frame(payload, self.version), arrival_ns)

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
