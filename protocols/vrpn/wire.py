"""VRPN on the wire: the cookie, the framed message, the system messages, the tracker report, a stream decoder.

Everything is big-endian. A connection starts with a 24-byte cookie each way: the 16-character magic
``vrpn: ver. 07.38``, two spaces, the remote-log-mode digit (0 none, 1 incoming, 2 outgoing, 3 both) and NUL
padding. Only the major version (through the last period) must match; a different minor version is accepted.

Then framed messages. The header is 5 x int32, length, seconds, microseconds, sender id, type id, followed by a
sequence number (uint32) that fills the header up to 24 bytes, the 8-byte alignment (receivers ignore it). The
length field counts the 24-byte header plus the *unpadded* body; the body is padded with NULs to a multiple of 8.
Sender and type ids are each side's own: a side announces its names with a sender description (type id -1)
and a type description (type id -2) whose sender-id field is the id described, the body an int32 name length
(NUL included) and the name with its NUL. The time is the sender's wall clock (``struct timeval``).

The classic client (a name without ``tcp://``) connects by lobbing a UDP datagram to the server's port,
``"<client ip> <client tcp port>"`` NUL-terminated, and the server connects back over TCP to that port; a
``tcp://`` client, and any client of a server that accepts on its TCP listen port, connects directly. Facts from
vrpn/vrpn (vrpn_Connection.C: write_vrpn_cookie, check_vrpn_cookie, marshall_message, pack_sender_description,
vrpn_udp_request_lob_packet; vrpn_Tracker.C: encode_to; vrpn_BaseClass.C) and vrpn/vrpn-rs Protocol.md.
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass

from protocols.vrpn.errors import VrpnProtocolError

DEFAULT_PORT = 3883
"""vrpn_DEFAULT_LISTEN_PORT_NO: the server's TCP listen port and UDP lob port."""
ALIGN = 8
"""vrpn_ALIGN: headers and bodies are padded to multiples of this many bytes."""
MAGIC = b"vrpn: ver. 07.38"
"""vrpn_MAGIC of VRPN 07.38, 16 bytes (vrpn_MAGICLEN)."""
COOKIE_SIZE = 24
"""vrpn_cookie_size(): the magic, two spaces, the log-mode digit, NUL padding."""
HEADER_SIZE = 24
"""5 x int32 (length, seconds, microseconds, sender, type) and the uint32 sequence number in the padding."""
NAME_LENGTH = 100
"""vrpn_CNAME_LENGTH: the longest sender or type name, its NUL included."""
MAX_MESSAGE = 64000
"""vrpn_CONNECTION_TCP_BUFLEN: no VRPN message is longer [bytes] (a longer length field is garbage)."""

SENDER_DESCRIPTION = -1
TYPE_DESCRIPTION = -2
UDP_DESCRIPTION = -3
"""The client's UDP port for low-latency messages: the port in the sender field, its IP (NUL-terminated) the body."""
LOG_DESCRIPTION = -4
DISCONNECT_MESSAGE = -5
SYSTEM_TYPES = (SENDER_DESCRIPTION, TYPE_DESCRIPTION, UDP_DESCRIPTION, LOG_DESCRIPTION, DISCONNECT_MESSAGE)
"""The negative type ids of the connection's own messages; they need no type description."""

CONTROL_SENDER = "VRPN Control"
"""vrpn_CONTROL: the connection's own sender name (clients such as libmotioncapture skip it)."""
CONNECTION_TYPES = ("VRPN_Connection_Got_First_Connection", "VRPN_Connection_Got_Connection",
                    "VRPN_Connection_Dropped_Connection", "VRPN_Connection_Dropped_Last_Connection")
"""The connection events: registered and described like any type, but only ever dispatched locally."""
PING = "vrpn_Base ping_message"
"""A client device pings its server device (same sender name, empty body) once a second until it hears a pong."""
PONG = "vrpn_Base pong_message"
POS_QUAT = "vrpn_Tracker Pos_Quat"
"""The tracker report: int32 sensor, int32 alignment, 3 x f64 position, 4 x f64 quaternion (x, y, z, w)."""

_HEADER = struct.Struct(">IIIiiI")
_POS_QUAT = struct.Struct(">ii3d4d")
_INT32 = struct.Struct(">i")
_COOKIE = re.compile(rb"vrpn: ver\. (\d\d)\.(\d\d)  ([0-3])")


