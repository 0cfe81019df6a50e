"""NatNet packets, both ways, for the bitstream versions 3.0, 3.1, 4.0 and 4.1 (little-endian throughout).

Every packet is a header, uint16 message id and uint16 payload size [bytes], then the payload; one UDP
datagram carries one packet. The payloads:

- CONNECT (0): ``sSender`` (name char[256], application version uint8[4], NatNet version uint8[4]), then
  the connection options ``subscribedDataOnly`` (1 byte) and ``BitstreamVersion`` uint8[4], then one zero
  byte, 270 bytes as the SDK 4.1 samples send. A zero (or absent) bitstream version asks for the server's
  current version. Older clients send "Ping\\0" or nothing: both are accepted.
- SERVERINFO (1): ``sSender`` as above, then (NatNet >= 3) the high-resolution clock frequency uint64
  [ticks/s], the data port uint16, is-multicast uint8, the multicast group uint8[4]: 279 bytes.
- REQUEST (2): a NUL-terminated command ("Bitstream,3.1", "TimelinePlay"); RESPONSE (3): an int32 result
  (4 bytes) or a NUL-terminated string.
- REQUEST_MODELDEF (4), REQUEST_FRAMEOFDATA (6), KEEPALIVE (10), DISCONNECT (9): no payload. The SDK's Python
  samples send them with a payload size of 0 followed by one NUL byte (SDK 4.3
  ``samples/PythonClient/NatNetClient.py:2157-2198``); that form is accepted as an empty payload, and a client
  that announces one NUL byte as its payload (the ``natnet`` package) is accepted too.
- MODELDEF (5): int32 dataset count; per dataset int32 type (MarkerSet 0, RigidBody 1, Skeleton 2, ForcePlate
  3, Device 4, Camera 5, Asset 6), (4.1+) int32 size of that one description [bytes], the description. A rigid
  body: name (NUL-terminated), int32 id, int32 parent id (-1: none), 3 x f32 offset from the parent [m], int32
  marker count, 3 x f32 per marker, int32 active label per marker, (4.0+) a name per marker. A force plate
  (3.0+): int32 id, serial, f32 width and length, 3 x f32 origin, 12 x 12 f32 calibration matrix, 4 x 3 f32
  corners, int32 plate type, int32 channel data type, channel count and names. A device (3.0+): int32 id,
  name, serial, int32 device type, int32 channel data type, channel count and names. A camera (the type exists
  from SDK 4.0): name, 3 x f32 position, 4 x f32 orientation (x, y, z, w). These layouts are read in every
  version (SDK 4.0 ``PacketClient.cpp`` UnpackForcePlateDescription, UnpackDeviceDescription,
  UnpackCameraDescription); an asset (4.1+) is skipped by its size.
- FRAMEOFDATA (7): int32 frame number; marker sets (count; name, count, 3 x f32 each); unlabeled markers
  (count, 3 x f32 each); rigid bodies (count; int32 id, 3 x f32 position, 4 x f32 quaternion x y z w, f32
  mean marker error, int16 params, bit 0 = tracked); skeletons (count; int32 id, count, rigid bodies);
  (4.1+) assets (count; int32 id, rigid bodies, markers); labeled markers (count; int32 id, 3 x f32, f32
  size, int16 params, f32 residual); force plates and devices (count; int32 id, int32 channel count, per
  channel int32 frame count and f32 values); uint32 timecode, uint32 sub-timecode; f64 timestamp [s];
  uint64 camera mid-exposure, data-received and transmit stamps [high-resolution clock ticks]; (4.1+) uint32
  precision timestamp seconds and uint32 fractional seconds (an external clock such as PTP; SDK 4.1
  ``PacketClient.cpp:2874-2884``); int16 params (bit 0 recording, bit 1 tracked models changed, bit 2
  bitstream version changed); int32 end-of-data tag 0. In 4.1 and later every count in the frame is followed
  by an int32 byte size of the list that follows. NatNet 4.0 has no precision timestamp: the SDK 4.0
  ``PacketClient.cpp`` and ``NatNetTypes.h`` have none, the SDK 4.1 ``PacketClient.cpp`` reads it for 4.1
  and later only (the SDK 4.1 Python sample also reads it for 4.0, against its own comment "Version 4.1 and
  later"; the C++ sample is followed here).
- MESSAGESTRING (8): a NUL-terminated string.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum

from protocols.natnet.errors import NatNetProtocolError

COMMAND_PORT = 1510
DATA_PORT = 1511
MAX_NAME = 256
"""Bytes of a fixed-length name (``sSender.szName``)."""
MAX_PAYLOAD = 0xFFFF
TRACKED = 0x01
"""Rigid body params bit 0: tracked in this frame."""
MODELS_CHANGED = 0x02
"""Frame params bit 1: the list of tracked models changed (clients should ask for the model definitions)."""
BITSTREAM_CHANGED = 0x04
"""Frame params bit 2: the bitstream version changed (SDK 4.1 ``PacketClient.cpp:2891``)."""

Version = tuple[int, int, int, int]
SUPPORTED_VERSIONS: tuple[tuple[int, int], ...] = ((3, 0), (3, 1), (4, 0), (4, 1))
"""The (major, minor) bitstream versions this codec reads and writes."""
NO_VERSION: Version = (0, 0, 0, 0)


class MessageId(IntEnum):
    CONNECT = 0
    SERVERINFO = 1
    REQUEST = 2
    RESPONSE = 3
    REQUEST_MODELDEF = 4
    MODELDEF = 5
    REQUEST_FRAMEOFDATA = 6
    FRAMEOFDATA = 7
    MESSAGESTRING = 8
    DISCONNECT = 9
    KEEPALIVE = 10
    UNRECOGNIZED_REQUEST = 100


class DatasetType(IntEnum):
    MARKER_SET = 0
    RIGID_BODY = 1
    SKELETON = 2
    FORCE_PLATE = 3
    DEVICE = 4
    CAMERA = 5
    ASSET = 6


def check_version(version: Sequence[int]) -> Version:
    """``version`` as 4 bytes, if its (major, minor) is supported; else NatNetProtocolError."""
    parts = tuple(int(v) for v in version)
    if len(parts) < 2 or len(parts) > 4 or any(not 0 <= v <= 255 for v in parts):
        raise NatNetProtocolError(f"NatNet version {version!r}: expected 2 to 4 numbers 0-255")
    full = (parts + (0, 0, 0, 0))[:4]
    if full[:2] not in SUPPORTED_VERSIONS:
        supported = ", ".join(f"{a}.{b}" for a, b in SUPPORTED_VERSIONS)
        raise NatNetProtocolError(f"NatNet version {format_version(full)} is not supported (supported: {supported})")
    return (full[0], full[1], full[2], full[3])


def parse_version(text: str, *, supported_only: bool = True) -> Version:
    """"4.1" or "3.1.0.0" as a supported version; NatNetProtocolError otherwise. With ``supported_only`` False
    any version 2 to 4 numbers 0-255 is returned (what a newer server may announce)."""
    try:
        parts = [int(p) for p in text.strip().split(".")]
    except ValueError:
        raise NatNetProtocolError(f"NatNet version {text!r}: expected numbers such as 4.1") from None
    if supported_only:
        return check_version(parts)
    if len(parts) < 2 or len(parts) > 4 or any(not 0 <= v <= 255 for v in parts):
        raise NatNetProtocolError(f"NatNet version {text!r}: expected 2 to 4 numbers 0-255")
    full = (*parts, 0, 0, 0, 0)[:4]
    return (full[0], full[1], full[2], full[3])


def is_supported(version: Sequence[int]) -> bool:
    """Whether this codec reads and writes ``version``'s (major, minor)."""
    return tuple(version[:2]) in SUPPORTED_VERSIONS


