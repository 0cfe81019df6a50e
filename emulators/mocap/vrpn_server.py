"""A VRPN tracker server standing in for Vicon Tracker's (or Motive's) VRPN output, fed by a :class:`BodySource`.

Like those servers it serves one tracker device per rigid body, the device named after the body, every report
for sensor 0, in the capture system's world frame: ``up_axis`` ``z`` (the Vicon convention, the stack's own, so
no conversion; the default) or ``y`` (Motive's VRPN output in its default Y-up setting, converted as
:mod:`emulators.mocap.motive_axes` states), positions in metres, quaternions (x, y, z, w). VRPN has no
"tracked" flag: a body the system has lost (``tracked`` False, or :meth:`VrpnServer.lose`) is simply not
reported until it is found again.

Clients connect either way VRPN does, on 127.0.0.1 only:

- classic (a name like ``Tracker0@127.0.0.1:3883``): the client lobs a UDP datagram "<its ip> <its tcp port>"
  to the server's port and the server connects back over TCP (a loopback address only);
- direct (``tcp://`` names, and clients such as the stack's ``vrpn`` backend): TCP to the server's port.

Either way each side sends its cookie; once the peer's has arrived the server describes its senders ("VRPN
Control" and one per body) and types, then streams one Pos_Quat report per tracked body per frame at
``rate_hz``, stamped with the capture time on the server's clock (the stack's wall clock plus
``clock_offset_s``), ``latency_s`` after capture. ``dropout`` drops each report independently with that
probability (seeded). A client device's ping gets its pong. Everything runs on one thread.
"""

from __future__ import annotations

import collections
import ipaddress
import logging
import random
import selectors
import socket
import threading
import time
from typing import Self

from emulators.mocap.motive_axes import UP_AXES, world_to_motive
from emulators.mocap.source import BodySource, CaptureFrame
from emulators.service import EmulatorService
from protocols.vrpn import (
    CONNECTION_TYPES,
    CONTROL_SENDER,
    PING,
    PONG,
    POS_QUAT,
    SENDER_DESCRIPTION,
    TYPE_DESCRIPTION,
    NameTable,
    TrackerPose,
    VrpnDecoder,
    VrpnMessage,
    VrpnProtocolError,
    decode_lob,
    encode_cookie,
    encode_description,
    encode_message,
    encode_pos_quat,
    stamp,
)
from stackbase.checks import choice, non_negative, number, positive

SEND_TIMEOUT_S = 2.0
"""A client that does not take a frame's reports for this long is dropped [s]."""
CONNECT_TIMEOUT_S = 2.0
"""Connecting back to a classic client [s]."""
SENSOR = 0
"""Vicon Tracker and Motive report every rigid body as sensor 0 of its own tracker."""

_log = logging.getLogger(__name__)


class _Peer:
    """One client connection: its decoder and names, whether its cookie has arrived."""

    def __init__(self, sock: socket.socket, label: str) -> None:
        self.sock = sock
        self.label = label
        self.decoder = VrpnDecoder()
        self.names = NameTable()
        self.ready = False
        self.sequence = 0

    def frame(self, message: VrpnMessage) -> bytes:
        self.sequence = (self.sequence + 1) & 0xFFFFFFFF
        return encode_message(VrpnMessage(message.sender, message.type, message.seconds, message.microseconds,
                                      message.payload, self.sequence))


