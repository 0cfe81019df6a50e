"""An emulated Motive NatNet server on 127.0.0.1, unicast only: frames of a :class:`BodySource`.

Sockets: a UDP command socket on ``command_port`` (1510; 0 picks a free one) and a data socket on
``data_port`` (1511; 0 free). A client CONNECTs from some address (its command socket); the server answers
SERVERINFO with the version it will stream to that client and from then on sends every frame from the data
socket to that address (unicast, as Motive does for unicast clients). Never multicast.

Versions: ``version`` is the server's own NatNet version (Motive 3.1 streams 4.1), which SERVERINFO always
names, as the SDK's PacketClient reads it (whoenig/NatNetSDKCrossplatform@a2eb0c0
``samples/PacketClient/PacketClient.cpp:418-430``: the server's version from SERVERINFO, the stream's the
client's request, or the server's when it asked for none). A server cannot stream a bitstream newer than its
own: the CONNECT's ``BitstreamVersion`` is streamed to that client when this codec writes it and it is not newer
than ``version``, else ``version``; the REQUEST ``Bitstream,X.Y`` changes a client's version later (RESPONSE 0;
-1 when unsupported, newer than the server, or the client is not connected), and ``Bitstream`` alone answers
the string ``Bitstream,X.Y.Z.W`` in force (PacketClient.cpp:257-299, 457-473). ``version`` may name a NatNet
newer than this codec (e.g. "4.2", a newer Motive): clients on it get no frames or MODELDEF until they ask for
a bitstream the codec writes (this is how a client's negotiation is tested).

Commands answered on the command socket, to the sender: CONNECT (SERVERINFO), REQUEST_MODELDEF (MODELDEF: the
source's bodies, parent -1, no offset, no markers, as named now (:meth:`rename_body`, :meth:`add_body`); from
4.0, ``cameras`` camera descriptions as Motive sends them; ``force_plates`` and ``devices`` descriptions),
REQUEST_FRAMEOFDATA (the newest frame), REQUEST (a RESPONSE: Bitstream as above, "UpAxis" the int32 1 for Y up
or 2 for Z up (SampleClient3D.cpp:698-701), 0 for TimelinePlay/TimelineStop/SetPlaybackCurrentFrame/Ping/
LiveMode, -1 for anything else), MESSAGESTRING (echoed back), KEEPALIVE (nothing; it keeps the client),
DISCONNECT (the client is forgotten), any other id (UNRECOGNIZED_REQUEST). The SDK Python samples' empty
requests (size 0 and one NUL byte) are accepted. Bytes that are not a NatNet packet are counted and logged,
never fatal. A client heard from neither CONNECT nor any request for ``client_timeout_s`` is dropped.

Tracked models changed: when the served bodies change (a body renamed or added here, or a new body from the
source), every frame for ``MODELS_CHANGED_S`` carries params bit 1, as Motive flags a changed model list (SDK
4.1 PacketClient.cpp:2886-2890; how many frames Motive flags is not documented: 1 s is this emulator's
choice).

Frames: every 1/``rate_hz`` the source is captured; a frame is sent ``latency_s`` later; each frame is
dropped with probability ``dropout`` (a seeded generator: the same seed drops the same frame numbers).
Untracked bodies (the sample's ``tracked`` False, or named in ``lost`` / :meth:`set_tracking_lost`) are sent
with params bit 0 clear, zero position and quaternion and zero error. Stamps: ``timestamp`` seconds since the
server started; camera mid-exposure = the capture stamp, data received = the same, transmit = the send time,
in ticks of a 10 MHz clock counting the stack clock (``clock_frequency_hz``), so a client recovers the latency
as (transmit - mid-exposure) / frequency; (4.1) the precision timestamp is the capture's stack-clock time,
seconds and the fraction in units of 2^-32 s (an external clock's stamp in Motive; the SDK does not state the
fraction's unit). Poses are converted once from the world (z up) to Motive's ``up_axis``
(:mod:`emulators.mocap.motive_axes`, the emulator's own statement of Motive's convention).
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import math
import random
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from emulators.mocap.motive_axes import UP_AXES, UP_AXIS_CODES, world_to_motive
from emulators.mocap.source import BodySource, CaptureFrame, RigidBodySample
from emulators.service import EmulatorService
from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import (
    MODELS_CHANGED,
    TRACKED,
    CameraDescription,
    ConnectRequest,
    Description,
    DeviceDescription,
    ForcePlateDescription,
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
    encode_string_packet,
    format_version,
    is_supported,
    parse_version,
)

Address = tuple[str, int]
HOSTS = ("127.0.0.1", "localhost")
KNOWN_COMMANDS = ("TimelinePlay", "TimelineStop", "SetPlaybackCurrentFrame", "Ping", "LiveMode")
MODELS_CHANGED_S = 1.0
"""For this long after the served bodies change, frames carry params bit 1 (tracked models changed) [s]."""
CAMERA_RING_M = 4.0
"""The emulated cameras stand on a circle of this radius [m], 2.5 m high, looking at the centre."""


@dataclass
class _Client:
    version: Version
    last_heard_s: float


def _check_settings(host: str, command_port: int, data_port: int, rate_hz: float, latency_s: float, dropout: float,
                    up_axis: str, clock_frequency_hz: int, counts: dict[str, int]) -> None:
    """A ValueError naming the first setting out of its range."""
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
    for name, count in counts.items():
        if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count <= 64:
            raise ValueError(f"{name} must be an integer 0-64, got {count!r}")


class NatNetServer(EmulatorService):
    """The emulated server (see the module). ``start()`` opens the sockets and threads; ``close()`` stops them."""

    thread_name = "natnet"

    def __init__(self, source: BodySource, *, host: str = "127.0.0.1", command_port: int = 1510,
                 data_port: int = 1511, rate_hz: float = 120.0, latency_s: float = 0.0, dropout: float = 0.0,
                 seed: int = 0, up_axis: str = "y", version: str | tuple[int, ...] = "4.1",
                 lost: Iterable[str] = (), app_name: str = "Motive", app_version: Version = (3, 1, 0, 0),
                 clock_frequency_hz: int = 10_000_000, client_timeout_s: float = 10.0, cameras: int = 4,
                 force_plates: int = 0, devices: int = 0,
                 clock_ns: Callable[[], int] = time.time_ns, log: logging.Logger | None = None) -> None:
        super().__init__()
        _check_settings(host, command_port, data_port, rate_hz, latency_s, dropout, up_axis, clock_frequency_hz,
                        {"cameras": cameras, "force_plates": force_plates, "devices": devices})
        self.version: Version = (parse_version(version, supported_only=False) if isinstance(version, str)
                                 else check_version(version))
        if self.version[:2] < (3, 0):
            raise ValueError(f"version {format_version(self.version)}: the emulator serves NatNet 3.0 and newer")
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
        self._renames: dict[str, str] = {}  # a source body's name -> the name served
        self._added: list[RigidBodySample] = []  # bodies added here (fixed, world frame)
        self._served: tuple[tuple[int, str], ...] | None = None  # (id, name) of the bodies in the newest frame
        self._changed_until_s = -1.0  # frames carry "tracked models changed" until this monotonic time
        self._extra_descriptions = self._fixed_descriptions(cameras, force_plates, devices)
        self._clients: dict[Address, _Client] = {}
        self._newest: tuple[FrameOfData, int] | None = None  # the newest frame sent, its capture stamp
        self._command: socket.socket | None = None
        self._data: socket.socket | None = None
        self._start_ns = 0
        self.frames_captured = 0
        self.frames_sent = 0
        self.frames_dropped = 0
        self.rejected_packets = 0
        self.requests: collections.Counter[int] = collections.Counter()
        """Packets handled, by message id."""

    # -- life cycle (start, close and ``with``: :class:`~emulators.service.EmulatorService`) -----------------
    def _open(self) -> None:
        command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._on_close(command.close)
        data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._on_close(data.close)
        # A client on this host may bind the announced data port too, as libmotioncapture 1.1 does in unicast
        # (it then waits there in vain: unicast frames go to the address a client CONNECTs from, where the SDK's
        # PacketClient reads them, a2eb0c0 PacketClient.cpp:478-480). The command port stays exclusive.
        data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        command.bind((self._host, self._ports[0]))
        data.bind((self._host, self._ports[1]))
        command.settimeout(0.1)
        self._command, self._data = command, data
        self._on_close(self._forget_sockets)
        self._start_ns = self._clock_ns()
        self._spawn(self._serve_commands, "command")
        self._spawn(self._stream, "data")

    def _started(self) -> None:
        self._log.info("NatNet %s server on 127.0.0.1: command port %d, data port %d, %g Hz, %s up",
                       format_version(self.version), self.command_port, self.data_port, self.rate_hz, self.up_axis)

    def _forget_sockets(self) -> None:
        self._command = self._data = None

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

    def rename_body(self, old: str, new: str) -> None:
        """Serve the body named ``old`` as ``new`` from now on (its id unchanged), as a rename in Motive."""
        if not isinstance(new, str) or not new.strip() or any(c.isspace() for c in new):
            raise ValueError(f"rigid body name {new!r}: expected a non-empty name without spaces")
        with self._lock:
            names = {name for _, name in self._bodies()}
            if old not in names:
                raise ValueError(f"no rigid body {old!r} (served: {', '.join(sorted(names))})")
            if new in names:
                raise ValueError(f"a rigid body is already named {new!r}")
            for sample in self._added:
                if sample.name == old:
                    self._added[self._added.index(sample)] = RigidBodySample(new, sample.body_id, sample.position,
                                                                             sample.quaternion)
                    break
            else:
                source = next(s for s, served in self._name_map().items() if served == old)
                self._renames[source] = new
            self._changed_until_s = time.monotonic() + MODELS_CHANGED_S
        self._log.info("rigid body %r now served as %r", old, new)

    def add_body(self, name: str, position: tuple[float, float, float],
                 quaternion: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)) -> int:
        """Add a fixed rigid body ``name`` at the world pose given (z up) from now on; its id (the next free)."""
        if not isinstance(name, str) or not name.strip() or any(c.isspace() for c in name):
            raise ValueError(f"rigid body name {name!r}: expected a non-empty name without spaces")
        with self._lock:
            bodies = self._bodies()
            if name in {n for _, n in bodies}:
                raise ValueError(f"a rigid body is already named {name!r}")
            body_id = max((i for i, _ in bodies), default=0) + 1
            self._added.append(RigidBodySample(name, body_id, position, quaternion))
            self._changed_until_s = time.monotonic() + MODELS_CHANGED_S
        self._log.info("rigid body %r added (id %d)", name, body_id)
        return body_id

    def _name_map(self) -> dict[str, str]:
        """Source body name -> served name (under the lock)."""
        return {name: self._renames.get(name, name) for name, _ in self._source.bodies()}

    def _bodies(self) -> list[tuple[int, str]]:
        """(id, served name) of every body served (under the lock)."""
        renames = self._renames
        return ([(body_id, renames.get(name, name)) for name, body_id in self._source.bodies()]
                + [(sample.body_id, sample.name) for sample in self._added])

    @staticmethod
    def _fixed_descriptions(cameras: int, force_plates: int, devices: int) -> tuple[Description, ...]:
        """The cameras (on a circle, 2.5 m up, looking at its centre, in Motive's y-up frame), force plates and
        devices the emulated system describes after its rigid bodies."""
        out: list[Description] = []
        for k in range(cameras):
            angle = 2.0 * math.pi * k / max(cameras, 1)
            heading = angle + math.pi  # facing the centre, about Motive's +Y (up)
            out.append(CameraDescription(f"Prime 13 #{k + 1}", (CAMERA_RING_M * math.cos(angle), 2.5,
                                                                 -CAMERA_RING_M * math.sin(angle)),
                                         (0.0, math.sin(heading / 2), 0.0, math.cos(heading / 2))))
        identity = tuple(float(i == j) for i in range(12) for j in range(12))
        for k in range(force_plates):
            out.append(ForcePlateDescription(k + 1, f"FP-{k + 1:04d}", 0.4, 0.6, (0.5 * k, 0.0, 0.0), identity,
                                             (0.0,) * 12, 1, 0, ("Fx", "Fy", "Fz", "Mx", "My", "Mz")))
        for k in range(devices):
            out.append(DeviceDescription(k + 1, f"NI-DAQ {k + 1}", f"SN{k + 1:04d}", 1, 0, ("ai0", "ai1")))
        return tuple(out)

    def _descriptions(self, version: Version) -> list[Description]:
        with self._lock:
            bodies: list[Description] = [RigidBodyDescription(name, body_id) for body_id, name in self._bodies()]
        extra = [d for d in self._extra_descriptions if version[:2] >= (4, 0) or not isinstance(d, CameraDescription)]
        return bodies + extra  # camera descriptions exist from NatNet 4.0 (SDK 4.0 NatNetTypes.h Descriptor_Camera)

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
        self.requests[message_id] += 1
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
        if message_id in (MessageId.REQUEST_MODELDEF, MessageId.REQUEST_FRAMEOFDATA) and not is_supported(version):
            self._log.warning("client %s is on NatNet %s, which this emulator cannot write: no reply", address,
                              format_version(version))
            return None
        if message_id == MessageId.REQUEST_MODELDEF:
            return encode_model_definitions(self._descriptions(version), version)
        if message_id == MessageId.REQUEST_FRAMEOFDATA:
            with self._lock:
                newest = self._newest
            return encode_frame(self._stamped(newest[0], newest[1]), version) if newest is not None else None
        if message_id == MessageId.REQUEST:
            return self._request(decode_string(payload, "REQUEST"), address)
        if message_id == MessageId.MESSAGESTRING:
            return encode_message_string(decode_string(payload, "MESSAGESTRING"))
        return encode_empty(MessageId.UNRECOGNIZED_REQUEST)

    def _streamable(self, version: Version) -> bool:
        """Whether this server can stream ``version``: one the codec writes, not newer than the server's own."""
        return is_supported(version) and version[:2] <= self.version[:2]

    def _connect(self, request: ConnectRequest, address: Address, now_s: float) -> bytes:
        version = self.version
        wanted = request.bitstream_version
        if any(wanted):
            if self._streamable(wanted):
                version = (wanted[0], wanted[1], wanted[2], wanted[3])
            else:
                self._log.warning("client %s asked for NatNet %s; streaming %s", address, format_version(wanted),
                                  format_version(self.version))
        with self._lock:
            self._clients[address] = _Client(version, now_s)
        self._log.info("client %s connected (%s): streaming NatNet %s", address, request.sender.name or "unnamed",
                       format_version(version))
        return self._server_info()

    def _server_info(self) -> bytes:
        return encode_server_info(ServerInfo(self._sender, self.clock_frequency_hz, self.data_port, False))

    def _request(self, command: str, address: Address) -> bytes:
        """The RESPONSE to a REQUEST's command string."""
        name, comma, argument = command.partition(",")
        if name == "Bitstream" and not comma:
            with self._lock:
                client = self._clients.get(address)
            if client is None:
                return encode_response(-1)
            return encode_string_packet(MessageId.RESPONSE, f"Bitstream,{format_version(client.version)}")
        if name == "Bitstream":
            try:
                version = parse_version(argument, supported_only=False)
            except NatNetProtocolError as error:
                self._log.warning("client %s: %s", address, error)
                return encode_response(-1)
            if not self._streamable(version):
                self._log.warning("client %s asked for NatNet %s: not streamable by this NatNet %s server", address,
                                  format_version(version), format_version(self.version))
                return encode_response(-1)
            with self._lock:
                client = self._clients.get(address)
                if client is None:
                    return encode_response(-1)
                client.version = version
            self._log.info("client %s: bitstream now NatNet %s", address, format_version(version))
            return encode_response(0)
        if name == "UpAxis":
            return encode_response(UP_AXIS_CODES[self.up_axis])
        return encode_response(0 if name in KNOWN_COMMANDS else -1)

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
        pending: collections.deque[tuple[int, FrameOfData, int]] = collections.deque()  # (due, frame, capture stamp)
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
        now_s = time.monotonic()
        with self._lock:
            lost = set(self._lost)
            renames = dict(self._renames)
            samples = (*capture.bodies, *self._added)
            served = tuple((s.body_id, renames.get(s.name, s.name)) for s in samples)
            if self._served is not None and served != self._served:
                self._changed_until_s = now_s + MODELS_CHANGED_S
            self._served = served
            changed = now_s < self._changed_until_s
        bodies = []
        for sample, (_, name) in zip(samples, served, strict=True):
            if sample.tracked and name not in lost:
                position, quaternion = world_to_motive(sample.position, sample.quaternion, self.up_axis)
                bodies.append(RigidBodyData(sample.body_id, position, quaternion, 0.0, TRACKED))
            else:
                bodies.append(RigidBodyData(sample.body_id, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), 0.0, 0))
        stamp_ns = max(0, capture.stamp_ns)
        return FrameOfData(capture.number, tuple(bodies),
                           timestamp_s=(capture.stamp_ns - self._start_ns) / 1e9,
                           camera_mid_exposure_ticks=self._ticks(capture.stamp_ns),
                           data_received_ticks=self._ticks(capture.stamp_ns),
                           params=MODELS_CHANGED if changed else 0,
                           precision_timestamp_s=(stamp_ns // 1_000_000_000) & 0xFFFFFFFF,
                           precision_timestamp_fraction=((stamp_ns % 1_000_000_000) << 32) // 1_000_000_000)

    def _ticks(self, stamp_ns: int) -> int:
        return max(0, stamp_ns) * self.clock_frequency_hz // 1_000_000_000

    def _stamped(self, frame: FrameOfData, _capture_ns: int) -> FrameOfData:
        """``frame`` with its transmit stamp: now."""
        return dataclasses.replace(frame, transmit_ticks=self._ticks(self._clock_ns()))

    def _broadcast(self, frame: FrameOfData, capture_ns: int) -> None:
        with self._lock:
            self._newest = (frame, capture_ns)
            clients = list(self._clients.items())
        stamped = self._stamped(frame, capture_ns)
        encoded: dict[Version, bytes] = {}
        for address, client in clients:
            if not is_supported(client.version):
                continue  # a bitstream newer than the codec: the client must ask for another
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