def format_version(version: Sequence[int]) -> str:
    return ".".join(str(v) for v in version)


# -- reading and writing ------------------------------------------------------------------------------------

class _Reader:
    """Reads a payload front to back; running out of bytes is a NatNetProtocolError naming ``what``."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data = memoryview(data)
        self.offset = 0
        self.what = what

    def _take(self, size: int, item: str) -> memoryview:
        end = self.offset + size
        if size < 0 or end > len(self.data):
            raise NatNetProtocolError(f"truncated {self.what}: {item} needs {size} bytes at offset {self.offset}, "
                                      f"the payload has {len(self.data)}")
        chunk = self.data[self.offset:end]
        self.offset = end
        return chunk

    def unpack(self, fmt: str, item: str) -> tuple:
        layout = struct.Struct("<" + fmt)
        return layout.unpack(self._take(layout.size, item))

    def count(self, item: str, size_each: int = 1) -> int:
        """An int32 count of items of at least ``size_each`` bytes: negative or beyond the payload is garbage."""
        (n,) = self.unpack("i", f"{item} count")
        if n < 0 or n * size_each > len(self.data) - self.offset:
            raise NatNetProtocolError(f"{self.what}: {item} count {n} at offset {self.offset - 4} does not fit "
                                      f"the {len(self.data)}-byte payload")
        return n

    def cstring(self, item: str) -> str:
        end = bytes(self.data[self.offset:]).find(b"\0")
        if end < 0:
            raise NatNetProtocolError(f"truncated {self.what}: {item} at offset {self.offset} has no NUL terminator")
        raw = bytes(self._take(end + 1, item))[:-1]
        return _decode_text(raw, self.what, item)

    def fixed_string(self, size: int, item: str) -> str:
        raw = bytes(self._take(size, item)).split(b"\0", 1)[0]
        return _decode_text(raw, self.what, item)

    def remaining(self) -> int:
        return len(self.data) - self.offset


def _decode_text(raw: bytes, what: str, item: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise NatNetProtocolError(f"{what}: {item} is not UTF-8 ({error})") from None


def _cstring(text: str, item: str) -> bytes:
    raw = text.encode("utf-8")
    if b"\0" in raw:
        raise NatNetProtocolError(f"{item} {text!r} contains a NUL character")
    return raw + b"\0"


def _fixed_string(text: str, size: int, item: str) -> bytes:
    raw = text.encode("utf-8")
    if b"\0" in raw or len(raw) >= size:
        raise NatNetProtocolError(f"{item} {text!r}: at most {size - 1} UTF-8 bytes without NUL")
    return raw.ljust(size, b"\0")


def _pack(fmt: str, *values: object, item: str) -> bytes:
    try:
        return struct.pack("<" + fmt, *values)
    except (struct.error, OverflowError) as error:
        raise NatNetProtocolError(f"{item}: cannot encode {values!r} ({error})") from None


def _version_bytes(version: Sequence[int], item: str) -> bytes:
    if len(version) != 4:
        raise NatNetProtocolError(f"{item} {version!r}: expected 4 numbers")
    return _pack("4B", *version, item=item)


# -- header -------------------------------------------------------------------------------------------------

def encode_packet(message_id: int, payload: bytes = b"") -> bytes:
    """The packet of ``payload`` under the header (message id, payload size)."""
    if len(payload) > MAX_PAYLOAD:
        raise NatNetProtocolError(f"payload of {len(payload)} bytes exceeds the header's {MAX_PAYLOAD}")
    return _pack("HH", int(message_id), len(payload), item="packet header") + payload


def decode_packet(data: bytes) -> tuple[int, bytes]:
    """(message id, payload) of one datagram; the header's size must match the bytes that follow it, except
    that a size of 0 followed by exactly one NUL byte (the SDK Python samples' empty requests) is an empty
    payload."""
    if len(data) < 4:
        raise NatNetProtocolError(f"truncated packet: {len(data)} bytes, a header has 4")
    message_id, size = struct.unpack_from("<HH", data)
    if size == 0 and bytes(data[4:]) == b"\0":
        return message_id, b""
    if size != len(data) - 4:
        raise NatNetProtocolError(f"packet (message id {message_id}): the header announces a {size}-byte payload, "
                                  f"{len(data) - 4} bytes follow")
    return message_id, bytes(data[4:])


# -- CONNECT / SERVERINFO -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class NatNetSender:
    """``sSender``: the application's name, its version and its NatNet version."""

    name: str
    app_version: Version = NO_VERSION
    natnet_version: Version = NO_VERSION

    def encode(self) -> bytes:
        return (_fixed_string(self.name, MAX_NAME, "application name")
                + _version_bytes(self.app_version, "application version")
                + _version_bytes(self.natnet_version, "NatNet version"))

    @staticmethod
    def read(reader: _Reader) -> NatNetSender:
        name = reader.fixed_string(MAX_NAME, "application name")
        app = reader.unpack("4B", "application version")
        natnet = reader.unpack("4B", "NatNet version")
        return NatNetSender(name, app, natnet)


SENDER_SIZE = MAX_NAME + 8


@dataclass(frozen=True)
class ConnectRequest:
    """A client's CONNECT: ``bitstream_version`` the version it asks for (NO_VERSION: the server's)."""

    sender: NatNetSender = NatNetSender("Ping")
    subscribed_data_only: bool = False
    bitstream_version: Version = NO_VERSION


def encode_connect(request: ConnectRequest = ConnectRequest()) -> bytes:
    """CONNECT with the sender block and connection options (270-byte payload)."""
    payload = (request.sender.encode() + _pack("?", request.subscribed_data_only, item="subscribedDataOnly")
               + _version_bytes(request.bitstream_version, "bitstream version") + b"\0")
    return encode_packet(MessageId.CONNECT, payload)


def decode_connect(payload: bytes) -> ConnectRequest:
    """A CONNECT payload: the full SDK 4.x layout, a bare sender block, "Ping\\0" or nothing."""
    if len(payload) < SENDER_SIZE:  # NatNet 2.x/3.x style: at most a name
        name = payload.split(b"\0", 1)[0]
        return ConnectRequest(NatNetSender(_decode_text(name, "CONNECT", "name")))
    reader = _Reader(payload, "CONNECT")
    sender = NatNetSender.read(reader)
    if reader.remaining() < 5:
        return ConnectRequest(sender)
    (subscribed,) = reader.unpack("B", "subscribedDataOnly")
    version = reader.unpack("4B", "bitstream version")
    return ConnectRequest(sender, bool(subscribed), version)


@dataclass(frozen=True)
class ServerInfo:
    """SERVERINFO (``sSender_Server``): who the server is, the version it streams to this client, its clock."""

    sender: NatNetSender
    clock_frequency_hz: int = 10_000_000
    data_port: int = DATA_PORT
    multicast: bool = False
    multicast_address: tuple[int, int, int, int] = (0, 0, 0, 0)


def encode_server_info(info: ServerInfo) -> bytes:
    payload = (info.sender.encode()
               + _pack("QH?4B", info.clock_frequency_hz, info.data_port, info.multicast, *info.multicast_address,
                       item="server connection info"))
    return encode_packet(MessageId.SERVERINFO, payload)


def decode_server_info(payload: bytes) -> ServerInfo:
    reader = _Reader(payload, "SERVERINFO")
    sender = NatNetSender.read(reader)
    if sender.natnet_version[0] < 3 and reader.remaining() == 0:
        return ServerInfo(sender, clock_frequency_hz=0)
    frequency, port, multicast, *group = reader.unpack("QH?4B", "server connection info")
    return ServerInfo(sender, frequency, port, bool(multicast), (group[0], group[1], group[2], group[3]))


# -- REQUEST / RESPONSE / MESSAGESTRING / empty requests ----------------------------------------------------

def encode_request(command: str) -> bytes:
    return encode_packet(MessageId.REQUEST, _cstring(command, "request"))


def encode_string_packet(message_id: int, text: str) -> bytes:
    """A packet whose payload is one NUL-terminated string (REQUEST, RESPONSE, MESSAGESTRING)."""
    return encode_packet(message_id, _cstring(text, "string"))


def decode_string(payload: bytes, what: str = "string") -> str:
    """A NUL-terminated string payload (a missing terminator is accepted at the end of the payload)."""
    return _decode_text(payload.split(b"\0", 1)[0], what, "text")


def encode_message_string(text: str) -> bytes:
    return encode_string_packet(MessageId.MESSAGESTRING, text)


def encode_response(result: int | str) -> bytes:
    """RESPONSE: an int32 result code, or a string."""
    if isinstance(result, str):
        return encode_string_packet(MessageId.RESPONSE, result)
    return encode_packet(MessageId.RESPONSE, _pack("i", result, item="response code"))


def decode_response(payload: bytes) -> int | str:
    """RESPONSE: a 4-byte payload is an int32 code, anything else a string."""
    if len(payload) == 4:
        return int(struct.unpack("<i", payload)[0])
    return decode_string(payload, "RESPONSE")


def encode_empty(message_id: int) -> bytes:
    """A request without payload: REQUEST_MODELDEF, REQUEST_FRAMEOFDATA, KEEPALIVE, DISCONNECT."""
    return encode_packet(message_id)


# -- model definitions --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MarkerDescription:
    position: tuple[float, float, float]
    active_label: int = 0
    name: str = ""


@dataclass(frozen=True)
class RigidBodyDescription:
    name: str
    body_id: int
    parent_id: int = -1
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    markers: tuple[MarkerDescription, ...] = ()


@dataclass(frozen=True)
class CameraDescription:
    """A camera: its name, position [m] and orientation (x, y, z, w) in the capture system's frame."""

    name: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class ForcePlateDescription:
    """A force plate: ``calibration`` the 12 x 12 matrix row by row, ``corners`` 4 x 3 values [m]."""

    plate_id: int
    serial: str
    width: float = 0.0
    length: float = 0.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    calibration: tuple[float, ...] = (0.0,) * 144
    corners: tuple[float, ...] = (0.0,) * 12
    plate_type: int = 0
    channel_data_type: int = 0
    channel_names: tuple[str, ...] = ()


@dataclass(frozen=True)
class DeviceDescription:
    """A peripheral device (e.g. an analog input board) and its channels."""

    device_id: int
    name: str
    serial: str = ""
    device_type: int = 0
    channel_data_type: int = 0
    channel_names: tuple[str, ...] = ()


Description = RigidBodyDescription | CameraDescription | ForcePlateDescription | DeviceDescription


@dataclass(frozen=True)
class ModelDefinitions:
    """MODELDEF: the rigid bodies, marker sets, cameras, force plates and devices; skeletons are read past (their
    bones are rigid bodies), and other datasets (assets) are skipped by size and counted in ``skipped`` by type."""

    rigid_bodies: tuple[RigidBodyDescription, ...]
    marker_sets: tuple[tuple[str, tuple[str, ...]], ...] = ()
    skipped: tuple[int, ...] = ()
    cameras: tuple[CameraDescription, ...] = ()
    force_plates: tuple[ForcePlateDescription, ...] = ()
    devices: tuple[DeviceDescription, ...] = ()


def _encode_rigid_body_description(body: RigidBodyDescription, version: Version) -> bytes:
    item = f"rigid body description {body.name!r}"
    out = [_cstring(body.name, "rigid body name"), _pack("ii3f", body.body_id, body.parent_id, *body.offset, item=item),
           _pack("i", len(body.markers), item=item)]
    out += [_pack("3f", *m.position, item=item) for m in body.markers]
    out += [_pack("i", m.active_label, item=item) for m in body.markers]
    if version[0] >= 4:
        out += [_cstring(m.name, "marker name") for m in body.markers]
    return b"".join(out)


def _read_rigid_body_description(reader: _Reader, version: Version) -> RigidBodyDescription:
    name = reader.cstring("rigid body name")
    body_id, parent_id, *offset = reader.unpack("ii3f", "rigid body description")
    n = reader.count("rigid body marker", 16)
    positions = [reader.unpack("3f", "marker position") for _ in range(n)]
    labels = [reader.unpack("i", "marker active label")[0] for _ in range(n)]
    names = [reader.cstring("marker name") for _ in range(n)] if version[0] >= 4 else [""] * n
    markers = tuple(MarkerDescription((p[0], p[1], p[2]), label, marker_name)
                    for p, label, marker_name in zip(positions, labels, names, strict=True))
    return RigidBodyDescription(name, body_id, parent_id, (offset[0], offset[1], offset[2]), markers)


def _names(names: Sequence[str], item: str) -> bytes:
    return _pack("i", len(names), item=item) + b"".join(_cstring(n, item) for n in names)


def _read_names(reader: _Reader, item: str) -> tuple[str, ...]:
    return tuple(reader.cstring(item) for _ in range(reader.count(item, 1)))


def _encode_description(description: Description, version: Version) -> tuple[int, bytes]:
    """(dataset type, bytes) of one description."""
    if isinstance(description, RigidBodyDescription):
        return DatasetType.RIGID_BODY, _encode_rigid_body_description(description, version)
    if isinstance(description, CameraDescription):
        item = f"camera description {description.name!r}"
        return DatasetType.CAMERA, (_cstring(description.name, "camera name")
                                    + _pack("3f4f", *description.position, *description.orientation, item=item))
    if isinstance(description, ForcePlateDescription):
        item = f"force plate description {description.plate_id}"
        if len(description.calibration) != 144 or len(description.corners) != 12:
            raise NatNetProtocolError(f"{item}: the calibration needs 144 values and the corners 12")
        return DatasetType.FORCE_PLATE, (
            _pack("i", description.plate_id, item=item) + _cstring(description.serial, "force plate serial")
            + _pack("2f3f144f12fii", description.width, description.length, *description.origin,
                    *description.calibration, *description.corners, description.plate_type,
                    description.channel_data_type, item=item)
            + _names(description.channel_names, "force plate channel name"))
    item = f"device description {description.device_id}"
    return DatasetType.DEVICE, (
        _pack("i", description.device_id, item=item) + _cstring(description.name, "device name")
        + _cstring(description.serial, "device serial")
        + _pack("ii", description.device_type, description.channel_data_type, item=item)
        + _names(description.channel_names, "device channel name"))


def _read_force_plate_description(reader: _Reader) -> ForcePlateDescription:
    (plate_id,) = reader.unpack("i", "force plate id")
    serial = reader.cstring("force plate serial")
    values = reader.unpack("2f3f144f12fii", "force plate description")
    return ForcePlateDescription(plate_id, serial, values[0], values[1], (values[2], values[3], values[4]),
                                 tuple(values[5:149]), tuple(values[149:161]), values[161], values[162],
                                 _read_names(reader, "force plate channel name"))


def _read_device_description(reader: _Reader) -> DeviceDescription:
    (device_id,) = reader.unpack("i", "device id")
    name = reader.cstring("device name")
    serial = reader.cstring("device serial")
    device_type, channel_data_type = reader.unpack("ii", "device description")
    return DeviceDescription(device_id, name, serial, device_type, channel_data_type,
                             _read_names(reader, "device channel name"))


def _read_camera_description(reader: _Reader) -> CameraDescription:
    name = reader.cstring("camera name")
    x, y, z, qx, qy, qz, qw = reader.unpack("3f4f", "camera description")
    return CameraDescription(name, (x, y, z), (qx, qy, qz, qw))


def encode_model_definitions(descriptions: Sequence[Description], version: Sequence[int]) -> bytes:
    """MODELDEF with one dataset per description (rigid bodies, cameras, force plates, devices), in order, in
    ``version``'s layout."""
    v = check_version(version)
    out = [_pack("i", len(descriptions), item="dataset count")]
    for description in descriptions:
        kind, data = _encode_description(description, v)
        out.append(_pack("i", kind, item="dataset type"))
        if v >= (4, 1, 0, 0):
            out.append(_pack("i", len(data), item="dataset size"))
        out.append(data)
    return encode_packet(MessageId.MODELDEF, b"".join(out))


def decode_model_definitions(payload: bytes, version: Sequence[int]) -> ModelDefinitions:
    """MODELDEF in ``version``'s layout: rigid bodies, marker sets, skeletons (their bones are rigid bodies),
    cameras, force plates and devices in every version; other dataset types are skipped by their size in 4.1,
    and cannot be read past before 4.1 (an error)."""
    v = check_version(version)
    reader = _Reader(payload, "MODELDEF")
    bodies: list[RigidBodyDescription] = []
    marker_sets: list[tuple[str, tuple[str, ...]]] = []
    cameras: list[CameraDescription] = []
    force_plates: list[ForcePlateDescription] = []
    devices: list[DeviceDescription] = []
    skipped: list[int] = []
    for _ in range(reader.count("dataset", 4)):
        (kind,) = reader.unpack("i", "dataset type")
        size = reader.unpack("i", "dataset size")[0] if v >= (4, 1, 0, 0) else None
        start = reader.offset
        if kind == DatasetType.RIGID_BODY:
            bodies.append(_read_rigid_body_description(reader, v))
        elif kind == DatasetType.MARKER_SET:
            name = reader.cstring("marker set name")
            marker_sets.append((name, _read_names(reader, "marker name")))
        elif kind == DatasetType.SKELETON:
            reader.cstring("skeleton name")
            reader.unpack("i", "skeleton id")
            for _ in range(reader.count("skeleton bone", 25)):
                _read_rigid_body_description(reader, v)
        elif kind == DatasetType.CAMERA:
            cameras.append(_read_camera_description(reader))
        elif kind == DatasetType.FORCE_PLATE:
            force_plates.append(_read_force_plate_description(reader))
        elif kind == DatasetType.DEVICE:
            devices.append(_read_device_description(reader))
        elif size is not None:
            reader._take(size, f"dataset of type {kind}")
            skipped.append(kind)
        else:
            raise NatNetProtocolError(f"MODELDEF: dataset type {kind} at offset {start - 4} is not supported "
                                      f"in NatNet {format_version(v)} (no dataset sizes before 4.1)")
        if size is not None and reader.offset - start != size:
            raise NatNetProtocolError(f"MODELDEF: dataset of type {kind} at offset {start} announces {size} bytes, "
                                      f"holds {reader.offset - start}")
    return ModelDefinitions(tuple(bodies), tuple(marker_sets), tuple(skipped), tuple(cameras), tuple(force_plates),
                            tuple(devices))


# -- frame of data ------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RigidBodyData:
    """One rigid body in a frame, in the capture system's frame: position [m], quaternion (x, y, z, w)."""

    body_id: int
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]
    mean_error: float = 0.0
    params: int = TRACKED

    @property
    def tracked(self) -> bool:
        return bool(self.params & TRACKED)