def padded(length: int) -> int:
    """``length`` rounded up to a multiple of :data:`ALIGN`."""
    return -(-length // ALIGN) * ALIGN


@dataclass(frozen=True)
class Cookie:
    """A peer's cookie: its VRPN version and the remote-logging mode it asks of us (0: none)."""

    major: int
    minor: int
    log_mode: int = 0


def encode_cookie(log_mode: int = 0) -> bytes:
    """Our 24-byte cookie (VRPN 07.38), asking the peer for remote-logging ``log_mode`` (0..3; 0: none)."""
    if log_mode not in (0, 1, 2, 3):
        raise VrpnProtocolError(f"cookie: log mode {log_mode!r}: expected 0, 1, 2 or 3")
    return (MAGIC + b"  " + str(log_mode).encode()).ljust(COOKIE_SIZE, b"\0")


def decode_cookie(data: bytes) -> Cookie:
    """A peer's 24-byte cookie; VrpnProtocolError unless it is VRPN with our major version (07)."""
    if len(data) != COOKIE_SIZE:
        raise VrpnProtocolError(f"cookie: {len(data)} bytes, expected {COOKIE_SIZE}")
    match = _COOKIE.match(data)
    if match is None:
        raise VrpnProtocolError(f"cookie: {bytes(data)!r} is not a VRPN cookie ('vrpn: ver. MM.mm  L')")
    major, minor, log_mode = (int(group) for group in match.groups())
    if major != int(MAGIC[11:13]):
        raise VrpnProtocolError(f"cookie: VRPN major version {major:02d}, this side speaks {MAGIC.decode()}")
    return Cookie(major, minor, log_mode)


@dataclass(frozen=True)
class VrpnMessage:
    """One framed message: ``sender`` and ``type`` are the sending side's ids (negative types: system messages),
    ``seconds`` and ``microseconds`` the sender's wall clock when it was made, ``payload`` the unpadded body."""

    sender: int
    type: int
    seconds: int
    microseconds: int
    payload: bytes = b""
    sequence: int = 0

    @property
    def time_ns(self) -> int:
        """The message's time [ns since the sender's epoch]."""
        return self.seconds * 1_000_000_000 + self.microseconds * 1000


def stamp(time_ns: int) -> tuple[int, int]:
    """``time_ns`` [ns] as the header's (seconds, microseconds)."""
    if time_ns < 0:
        raise VrpnProtocolError(f"time {time_ns} ns: VRPN times are not negative")
    seconds, nanoseconds = divmod(time_ns, 1_000_000_000)
    return seconds, nanoseconds // 1000


def encode_message(message: VrpnMessage) -> bytes:
    """``message`` framed: the 24-byte header, the body, NULs up to a multiple of 8."""
    length = HEADER_SIZE + len(message.payload)
    if length > MAX_MESSAGE:
        raise VrpnProtocolError(f"message of {length} bytes: VRPN messages are at most {MAX_MESSAGE}")
    if not 0 <= message.microseconds < 1_000_000 or not 0 <= message.seconds < 2**32:
        raise VrpnProtocolError(f"time {message.seconds} s {message.microseconds} us: out of range")
    try:
        header = _HEADER.pack(length, message.seconds, message.microseconds, message.sender, message.type,
                              message.sequence)
    except struct.error as error:
        raise VrpnProtocolError(f"message header: {error}") from error
    return header + message.payload + b"\0" * (padded(len(message.payload)) - len(message.payload))


def encode_description(kind: int, which: int, name: str, time_ns: int = 0) -> VrpnMessage:
    """The description (``kind``: SENDER_DESCRIPTION or TYPE_DESCRIPTION) of our sender or type ``which``."""
    if kind not in (SENDER_DESCRIPTION, TYPE_DESCRIPTION):
        raise VrpnProtocolError(f"description kind {kind}: expected {SENDER_DESCRIPTION} or {TYPE_DESCRIPTION}")
    raw = name.encode() + b"\0"
    if len(raw) > NAME_LENGTH or len(raw) == 1 or b"\0" in raw[:-1]:
        raise VrpnProtocolError(f"name {name!r}: expected 1 to {NAME_LENGTH - 1} bytes without NUL")
    return VrpnMessage(which, kind, *stamp(time_ns), _INT32.pack(len(raw)) + raw)


def decode_description(payload: bytes) -> str:
    """The name a sender or type description carries."""
    if len(payload) < _INT32.size + 1:
        raise VrpnProtocolError(f"description of {len(payload)} bytes: too short for a name")
    (length,) = _INT32.unpack_from(payload)
    if not 1 < length <= min(NAME_LENGTH, len(payload) - _INT32.size):
        raise VrpnProtocolError(f"description: name length {length} does not fit its {len(payload)}-byte body")
    raw = payload[_INT32.size:_INT32.size + length - 1]
    if b"\0" in raw:
        raise VrpnProtocolError(f"description: name {raw!r} holds a NUL")
    try:
        return raw.decode()
    except UnicodeDecodeError as error:
        raise VrpnProtocolError(f"description: name {raw!r} is not UTF-8") from error


def encode_lob(host: str, port: int) -> bytes:
    """The classic client's UDP connection request: "call me back on TCP ``host``:``port``"."""
    if not 0 < port < 65536 or not host or " " in host:
        raise VrpnProtocolError(f"lob: {host!r} port {port!r}: expected an address without spaces, port 1..65535")
    return f"{host} {port}".encode() + b"\0"


def decode_lob(datagram: bytes) -> tuple[str, int]:
    """The (host, TCP port) a UDP connection request asks the server to connect back to."""
    text = datagram.split(b"\0", 1)[0]
    try:
        host, port_text = text.decode("ascii").split(" ")
        port = int(port_text)
    except (UnicodeDecodeError, ValueError) as error:
        raise VrpnProtocolError(f"lob: {datagram[:60]!r} is not '<host> <port>'") from error
    if not host or not 0 < port < 65536:
        raise VrpnProtocolError(f"lob: {datagram[:60]!r}: no host, or port out of 1..65535")
    return host, port


@dataclass(frozen=True)
class TrackerPose:
    """A Pos_Quat report: ``sensor`` (0 for a Vicon/Motive rigid body), ``position`` [m], ``quaternion`` (x, y,
    z, w)."""

    sensor: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]


