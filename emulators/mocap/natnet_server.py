"""An emulated Motive NatNet server on 127.0.0.1, unicast only: frames of a :class:`BodySource`.

Sockets: a UDP command socket on ``command_port`` (1510; 0 picks a free one) and a data socket on
``data_port`` (1511; 0 free). A client CONNECTs from some address (its command socket); the server answers
SERVERINFO with the version it will stream to that client and from then on sends every frame from the data
socket to that address (unicast, as Motive does for unicast clients). Never multicast.

Version negotiation (as Motive 3.x does for clients depacketizing directly): the CONNECT's connection options
carry the bitstream version the client wants; a supported one (3.0, 3.1, 4.0, 4.1) is streamed to that client,
a zero or unsupported one gets the server's ``version``. The REQUEST ``Bitstream,X.Y`` changes a client's
version later (RESPONSE 0; -1 when unsupported). SERVERINFO names the version in force.

Commands answered on the command socket, to the sender: CONNECT (SERVERINFO), REQUEST_MODELDEF (MODELDEF of
the source's bodies, parent -1, no offset, no markers), REQUEST_FRAMEOFDATA (the newest frame), REQUEST (a
RESPONSE: 0 for Bitstream/TimelinePlay/TimelineStop/SetPlaybackCurrentFrame/Ping, -1 for anything else),
MESSAGESTRING (echoed back), KEEPALIVE (nothing; it keeps the client), DISCONNECT (the client is forgotten),
any other id (UNRECOGNIZED_REQUEST). Bytes that are not a NatNet packet are counted and logged, never fatal.
A client heard from neither CONNECT nor keep-alive for ``client_timeout_s`` is dropped.

Frames: every 1/``rate_hz`` the source is captured; a frame is sent ``latency_s`` later; each frame is
dropped with probability ``dropout`` (a seeded generator: the same seed drops the same frame numbers).
Untracked bodies (the sample's ``tracked`` False, or named in ``lost`` / :meth:`set_tracking_lost`) are sent
with params bit 0 clear, zero position and quaternion and zero error. Stamps: ``timestamp`` seconds since the
server started; camera mid-exposure = the capture stamp, data received = the same, transmit = the send time,
in ticks of a 10 MHz clock counting the stack clock (``clock_frequency_hz``), so a client recovers the latency
as (transmit - mid-exposure) / frequency. Poses are converted once from the world (z up) to Motive's ``up_axis``
(:mod:`emulators.mocap.motive_axes`, the emulator's own statement of Motive's convention).
"""

from __future__ import annotations

import logging
import random
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from emulators.mocap.motive_axes import UP_AXES, world_to_motive
from emulators.mocap.source import BodySource, CaptureFrame
from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import (
    TRACKED,
    ConnectRequest,
    FrameOfData,
    MessageId,
    NatNetSender,
    RigidBodyData,
    RigidBodyDescription,
    ServerInfo,
    Version,
    check_version,
    decode_connect,
    decode_packet,
    decode_string,
    encode_empty,
    encode_frame,
    encode_message_string,
    encode_model_definitions,
    encode_response,
    encode_server_info,
    format_version,
    parse_version,
)

Address = tuple[str, int]
HOSTS = ("127.0.0.1", "localhost")
KNOWN_COMMANDS = ("TimelinePlay", "TimelineStop", "SetPlaybackCurrentFrame", "Ping", "LiveMode")


@dataclass
class _Client:
    version: Version
    last_heard_s: float