@dataclass(frozen=True)
class FrameOfData:
    """FRAMEOFDATA. Stamps: ``timestamp_s`` the server's software clock [s]; the camera mid-exposure, data
    received and transmit stamps in ticks of the server's high-resolution clock (SERVERINFO's frequency);
    (4.1+) ``precision_timestamp_s`` and ``precision_timestamp_fraction``, an external precision clock's
    seconds and fraction (the SDK does not state the fraction's unit; 0 when Motive has no such clock)."""

    frame_number: int
    rigid_bodies: tuple[RigidBodyData, ...] = ()
    timestamp_s: float = 0.0
    camera_mid_exposure_ticks: int = 0
    data_received_ticks: int = 0
    transmit_ticks: int = 0
    timecode: int = 0
    timecode_sub: int = 0
    params: int = 0
    marker_sets: tuple[tuple[str, tuple[tuple[float, float, float], ...]], ...] = ()
    unlabeled_markers: tuple[tuple[float, float, float], ...] = ()
    skeletons: tuple[tuple[int, tuple[RigidBodyData, ...]], ...] = field(default=())
    precision_timestamp_s: int = 0
    precision_timestamp_fraction: int = 0


_RIGID_BODY = "i3f4ffh"
_RIGID_BODY_SIZE = struct.calcsize("<" + _RIGID_BODY)