class VrpnServer(EmulatorService):
    """The server (see the module docstring); ``port`` 0 picks a free port (read :attr:`port` after :meth:`start`)."""

    thread_name = "VrpnServer"

    def __init__(self, source: BodySource, *, host: str = "127.0.0.1", port: int = 3883, rate_hz: float = 100.0,
                 latency_s: float = 0.0, dropout: float = 0.0, seed: int = 0, clock_offset_s: float = 0.0,
                 up_axis: str = "z") -> None:
        super().__init__()
        self._source = source
        self._up_axis = choice("up_axis", up_axis, UP_AXES)
        self._host = host
        self._port = port
        self._period_ns = round(1e9 / positive("rate_hz", rate_hz, unit="Hz"))
        self._latency_ns = round(non_negative("latency_s", latency_s, unit="s") * 1e9)
        self._dropout = number("dropout", dropout, lo=0.0, hi=1.0)
        self._clock_offset_ns = round(number("clock_offset_s", clock_offset_s, unit="s") * 1e9)
        self._rng = random.Random(seed)
        self._lock = threading.Lock()  # the lost set and the counters, against the caller's thread
        self._lost: set[str] = set()
        self._senders: dict[str, int] = {CONTROL_SENDER: 0}
        self._types = {name: i for i, name in enumerate((*CONNECTION_TYPES, PING, PONG, POS_QUAT))}
        self._peers: dict[socket.socket, _Peer] = {}
        self._delay: collections.deque[tuple[int, CaptureFrame]] = collections.deque()
        self._selector = selectors.DefaultSelector()
        self._tcp: socket.socket | None = None
        self._udp: socket.socket | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        self._on_close(self._close_selector)
        self.frames_sent = 0
        """Frames whose reports went out (to the clients connected then)."""
        self.reports_dropped = 0
        """Reports withheld by ``dropout``."""
        for name, _ in source.bodies():
            self._sender(name)

    @property
    def port(self) -> int:
        """The TCP and UDP port served (after :meth:`start`, the one picked for 0)."""
        return self._port

    @property
    def clients(self) -> int:
        """Clients whose cookie has arrived, so are streamed to."""
        with self._lock:
            return sum(peer.ready for peer in self._peers.values())

    def start(self, *, clock: bool = True) -> Self:
        """Bind the TCP listen socket and the UDP lob socket on one port, then serve on a thread (idempotent)."""
        return self if self.running else super().start(clock=clock)

    def _open(self) -> None:
        for _ in range(20 if self._port == 0 else 1):
            tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            tcp.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                tcp.bind((self._host, self._port))
                udp.bind((self._host, tcp.getsockname()[1]))
            except OSError:
                tcp.close()
                udp.close()
                if self._port != 0:
                    raise
                continue
            break
        else:
            raise OSError(f"no free port on {self._host} for both TCP and UDP")
        tcp.listen(8)
        tcp.setblocking(False)
        udp.setblocking(False)
        self._tcp, self._udp = tcp, udp
        self._port = tcp.getsockname()[1]
        self._selector.register(tcp, selectors.EVENT_READ, "accept")
        self._selector.register(udp, selectors.EVENT_READ, "lob")
        self._selector.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._on_close(self._close_sockets)
        self._spawn(self._run, str(self._port))

    def _started(self) -> None:
        _log.info("VRPN server on %s:%d (TCP and UDP), %d trackers", self._host, self._port, len(self._senders) - 1)

    def lose(self, name: str) -> None:
        """The capture system loses ``name``: its reports stop until :meth:`regain`."""
        with self._lock:
            self._lost.add(name)

    def regain(self, name: str) -> None:
        """``name`` is tracked again: its reports resume."""
        with self._lock:
            self._lost.discard(name)

    def _wake(self) -> None:
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass

    def _close_sockets(self) -> None:
        """Close every client connection (they see the server go away) and both sockets."""
        for peer in list(self._peers.values()):
            self._drop(peer, None)
        for sock in (self._tcp, self._udp):
            if sock is not None:
                sock.close()
        self._tcp = self._udp = None

    def _close_selector(self) -> None:
        self._wake_r.close()
        self._wake_w.close()
        self._selector.close()

    # The serving thread.
    def _run(self) -> None:
        next_ns = time.monotonic_ns()
        while not self._stop.is_set():
            timeout = max(0.0, (min(next_ns, self._delay[0][0] if self._delay else next_ns)
                                - time.monotonic_ns()) / 1e9)
            for key, _ in self._selector.select(timeout):
                try:
                    self._on_event(key)
                except Exception:  # whatever one client does, the server serves on
                    _log.exception("VRPN server: handling %s", key.data)
            now = time.monotonic_ns()
            if now >= next_ns:
                next_ns = max(next_ns + self._period_ns, now - self._period_ns)
                frame = self._source.capture(time.time_ns())
                if frame is not None:
                    self._delay.append((now + self._latency_ns, frame))
            while self._delay and self._delay[0][0] <= now:
                self._send_frame(self._delay.popleft()[1])

    def _on_event(self, key: selectors.SelectorKey) -> None:
        if key.data == "wake":
            self._wake_r.recv(64)
        elif key.data == "accept":
            assert self._tcp is not None
            conn, address = self._tcp.accept()
            self._add(conn, f"{address[0]}:{address[1]} (direct)")
        elif key.data == "lob":
            assert self._udp is not None
            datagram, address = self._udp.recvfrom(2048)
            self._on_lob(datagram, address[0])
        else:
            self._on_readable(key.data)

    def _on_lob(self, datagram: bytes, source: str) -> None:
        """A classic client's request to be called back: connect to it over TCP (loopback only, once)."""
        try:
            host, port = decode_lob(datagram)
        except VrpnProtocolError as error:
            _log.warning("VRPN server: ignored a datagram from %s: %s", source, error)
            return
        try:
            loopback = ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            _log.warning("VRPN server: %s asked to be called back on %s:%d, not a loopback address: ignored",
                         source, host, port)
            return
        label = f"{host}:{port} (called back)"
        if any(peer.label == label for peer in self._peers.values()):
            return  # the client lobs again every couple of seconds until it is called back
        try:
            conn = socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S)
        except OSError as error:
            _log.warning("VRPN server: cannot call back %s:%d: %s", host, port, error)
            return
        self._add(conn, label)

    def _add(self, conn: socket.socket, label: str) -> None:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(SEND_TIMEOUT_S)
        peer = _Peer(conn, label)
        try:
            conn.sendall(encode_cookie())
        except OSError as error:
            _log.warning("VRPN server: %s: cannot send the cookie: %s", label, error)
            conn.close()
            return
        with self._lock:
            self._peers[conn] = peer
        self._selector.register(conn, selectors.EVENT_READ, peer)
        _log.info("VRPN server: client %s connected", label)

    def _drop(self, peer: _Peer, why: str | None) -> None:
        with self._lock:
            if self._peers.pop(peer.sock, None) is None:
                return
        try:
            self._selector.unregister(peer.sock)
        except (KeyError, ValueError, OSError):
            pass
        try:
            peer.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        peer.sock.close()
        if why is not None:
            _log.info("VRPN server: client %s left: %s", peer.label, why)

    def _on_readable(self, peer: _Peer) -> None:
        try:
            data = peer.sock.recv(65536)
        except OSError as error:
            self._drop(peer, str(error))
            return
        if not data:
            self._drop(peer, "connection closed")
            return
        try:
            messages = peer.decoder.feed(data)
        except VrpnProtocolError as error:
            self._drop(peer, f"not VRPN: {error}")
            return
        out = bytearray()
        if not peer.ready and peer.decoder.cookie is not None:
            peer.ready = True
            out += self._descriptions(peer)
        for message in messages:
            try:
                if peer.names.learn(message):
                    continue
            except VrpnProtocolError as error:
                self._drop(peer, f"bad description: {error}")
                return
            if peer.names.types.get(message.type) == PING:  # a client device pings its server device
                name = peer.names.senders.get(message.sender)
                if name is not None:
                    out += self._describe_new(name, exclude=peer)
                    out += peer.frame(VrpnMessage(self._senders[name], self._types[PONG], *self._now()))
        self._write(peer, bytes(out))

    # Sending.
    def _now(self) -> tuple[int, int]:
        return stamp(time.time_ns() + self._clock_offset_ns)

    def _descriptions(self, peer: _Peer) -> bytes:
        now = time.time_ns() + self._clock_offset_ns
        described = [encode_description(SENDER_DESCRIPTION, i, name, now) for name, i in self._senders.items()]
        described += [encode_description(TYPE_DESCRIPTION, i, name, now) for name, i in self._types.items()]
        return b"".join(peer.frame(message) for message in described)

    def _sender(self, name: str) -> bool:
        """Give ``name`` a sender id if it has none (True: it is new and must be described)."""
        if name in self._senders:
            return False
        self._senders[name] = len(self._senders)
        return True

    def _describe_new(self, name: str, exclude: _Peer | None = None) -> bytes:
        """Register ``name`` if new and describe it to every ready client but ``exclude``; its bytes for
        ``exclude`` (which the caller writes in order with what follows)."""
        if not self._sender(name):
            return b""
        description = encode_description(SENDER_DESCRIPTION, self._senders[name], name,
                                         time.time_ns() + self._clock_offset_ns)
        for peer in list(self._peers.values()):
            if peer.ready and peer is not exclude:
                self._write(peer, peer.frame(description))
        return exclude.frame(description) if exclude is not None and exclude.ready else b""

    def _send_frame(self, frame: CaptureFrame) -> None:
        with self._lock:
            lost = set(self._lost)
        seconds, microseconds = stamp(frame.stamp_ns + self._clock_offset_ns)
        reports = []
        for body in frame.bodies:
            if not body.tracked or body.name in lost:
                continue
            if self._dropout and self._rng.random() < self._dropout:
                self.reports_dropped += 1
                continue
            self._describe_new(body.name)
            pose = TrackerPose(SENSOR, *world_to_motive(body.position, body.quaternion, self._up_axis))
            reports.append(VrpnMessage(self._senders[body.name], self._types[POS_QUAT], seconds, microseconds,
                                   encode_pos_quat(pose)))
        for peer in list(self._peers.values()):
            if peer.ready and reports:
                self._write(peer, b"".join(peer.frame(report) for report in reports))
        self.frames_sent += 1

    def _write(self, peer: _Peer, data: bytes) -> None:
        if not data:
            return
        try:
            peer.sock.sendall(data)
        except OSError as error:
            self._drop(peer, f"cannot send: {error}")