class NatNetServer:
    """The emulated server (see the module). ``start()`` opens the sockets and threads; ``close()`` stops them."""

    def __init__(self, source: BodySource, *, host: str = "127.0.0.1", command_port: int = 1510,
                 data_port: int = 1511, rate_hz: float = 120.0, latency_s: float = 0.0, dropout: float = 0.0,
                 seed: int = 0, up_axis: str = "y", version: str | tuple[int, ...] = "4.1",
                 lost: Iterable[str] = (), app_name: str = "Motive", app_version: Version = (3, 1, 0, 0),
                 clock_frequency_hz: int = 10_000_000, client_timeout_s: float = 10.0,
                 clock_ns: Callable[[], int] = time.time_ns, log: logging.Logger | None = None) -> None:
        if host not in HOSTS:
            raise ValueError(f"host must be 127.0.0.1 (loopback, unicast only), got {host!r}")
        for name, port in (("command_port", command_port), ("data_port", data_port)):
            if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
                raise ValueError(f"{name} must be an integer 0-65535, got {port!r}")
        if not 0.0 < rate_hz <= 1000.0:
            raise ValueError(f"rate_hz must be in (0, 1000] Hz, got {rate_hz!r}")
        if not latency_s >= 0.0:
            raise ValueError(f"latency_s must be >= 0 s, got {latency_s!r}")
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be a probability in [0, 1), got {dropout!r}")
        if up_axis not in UP_AXES:
            raise ValueError(f"up_axis must be 'y' or 'z', got {up_axis!r}")
        if clock_frequency_hz <= 0:
            raise ValueError(f"clock_frequency_hz must be > 0, got {clock_frequency_hz!r}")
        self.version: Version = parse_version(version) if isinstance(version, str) else check_version(version)
        self._source = source
        self._host = "127.0.0.1"
        self._ports = (command_port, data_port)
        self.rate_hz = float(rate_hz)
        self.latency_s = float(latency_s)
        self.dropout = float(dropout)
        self.up_axis = up_axis
        self._rng = random.Random(seed)
        self._sender = NatNetSender(app_name, app_version, self.version)
        self.clock_frequency_hz = int(clock_frequency_hz)
        self.client_timeout_s = float(client_timeout_s)
        self._clock_ns = clock_ns
        self._log = log or logging.getLogger(__name__)
        self._lock = threading.Lock()
        self._lost: set[str] = set(lost)
        self._clients: dict[Address, _Client] = {}
        self._newest: tuple[FrameOfData, int] | None = None  # the newest frame sent, its capture stamp
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._command: socket.socket | None = None
        self._data: socket.socket | None = None
        self._start_ns = 0
        self.frames_captured = 0
        self.frames_sent = 0
        self.frames_dropped = 0
        self.rejected_packets = 0

    # -- life cycle ---------------------------------------------------------------------------------------
    def start(self) -> NatNetServer:
        command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            command.bind((self._host, self._ports[0]))
            data.bind((self._host, self._ports[1]))
        except OSError:
            command.close()
            data.close()
            raise
        command.settimeout(0.1)
        self._command, self._data = command, data
        self._start_ns = self._clock_ns()
        self._stop.clear()
        self._threads = [threading.Thread(target=self._serve_commands, name="natnet-command", daemon=True),
                         threading.Thread(target=self._stream, name="natnet-data", daemon=True)]
        for thread in self._threads:
            thread.start()
        self._log.info("NatNet %s server on 127.0.0.1: command port %d, data port %d, %g Hz, %s up",
                       format_version(self.version), self.command_port, self.data_port, self.rate_hz, self.up_axis)
        return self

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        self._threads = []
        for sock in (self._command, self._data):
            if sock is not None:
                sock.close()
        self._command = self._data = None

    def __enter__(self) -> NatNetServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def command_port(self) -> int:
        return self._command.getsockname()[1] if self._command is not None else self._ports[0]

    @property
    def data_port(self) -> int:
        return self._data.getsockname()[1] if self._data is not None else self._ports[1]

    @property
    def clients(self) -> dict[Address, Version]:
        """The connected clients and the version each is streamed."""
        with self._lock:
            return {address: client.version for address, client in self._clients.items()}

    def set_tracking_lost(self, name: str, lost: bool = True) -> None:
        """Flag body ``name`` untracked (``lost``) or tracked again from the next frame."""
        with self._lock:
            if lost:
                self._lost.add(name)
            else:
                self._lost.discard(name)

    # -- commands -----------------------------------------------------------------------------------------
    def _serve_commands(self) -> None:
        assert self._command is not None
        while not self._stop.is_set():
            try:
                datagram, address = self._command.recvfrom(65535)
            except TimeoutError:
                self._drop_silent_clients()
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            try:
                reply = self._handle(datagram, address)
            except NatNetProtocolError as error:
                self.rejected_packets += 1
                if self.rejected_packets & (self.rejected_packets - 1) == 0:  # 1st, 2nd, 4th, ...
                    self._log.warning("rejected packet %d from %s: %s", self.rejected_packets, address, error)
                continue
            if reply is not None:
                self._send(self._command, reply, address)

    def _handle(self, datagram: bytes, address: Address) -> bytes | None:
        message_id, payload = decode_packet(datagram)
        now_s = time.monotonic()
        with self._lock:
            client = self._clients.get(address)
            if client is not None:
                client.last_heard_s = now_s
        if message_id == MessageId.CONNECT:
            return self._connect(decode_connect(payload), address, now_s)
        if message_id == MessageId.KEEPALIVE:
            return None
        if message_id == MessageId.DISCONNECT:
            with self._lock:
                self._clients.pop(address, None)
            self._log.info("client %s disconnected", address)
            return None
        version = client.version if client is not None else self.version
        if message_id == MessageId.REQUEST_MODELDEF:
            bodies = [RigidBodyDescription(name, body_id) for name, body_id in self._source.bodies()]
            return encode_model_definitions(bodies, version)
        if message_id == MessageId.REQUEST_FRAMEOFDATA:
            with self._lock:
                newest = self._newest
            return encode_frame(self._stamped(newest[0], newest[1]), version) if newest is not None else None
        if message_id == MessageId.REQUEST:
            return encode_response(self._request(decode_string(payload, "REQUEST"), address))
        if message_id == MessageId.MESSAGESTRING:
            return encode_message_string(decode_string(payload, "MESSAGESTRING"))
        return encode_empty(MessageId.UNRECOGNIZED_REQUEST)

    def _connect(self, request: ConnectRequest, address: Address, now_s: float) -> bytes:
        version = self.version
        if any(request.bitstream_version):
            try:
                version = check_version(request.bitstream_version)
            except NatNetProtocolError as error:
                self._log.warning("client %s: %s; streaming %s", address, error, format_version(self.version))
        with self._lock:
            self._clients[address] = _Client(version, now_s)
        self._log.info("client %s connected (%s): streaming NatNet %s", address, request.sender.name or "unnamed",
                       format_version(version))
        return self._server_info(version)

    def _server_info(self, version: Version) -> bytes:
        sender = NatNetSender(self._sender.name, self._sender.app_version, version)
        return encode_server_info(ServerInfo(sender, self.clock_frequency_hz, self.data_port, False))

    def _request(self, command: str, address: Address) -> int:
        name, _, argument = command.partition(",")
        if name == "Bitstream":
            try:
                version = parse_version(argument)
            except NatNetProtocolError as error:
                self._log.warning("client %s: %s", address, error)
                return -1
            with self._lock:
                client = self._clients.get(address)
                if client is None:
                    return -1
                client.version = version
            self._log.info("client %s: bitstream now NatNet %s", address, format_version(version))
            return 0
        return 0 if name in KNOWN_COMMANDS else -1

    def _drop_silent_clients(self) -> None:
        deadline = time.monotonic() - self.client_timeout_s
        with self._lock:
            silent = [address for address, client in self._clients.items() if client.last_heard_s < deadline]
            for address in silent:
                del self._clients[address]
        for address in silent:
            self._log.info("client %s silent for %g s: dropped", address, self.client_timeout_s)

    # -- frames -------------------------------------------------------------------------------------------
    def _stream(self) -> None:
        period_ns = round(1e9 / self.rate_hz)
        latency_ns = round(self.latency_s * 1e9)
        pending: deque[tuple[int, FrameOfData, int]] = deque()  # (due, frame, capture stamp)
        next_ns = time.monotonic_ns()
        while not self._stop.is_set():
            now_mono = time.monotonic_ns()
            if now_mono >= next_ns:
                next_ns = max(next_ns + period_ns, now_mono)
                capture = self._source.capture(self._clock_ns())
                if capture is not None:
                    self.frames_captured += 1
                    if self.dropout and self._rng.random() < self.dropout:
                        self.frames_dropped += 1
                    else:
                        pending.append((now_mono + latency_ns, self._frame(capture), capture.stamp_ns))
            while pending and pending[0][0] <= time.monotonic_ns():
                _, frame, stamp_ns = pending.popleft()
                self._broadcast(frame, stamp_ns)
            wake_ns = min(next_ns, pending[0][0]) if pending else next_ns
            self._stop.wait(max(0.0, (wake_ns - time.monotonic_ns()) / 1e9))

    def _frame(self, capture: CaptureFrame) -> FrameOfData:
        with self._lock:
            lost = set(self._lost)
        bodies = []
        for sample in capture.bodies:
            if sample.tracked and sample.name not in lost:
                position, quaternion = world_to_motive(sample.position, sample.quaternion, self.up_axis)
                bodies.append(RigidBodyData(sample.body_id, position, quaternion, 0.0, TRACKED))
            else:
                bodies.append(RigidBodyData(sample.body_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), 0.0, 0))
        return FrameOfData(capture.number, tuple(bodies),
                           timestamp_s=(capture.stamp_ns - self._start_ns) / 1e9,
                           camera_mid_exposure_ticks=self._ticks(capture.stamp_ns),
                           data_received_ticks=self._ticks(capture.stamp_ns))

    def _ticks(self, stamp_ns: int) -> int:
        return max(0, stamp_ns) * self.clock_frequency_hz // 1_000_000_000

    def _stamped(self, frame: FrameOfData, _capture_ns: int) -> FrameOfData:
        """``frame`` with its transmit stamp: now."""
        return FrameOfData(frame.frame_number, frame.rigid_bodies, frame.timestamp_s, frame.camera_mid_exposure_ticks,
                           frame.data_received_ticks, self._ticks(self._clock_ns()), frame.timecode,
                           frame.timecode_sub, frame.params)

    def _broadcast(self, frame: FrameOfData, capture_ns: int) -> None:
        with self._lock:
            self._newest = (frame, capture_ns)
            clients = list(self._clients.items())
        stamped = self._stamped(frame, capture_ns)
        encoded: dict[Version, bytes] = {}
        for address, client in clients:
            if client.version not in encoded:
                encoded[client.version] = encode_frame(stamped, client.version)
            if self._data is not None:
                self._send(self._data, encoded[client.version], address)
        self.frames_sent += 1

    def _send(self, sock: socket.socket, packet: bytes, address: Address) -> None:
        try:
            sock.sendto(packet, address)
        except OSError as error:  # a client gone (ICMP unreachable) must not stop the server
            self._log.debug("send to %s failed: %s", address, error)