def encode_pos_quat(pose: TrackerPose) -> bytes:
    """The 64-byte Pos_Quat body (VRPN fills the alignment word with the sensor again; so do we)."""
    values = (*pose.position, *pose.quaternion)
    if len(pose.position) != 3 or len(pose.quaternion) != 4 or not all(math.isfinite(v) for v in values):
        raise VrpnProtocolError(f"Pos_Quat: {pose}: expected 3 + 4 finite values")
    try:
        return _POS_QUAT.pack(pose.sensor, pose.sensor, *values)
    except struct.error as error:
        raise VrpnProtocolError(f"Pos_Quat: {error}") from error


def decode_pos_quat(payload: bytes) -> TrackerPose:
    """A Pos_Quat body (its alignment word ignored); VrpnProtocolError if short, long or not finite."""
    if len(payload) != _POS_QUAT.size:
        raise VrpnProtocolError(f"Pos_Quat body of {len(payload)} bytes, expected {_POS_QUAT.size}")
    sensor, _, px, py, pz, qx, qy, qz, qw = _POS_QUAT.unpack(payload)
    if not all(math.isfinite(v) for v in (px, py, pz, qx, qy, qz, qw)):
        raise VrpnProtocolError("Pos_Quat: a position or quaternion value is NaN or infinite")
    return TrackerPose(sensor, (px, py, pz), (qx, qy, qz, qw))


class NameTable:
    """The peer's sender and type names by its ids, learnt from its descriptions."""

    def __init__(self) -> None:
        self.senders: dict[int, str] = {}
        self.types: dict[int, str] = {}

    def learn(self, message: VrpnMessage) -> bool:
        """Record ``message`` if it is a description (True), else leave it (False)."""
        if message.type == SENDER_DESCRIPTION:
            self.senders[message.sender] = decode_description(message.payload)
        elif message.type == TYPE_DESCRIPTION:
            self.types[message.sender] = decode_description(message.payload)
        else:
            return False
        return True


class VrpnDecoder:
    """Bytes of one TCP stream in, messages out: the peer's cookie first (if ``cookie``), then framed messages.

    :meth:`feed` keeps a partial message until the rest arrives; garbage raises VrpnProtocolError (a stream
    has no resynchronisation point: the connection must be dropped).
    """

    def __init__(self, *, cookie: bool = True) -> None:
        self._buffer = bytearray()
        self.cookie: Cookie | None = None
        self._awaiting_cookie = cookie

    def feed(self, data: bytes) -> list[VrpnMessage]:
        """The messages ``data`` completes, in order (the cookie, once complete, is in :attr:`cookie`)."""
        self._buffer += data
        messages: list[VrpnMessage] = []
        if self._awaiting_cookie:
            if len(self._buffer) < COOKIE_SIZE:
                if not b"vrpn: ver. ".startswith(bytes(self._buffer[:11])):
                    raise VrpnProtocolError(f"cookie: {bytes(self._buffer[:24])!r} is not VRPN")
                return messages
            self.cookie = decode_cookie(bytes(self._buffer[:COOKIE_SIZE]))
            del self._buffer[:COOKIE_SIZE]
            self._awaiting_cookie = False
        while len(self._buffer) >= HEADER_SIZE:
            length, seconds, microseconds, sender, kind, sequence = _HEADER.unpack_from(self._buffer)
            if not HEADER_SIZE <= length <= MAX_MESSAGE:
                raise VrpnProtocolError(f"message length {length}: expected {HEADER_SIZE} to {MAX_MESSAGE}"
                                        " (header and body)")
            if microseconds >= 1_000_000:
                raise VrpnProtocolError(f"message time: {microseconds} microseconds is not below 1 s")
            body = length - HEADER_SIZE
            end = HEADER_SIZE + padded(body)
            if len(self._buffer) < end:
                break
            payload = bytes(self._buffer[HEADER_SIZE:HEADER_SIZE + body])
            del self._buffer[:end]
            messages.append(VrpnMessage(sender, kind, seconds, microseconds, payload, sequence))
        return messages

    @property
    def pending(self) -> int:
        """Bytes held back: the start of a message not yet complete."""
        return len(self._buffer)