def _encode_rigid_body(body: RigidBodyData) -> bytes:
    return _pack(_RIGID_BODY, body.body_id, *body.position, *body.quaternion, body.mean_error, body.params,
                 item=f"rigid body {body.body_id}")


def _read_rigid_body(reader: _Reader) -> RigidBodyData:
    body_id, x, y, z, qx, qy, qz, qw, error, params = reader.unpack(_RIGID_BODY, "rigid body")
    return RigidBodyData(body_id, (x, y, z), (qx, qy, qz, qw), error, params)


def encode_frame(frame: FrameOfData, version: Sequence[int]) -> bytes:
    """FRAMEOFDATA in ``version``'s layout (marker sets, unlabeled markers, rigid bodies and skeletons as given;
    no assets, labeled markers, force plates or devices)."""
    v = check_version(version)
    sizes = v >= (4, 1, 0, 0)

    def dataset(count: int, data: bytes) -> bytes:
        return _pack("i", count, item="count") + (_pack("i", len(data), item="dataset size") if sizes else b"") + data

    marker_sets = b"".join(_cstring(name, "marker set name") + _pack("i", len(points), item="marker count")
                           + b"".join(_pack("3f", *p, item="marker") for p in points)
                           for name, points in frame.marker_sets)
    unlabeled = b"".join(_pack("3f", *p, item="marker") for p in frame.unlabeled_markers)
    bodies = b"".join(_encode_rigid_body(b) for b in frame.rigid_bodies)
    skeletons = b"".join(_pack("ii", skeleton_id, len(bones), item="skeleton")
                         + b"".join(_encode_rigid_body(b) for b in bones) for skeleton_id, bones in frame.skeletons)
    parts = [_pack("i", frame.frame_number, item="frame number"),
             dataset(len(frame.marker_sets), marker_sets),
             dataset(len(frame.unlabeled_markers), unlabeled),
             dataset(len(frame.rigid_bodies), bodies),
             dataset(len(frame.skeletons), skeletons)]
    if sizes:
        parts.append(dataset(0, b""))  # assets
    parts += [dataset(0, b""), dataset(0, b""), dataset(0, b"")]  # labeled markers, force plates, devices
    parts.append(_pack("IIdQQQ", frame.timecode, frame.timecode_sub, frame.timestamp_s,
                       frame.camera_mid_exposure_ticks, frame.data_received_ticks, frame.transmit_ticks,
                       item="frame suffix"))
    if sizes:
        parts.append(_pack("II", frame.precision_timestamp_s, frame.precision_timestamp_fraction,
                           item="precision timestamp"))
    parts.append(_pack("hi", frame.params, 0, item="frame params"))
    return encode_packet(MessageId.FRAMEOFDATA, b"".join(parts))


