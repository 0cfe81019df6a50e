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
from dataclasses import dataclass

from protocols.natnet.frames import FrameOfData, RigidBodyData, decode_frame, encode_frame
from protocols.natnet.models import (
    CameraDescription,
    Description,
    DeviceDescription,
    ForcePlateDescription,
    MarkerDescription,
    ModelDefinitions,
    RigidBodyDescription,
    decode_model_definitions,
    encode_model_definitions,
)
from protocols.natnet.wire import (
    BITSTREAM_CHANGED,
    COMMAND_PORT,
    DATA_PORT,
    MAX_NAME,
    MAX_PAYLOAD,
    MODELS_CHANGED,
    NO_VERSION,
    SUPPORTED_VERSIONS,
    TRACKED,
    DatasetType,
    MessageId,
    PayloadReader,
    Version,
    check_version,
    decode_packet,
    decode_text,
    encode_cstring,
    encode_fixed_string,
    encode_packet,
    format_version,
    is_supported,
    pack,
    parse_version,
    version_bytes,
)

# -- CONNECT / SERVERINFO -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class NatNetSender:
    """``sSender``: the application's name, its version and its NatNet version."""

    name: str
    app_version: Version = NO_VERSION
    natnet_version: Version = NO_VERSION

    def encode(self) -> bytes:
        return (encode_fixed_string(self.name, MAX_NAME, "application name")
                + version_bytes(self.app_version, "application version")
                + version_bytes(self.natnet_version, "NatNet version"))

    @staticmethod
    def read(reader: PayloadReader) -> NatNetSender:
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
    payload = (request.sender.encode() + pack("?", request.subscribed_data_only, item="subscribedDataOnly")
               + version_bytes(request.bitstream_version, "bitstream version") + b"\0")
    return encode_packet(MessageId.CONNECT, payload)


def decode_connect(payload: bytes) -> ConnectRequest:
    """A CONNECT payload: the full SDK 4.x layout, a bare sender block, "Ping\\0" or nothing."""
    if len(payload) < SENDER_SIZE:  # NatNet 2.x/3.x style: at most a name
        name = payload.split(b"\0", 1)[0]
        return ConnectRequest(NatNetSender(decode_text(name, "CONNECT", "name")))
    reader = PayloadReader(payload, "CONNECT")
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
               + pack("QH?4B", info.clock_frequency_hz, info.data_port, info.multicast, *info.multicast_address,
                       item="server connection info"))
    return encode_packet(MessageId.SERVERINFO, payload)


def decode_server_info(payload: bytes) -> ServerInfo:
    reader = PayloadReader(payload, "SERVERINFO")
    sender = NatNetSender.read(reader)
    if sender.natnet_version[0] < 3 and reader.remaining() == 0:
        return ServerInfo(sender, clock_frequency_hz=0)
    frequency, port, multicast, *group = reader.unpack("QH?4B", "server connection info")
    return ServerInfo(sender, frequency, port, bool(multicast), (group[0], group[1], group[2], group[3]))


# -- REQUEST / RESPONSE / MESSAGESTRING / empty requests ----------------------------------------------------

def encode_request(command: str) -> bytes:
    return encode_packet(MessageId.REQUEST, encode_cstring(command, "request"))


def encode_string_packet(message_id: int, text: str) -> bytes:
    """A packet whose payload is one NUL-terminated string (REQUEST, RESPONSE, MESSAGESTRING)."""
    return encode_packet(message_id, encode_cstring(text, "string"))


def decode_string(payload: bytes, what: str = "string") -> str:
    """A NUL-terminated string payload (a missing terminator is accepted at the end of the payload)."""
    return decode_text(payload.split(b"\0", 1)[0], what, "text")


def encode_message_string(text: str) -> bytes:
    return encode_string_packet(MessageId.MESSAGESTRING, text)


def encode_response(result: int | str) -> bytes:
    """RESPONSE: an int32 result code, or a string."""
    if isinstance(result, str):
        return encode_string_packet(MessageId.RESPONSE, result)
    return encode_packet(MessageId.RESPONSE, pack("i", result, item="response code"))


def decode_response(payload: bytes) -> int | str:
    """RESPONSE: a 4-byte payload is an int32 code, anything else a string."""
    if len(payload) == 4:
        return int(struct.unpack("<i", payload)[0])
    return decode_string(payload, "RESPONSE")


def encode_empty(message_id: int) -> bytes:
    """A request without payload: REQUEST_MODELDEF, REQUEST_FRAMEOFDATA, KEEPALIVE, DISCONNECT."""
    return encode_packet(message_id)

__all__ = [
    "BITSTREAM_CHANGED", "COMMAND_PORT", "CameraDescription", "ConnectRequest", "DATA_PORT", "DatasetType",
    "Description", "DeviceDescription", "ForcePlateDescription", "FrameOfData", "MAX_NAME", "MAX_PAYLOAD",
    "MODELS_CHANGED", "MarkerDescription", "MessageId", "ModelDefinitions", "NO_VERSION", "NatNetSender",
    "RigidBodyData", "RigidBodyDescription", "SENDER_SIZE", "SUPPORTED_VERSIONS", "ServerInfo", "TRACKED",
    "Version", "check_version", "decode_connect", "decode_frame", "decode_model_definitions", "decode_packet",
    "decode_response", "decode_server_info", "decode_string", "encode_connect", "encode_empty", "encode_frame",
    "encode_message_string", "encode_model_definitions", "encode_packet", "encode_request", "encode_response",
    "encode_server_info", "encode_string_packet", "format_version", "is_supported", "parse_version",
]