def decode_frame(payload: bytes, version: Sequence[int]) -> FrameOfData:
    """FRAMEOFDATA in ``version``'s layout; assets, labeled markers, force plates and devices are read past."""
    v = check_version(version)
    sizes = v >= (4, 1, 0, 0)
    reader = _Reader(payload, f"FRAMEOFDATA (NatNet {format_version(v)})")

    def begin(item: str, size_each: int) -> tuple[int, int | None, int]:
        n = reader.count(item, size_each)
        size = reader.unpack("i", f"{item} size")[0] if sizes else None
        return n, size, reader.offset

    def end(item: str, size: int | None, start: int) -> None:
        if size is not None and reader.offset - start != size:
            raise NatNetProtocolError(f"{reader.what}: the {item} announce {size} bytes, hold {reader.offset - start}")

    def channels() -> None:
        reader.unpack("i", "id")
        for _ in range(reader.count("channel", 4)):
            reader._take(4 * reader.count("channel value", 4), "channel values")

    (number,) = reader.unpack("i", "frame number")
    n, size, start = begin("marker sets", 5)
    marker_sets = []
    for _ in range(n):
        name = reader.cstring("marker set name")
        marker_sets.append((name, tuple(reader.unpack("3f", "marker") for _ in range(reader.count("marker", 12)))))
    end("marker sets", size, start)
    n, size, start = begin("unlabeled markers", 12)
    unlabeled = tuple(reader.unpack("3f", "unlabeled marker") for _ in range(n))
    end("unlabeled markers", size, start)
    n, size, start = begin("rigid bodies", _RIGID_BODY_SIZE)
    bodies = tuple(_read_rigid_body(reader) for _ in range(n))
    end("rigid bodies", size, start)
    n, size, start = begin("skeletons", 8)
    skeletons = []
    for _ in range(n):
        (skeleton_id,) = reader.unpack("i", "skeleton id")
        skeletons.append((skeleton_id, tuple(_read_rigid_body(reader)
                                             for _ in range(reader.count("skeleton bone", _RIGID_BODY_SIZE)))))
    end("skeletons", size, start)
    if sizes:
        n, size, start = begin("assets", 12)
        for _ in range(n):
            reader.unpack("i", "asset id")
            reader._take(_RIGID_BODY_SIZE * reader.count("asset rigid body", _RIGID_BODY_SIZE), "asset rigid bodies")
            reader._take(26 * reader.count("asset marker", 26), "asset markers")
        end("assets", size, start)
    n, size, start = begin("labeled markers", 26)
    reader._take(26 * n, "labeled markers")
    end("labeled markers", size, start)
    for item in ("force plates", "devices"):
        n, size, start = begin(item, 8)
        for _ in range(n):
            channels()
        end(item, size, start)
    timecode, timecode_sub, timestamp, mid, received, transmit = reader.unpack("IIdQQQ", "frame suffix")
    precision = reader.unpack("II", "precision timestamp") if sizes else (0, 0)
    (params,) = reader.unpack("h", "frame params")
    if reader.remaining() >= 4:
        reader.unpack("i", "end-of-data tag")
    return FrameOfData(number, bodies, timestamp, mid, received, transmit, timecode, timecode_sub, params,
                       tuple(marker_sets), unlabeled, tuple(skeletons), precision[0], precision[1])
