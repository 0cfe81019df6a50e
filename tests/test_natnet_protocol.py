"""The NatNet codec, byte for byte, and against the installed ``natnet`` client's parsers (independent check)."""

from __future__ import annotations

import struct

import pytest
from natnet.data_descriptions import DataDescriptions
from natnet.data_frame import DataFrame
from natnet.packet_buffer import PacketBuffer
from natnet.server_info import ServerInfo as TheirServerInfo
from natnet.version import Version as TheirVersion

from protocols.natnet import NatNetProtocolError
from protocols.natnet.packets import (
    CameraDescription,
    ConnectRequest,
    DeviceDescription,
    ForcePlateDescription,
    FrameOfData,
    MarkerDescription,
    MessageId,
    NatNetSender,
    RigidBodyData,
    RigidBodyDescription,
    ServerInfo,
    decode_connect,
    decode_frame,
    decode_model_definitions,
    decode_packet,
    decode_response,
    decode_server_info,
    decode_string,
    encode_connect,
    encode_empty,
    encode_frame,
    encode_message_string,
    encode_model_definitions,
    encode_packet,
    encode_request,
    encode_response,
    encode_server_info,
    parse_version,
)

VERSIONS = [(3, 0, 0, 0), (3, 1, 0, 0), (4, 0, 0, 0), (4, 1, 0, 0)]
BODY = RigidBodyData(7, (1.0, -2.5, 0.25), (0.0, 0.0, 0.6, 0.8), 0.001, 1)
FRAME = FrameOfData(42, (BODY, RigidBodyData(8, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), 0.0, 0)),
                    timestamp_s=12.5, camera_mid_exposure_ticks=1000, data_received_ticks=1100, transmit_ticks=1500,
                    timecode=3, timecode_sub=4, params=0)


def f32(v: float) -> float:
    return struct.unpack("<f", struct.pack("<f", v))[0]


def test_header_and_empty_requests() -> None:
    assert encode_empty(MessageId.KEEPALIVE) == b"\x0a\x00\x00\x00"
    assert encode_empty(MessageId.REQUEST_MODELDEF) == b"\x04\x00\x00\x00"
    assert encode_empty(MessageId.REQUEST_FRAMEOFDATA) == b"\x06\x00\x00\x00"
    assert decode_packet(b"\x09\x00\x00\x00") == (MessageId.DISCONNECT, b"")
    assert encode_packet(3, b"ab") == b"\x03\x00\x02\x00ab"


def test_strings_requests_and_responses() -> None:
    assert encode_message_string("hello") == b"\x08\x00\x06\x00hello\x00"
    assert encode_request("Bitstream,3.1") == b"\x02\x00\x0e\x00Bitstream,3.1\x00"
    assert decode_string(b"TimelinePlay\x00") == "TimelinePlay"
    assert encode_response(0) == b"\x03\x00\x04\x00\x00\x00\x00\x00"
    assert decode_response(b"\xff\xff\xff\xff") == -1
    assert decode_response(b"ok\x00") == "ok"


def test_connect_layout_as_the_sdk_sends_it() -> None:
    packet = encode_connect(ConnectRequest(NatNetSender("Ping"), False, (4, 1, 0, 0)))
    assert packet[:4] == b"\x00\x00\x0e\x01"  # 270-byte payload
    payload = packet[4:]
    assert payload[:5] == b"Ping\x00" and payload[5:256] == bytes(251)
    assert payload[256:264] == bytes(8) and payload[264] == 0 and payload[265:269] == b"\x04\x01\x00\x00"
    assert payload[269] == 0
    assert decode_connect(payload).bitstream_version == (4, 1, 0, 0)
    assert decode_connect(b"Ping\x00").bitstream_version == (0, 0, 0, 0)  # older clients
    assert decode_connect(b"").sender.name == ""  # libmotioncapture's bare header


def test_server_info_layout_and_their_parser() -> None:
    info = ServerInfo(NatNetSender("Motive", (3, 1, 0, 0), (4, 1, 0, 0)), 10_000_000, 1511, False)
    packet = encode_server_info(info)
    assert packet[:4] == struct.pack("<HH", 1, 279)
    payload = packet[4:]
    assert payload[:7] == b"Motive\x00" and payload[256:264] == b"\x03\x01\x00\x00\x04\x01\x00\x00"
    assert payload[264:] == struct.pack("<QH?4B", 10_000_000, 1511, False, 0, 0, 0, 0)
    assert decode_server_info(payload) == info
    buffer = PacketBuffer(packet)
    buffer.pointer = 4
    theirs = TheirServerInfo.read_from_buffer(buffer, None)
    assert theirs.application_name == "Motive" and theirs.nat_net_protocol_version == TheirVersion(4, 1, 0, 0)


@pytest.mark.parametrize("version", VERSIONS)
def test_rigid_body_in_a_frame_byte_for_byte(version: tuple[int, int, int, int]) -> None:
    payload = decode_packet(encode_frame(FrameOfData(1, (BODY,)), version))[1]
    sized = version >= (4, 1, 0, 0)
    head = struct.pack("<i", 1) + (struct.pack("<ii", 0, 0) if sized else struct.pack("<i", 0)) * 2
    body = struct.pack("<i3f4ffh", 7, 1.0, -2.5, 0.25, 0.0, 0.0, 0.6, 0.8, 0.001, 1)
    assert payload.startswith(head + struct.pack("<i", 1) + (struct.pack("<i", 38) if sized else b"") + body)
    precision = struct.pack("<II", 0, 0) if sized else b""  # 4.1 and later (a2eb0c0 PacketClient.cpp:2874-2884)
    suffix = struct.pack("<IIdQQQ", 0, 0, 0.0, 0, 0, 0) + precision + struct.pack("<hi", 0, 0)
    empty = struct.pack("<ii", 0, 0) if sized else struct.pack("<i", 0)
    n_empty = 5 if sized else 4  # skeletons, (assets), labeled markers, force plates, devices
    assert payload == head + struct.pack("<i", 1) + (struct.pack("<i", 38) if sized else b"") + body \
        + empty * n_empty + suffix


@pytest.mark.parametrize("version", VERSIONS)
def test_frame_round_trip_and_their_parser(version: tuple[int, int, int, int]) -> None:
    frame = FrameOfData(FRAME.frame_number, FRAME.rigid_bodies, FRAME.timestamp_s, 1000, 1100, 1500, 3, 4, 0,
                        marker_sets=(("all", ((1.0, 2.0, 3.0),)),), unlabeled_markers=((0.5, 0.5, 0.5),),
                        skeletons=((1, (BODY,)),))
    packet = encode_frame(frame, version)
    decoded = decode_frame(decode_packet(packet)[1], version)
    assert decoded.frame_number == 42 and decoded.transmit_ticks == 1500 and decoded.timestamp_s == 12.5
    assert decoded.rigid_bodies[0].position == (1.0, -2.5, 0.25)
    assert decoded.rigid_bodies[0].quaternion == (0.0, 0.0, f32(0.6), f32(0.8))
    assert decoded.rigid_bodies[0].tracked and not decoded.rigid_bodies[1].tracked
    assert decoded.marker_sets == frame.marker_sets and decoded.skeletons[0][0] == 1
    buffer = PacketBuffer(packet)
    buffer.pointer = 4
    theirs = DataFrame.read_from_buffer(buffer, TheirVersion(*version))
    # All but the end-of-data tag, which that client does not read, and in 4.1 the precision timestamp, which it
    # does not know (it reads the precision seconds as the params word).
    assert buffer.pointer == len(packet) - 4 - (8 if version >= (4, 1, 0, 0) else 0)
    assert theirs.prefix.frame_number == 42
    body = theirs.rigid_bodies[0]
    assert body.id_num == 7 and body.tracking_valid and not theirs.rigid_bodies[1].tracking_valid
    assert all(abs(a - b) < 1e-6 for a, b in zip(body.pos, BODY.position, strict=True))
    assert all(abs(a - b) < 1e-6 for a, b in zip(body.rot, BODY.quaternion, strict=True))
    assert theirs.suffix.stamp_transmit == 1500 and theirs.suffix.timestamp == 12.5
    assert theirs.skeletons[0].rigid_bodies[0].id_num == 7


@pytest.mark.parametrize("version", VERSIONS)
def test_model_definitions_and_their_parser(version: tuple[int, int, int, int]) -> None:
    bodies = [RigidBodyDescription("base", 1), RigidBodyDescription("person", 2, 1, (0.5, 0.0, 0.0),
                                                                     (MarkerDescription((0.0, 0.1, 0.0), 3, "m1"),))]
    packet = encode_model_definitions(bodies, version)
    payload = decode_packet(packet)[1]
    base = b"base\x00" + struct.pack("<ii3fi", 1, -1, 0.0, 0.0, 0.0, 0)
    sized = version >= (4, 1, 0, 0)
    assert payload.startswith(struct.pack("<ii", 2, 1) + (struct.pack("<i", len(base)) if sized else b"") + base)
    decoded = decode_model_definitions(payload, version)
    names = [m.name for m in decoded.rigid_bodies[1].markers]
    assert [b.name for b in decoded.rigid_bodies] == ["base", "person"] and names == (["m1"] if version[0] >= 4
                                                                                       else [""])
    buffer = PacketBuffer(packet)
    buffer.pointer = 4
    theirs = DataDescriptions.read_from_buffer(buffer, TheirVersion(*version))
    assert [(b.name, b.id_num) for b in theirs.rigid_bodies] == [("base", 1), ("person", 2)]
    assert theirs.rigid_bodies[1].parent_id == 1 and theirs.rigid_bodies[1].pos == (0.5, 0.0, 0.0)


@pytest.mark.parametrize("version", VERSIONS)
def test_cameras_force_plates_and_devices_both_ways_and_their_parser(version: tuple[int, int, int, int]) -> None:
    camera = CameraDescription("cam 1", (1.0, 2.0, 3.0), (0.0, 1.0, 0.0, 0.0))
    plate = ForcePlateDescription(4, "FP1", 0.5, 0.75, (0.125, 0.0, 0.25), tuple(float(i) for i in range(144)),
                                  tuple(float(i) for i in range(12)), 2, 1, ("Fx", "Fy"))
    device = DeviceDescription(9, "daq", "S1", 1, 0, ("ai0",))
    packet = encode_model_definitions([camera, plate, RigidBodyDescription("base", 1), device], version)
    decoded = decode_model_definitions(decode_packet(packet)[1], version)
    assert decoded.cameras == (camera,) and decoded.force_plates == (plate,) and decoded.devices == (device,)
    assert [b.name for b in decoded.rigid_bodies] == ["base"]
    # The natnet package reads a force plate's corners as 3 x 3 values where the SDK has 4 x 3 (aa38841
    # PacketClient.cpp:1771-1786, 6764d86 NatNetClient.py:1112-1114): its parser gets cameras and devices only.
    packet = encode_model_definitions([camera, RigidBodyDescription("base", 1), device], version)
    buffer = PacketBuffer(packet)
    buffer.pointer = 4
    theirs = DataDescriptions.read_from_buffer(buffer, TheirVersion(*version))
    assert buffer.pointer == len(packet)
    assert [c.name for c in theirs.cameras] == ["cam 1"] and [b.name for b in theirs.rigid_bodies] == ["base"]
    assert theirs.devices[0].name == "daq" and theirs.devices[0].channel_names == ("ai0",)


def test_versions() -> None:
    assert parse_version("4.1") == (4, 1, 0, 0)
    for bad in ("2.9", "4.2", "x", "5"):
        with pytest.raises(NatNetProtocolError):
            parse_version(bad)
    with pytest.raises(NatNetProtocolError, match="not supported"):
        encode_frame(FRAME, (2, 9, 0, 0))


@pytest.mark.parametrize("version", VERSIONS)
def test_truncated_frames_are_protocol_errors(version: tuple[int, int, int, int]) -> None:
    payload = decode_packet(encode_frame(FRAME, version))[1]
    for cut in range(len(payload) - 4):  # the end-of-data tag is optional
        with pytest.raises(NatNetProtocolError):
            decode_frame(payload[:cut], version)


def test_garbage_is_a_protocol_error_never_a_crash() -> None:
    for data in (b"", b"\x07", b"\x07\x00\x10\x00abc", b"\x07\x00\x00\x00extra"):
        with pytest.raises(NatNetProtocolError):
            decode_packet(data)
    with pytest.raises(NatNetProtocolError, match="count"):
        decode_frame(struct.pack("<ii", 1, 10**6), (3, 1, 0, 0))
    with pytest.raises(NatNetProtocolError, match="announce"):
        decode_frame(struct.pack("<iii", 1, 0, 99) + bytes(200), (4, 1, 0, 0))
    with pytest.raises(NatNetProtocolError, match="NUL"):
        decode_model_definitions(struct.pack("<ii", 1, 1) + b"noterminator", (3, 1, 0, 0))
    with pytest.raises(NatNetProtocolError, match="not supported"):
        decode_model_definitions(struct.pack("<ii", 1, 6) + bytes(40), (3, 1, 0, 0))  # an asset before 4.1
    with pytest.raises(NatNetProtocolError, match="UTF-8"):
        decode_model_definitions(struct.pack("<ii", 1, 1) + b"\xff\x00" + bytes(24), (3, 1, 0, 0))
    with pytest.raises(NatNetProtocolError):
        decode_server_info(b"Motive\x00")
    with pytest.raises(NatNetProtocolError):
        encode_packet(7, bytes(70000))


# -- golden vectors from the NatNet SDK's own decoders ------------------------------------------------------
# Every expected byte string below is laid out by hand, field by field, from the vendor's sources at these
# mirror commits, never from protocols.natnet:
#   SDK 4.0: whoenig/NatNetSDKCrossplatform@aa38841 samples/PacketClient/PacketClient.cpp
#   SDK 4.1: whoenig/NatNetSDKCrossplatform@a2eb0c0 samples/PacketClient/PacketClient.cpp
#   SDK 4.1 Python sample: Vortex5Root/NatNetSDK_4.1.0@6764d86 natnetsdk/NatNetClient.py
#   SDK 4.3 Python sample: whoenig/NatNetSDKCrossplatform@c9d37e4 samples/PythonClient/NatNetClient.py

def _sdk_frame(version: tuple[int, int], *, params: int, precision: tuple[int, int] = (0, 0)) -> bytes:
    """A FRAMEOFDATA payload with one rigid body, as the SDK's PacketClient reads it (UnpackFrameData,
    a2eb0c0 PacketClient.cpp:2173-2207): frame number; marker sets, legacy other markers, rigid bodies,
    skeletons, (4.1+) assets, labeled markers, force plates, devices, each an int32 count followed from 4.1
    by an int32 byte size (UnpackDataSize, :2689-2705); then the suffix (UnpackFrameSuffixData,
    :2826-2903): uint32 timecode, uint32 sub-timecode, double timestamp, three uint64 high-resolution stamps,
    (4.1+, :2874-2884) uint32 precision seconds and uint32 fractional seconds, int16 params (:2886),
    int32 end-of-data tag. SDK 4.0 reads no precision timestamp: aa38841 PacketClient.cpp:2348-2365 goes
    from the transmit stamp straight to the params."""
    sized = version >= (4, 1)

    def lst(count: int, data: bytes) -> bytes:
        return struct.pack("<i", count) + (struct.pack("<i", len(data)) if sized else b"") + data

    body = struct.pack("<i", 7) + struct.pack("<3f", 1.0, -2.5, 0.25) + struct.pack("<4f", 0.0, 0.0, 0.6, 0.8) \
        + struct.pack("<f", 0.001) + struct.pack("<h", 1)
    out = struct.pack("<i", 42) + lst(0, b"") + lst(0, b"") + lst(1, body) + lst(0, b"")
    if sized:
        out += lst(0, b"")  # assets (:2198)
    out += lst(0, b"") + lst(0, b"") + lst(0, b"")
    out += struct.pack("<I", 3) + struct.pack("<I", 4) + struct.pack("<d", 12.5)
    out += struct.pack("<Q", 1000) + struct.pack("<Q", 1100) + struct.pack("<Q", 1500)
    if sized:
        out += struct.pack("<I", precision[0]) + struct.pack("<I", precision[1])
    return out + struct.pack("<h", params) + struct.pack("<i", 0)


SDK_BODY = RigidBodyData(7, (1.0, -2.5, 0.25), (0.0, 0.0, 0.6, 0.8), 0.001, 1)


def test_sdk_4_1_frames_carry_the_precision_timestamp_between_the_transmit_stamp_and_the_params() -> None:
    """Finding 1: 4.1 frames have two uint32 precision-timestamp fields before the params word (both ways)."""
    golden = _sdk_frame((4, 1), params=0x02, precision=(0x0005_0001, 0x8000_0000))
    frame = decode_frame(golden, (4, 1, 0, 0))
    assert frame.params == 0x02  # tracked models changed; not the low bits of the precision seconds
    assert (frame.precision_timestamp_s, frame.precision_timestamp_fraction) == (0x0005_0001, 0x8000_0000)
    assert frame.transmit_ticks == 1500 and frame.rigid_bodies[0].body_id == 7
    ours = FrameOfData(42, (SDK_BODY,), timestamp_s=12.5, camera_mid_exposure_ticks=1000, data_received_ticks=1100,
                       transmit_ticks=1500, timecode=3, timecode_sub=4, params=0x02,
                       precision_timestamp_s=0x0005_0001, precision_timestamp_fraction=0x8000_0000)
    assert decode_packet(encode_frame(ours, (4, 1, 0, 0)))[1] == golden


@pytest.mark.parametrize("version", [(3, 0), (3, 1), (4, 0)])
def test_sdk_frames_before_4_1_have_no_precision_timestamp(version: tuple[int, int]) -> None:
    """4.0 settled from the SDK: no precision timestamp (SDK 4.0 PacketClient and NatNetTypes.h
    aa38841 include/NatNetTypes.h:458-461 have none; SDK 4.1 reads it for 4.1 and later only)."""
    golden = _sdk_frame(version, params=0x02)
    assert decode_frame(golden, (*version, 0, 0)).params == 0x02
    ours = FrameOfData(42, (SDK_BODY,), timestamp_s=12.5, camera_mid_exposure_ticks=1000, data_received_ticks=1100,
                       transmit_ticks=1500, timecode=3, timecode_sub=4, params=0x02)
    assert decode_packet(encode_frame(ours, (*version, 0, 0)))[1] == golden


def test_sdk_python_requests_with_a_zero_size_and_one_nul_byte_are_accepted() -> None:
    """Finding 2: the SDK Python samples send REQUEST_MODELDEF, REQUEST_FRAMEOFDATA and KEEPALIVE with a payload
    size of 0 followed by one NUL byte (c9d37e4 NatNetClient.py:2157-2160, 2187-2198; 6764d86 NatNetClient.py
    :1729-1770). A real payload must still match its size."""
    for message_id in (4, 6, 10):
        sdk = message_id.to_bytes(2, "little") + (0).to_bytes(2, "little") + b"\0"
        assert decode_packet(sdk) == (message_id, b"")
    for bad in (b"\x04\x00\x00\x00\x01", b"\x04\x00\x00\x00\x00\x00", b"\x02\x00\x02\x00a\x00\x00"):
        with pytest.raises(NatNetProtocolError):
            decode_packet(bad)


def _cstr(text: str) -> bytes:
    return text.encode() + b"\0"


def _sdk_rigid_body_description(name: str, body_id: int, major: int) -> bytes:
    """UnpackRigidBodyDescription (aa38841 PacketClient.cpp:1593-1684): name, int32 id, int32 parent id,
    3 x float offset, (3.0+) int32 marker count, then per marker 3 x float, int32 label, (4.0+) a name."""
    out = _cstr(name) + struct.pack("<i", body_id) + struct.pack("<i", -1) + struct.pack("<3f", 0.0, 0.0, 0.0)
    out += struct.pack("<i", 1) + struct.pack("<3f", 0.0, 0.05, 0.0) + struct.pack("<i", 0)
    return out + (_cstr("m1") if major >= 4 else b"")


def _sdk_camera_description() -> bytes:
    """UnpackCameraDescription (aa38841 PacketClient.cpp:1874-1905): name, 3 x float position, 4 x float
    orientation (x, y, z, w)."""
    return _cstr("Prime13 #1") + struct.pack("<3f", 1.0, 2.5, -3.0) + struct.pack("<4f", 0.0, 0.0, 0.0, 1.0)


def _sdk_force_plate_description() -> bytes:
    """UnpackForcePlateDescription (aa38841 PacketClient.cpp:1727-1819, NatNet 3.0+): int32 id, serial,
    float width, float length, 3 x float origin, 12 x 12 float calibration matrix, 4 x 3 float corners, int32
    plate type, int32 channel data type, int32 channel count, channel names."""
    out = struct.pack("<i", 1) + _cstr("FP-0042") + struct.pack("<ff", 0.4, 0.6) + struct.pack("<3f", 0.0, 0.0, 0.0)
    out += struct.pack("<144f", *[float(i == j) for i in range(12) for j in range(12)])
    out += struct.pack("<12f", *range(12)) + struct.pack("<i", 2) + struct.pack("<i", 0)
    return out + struct.pack("<i", 2) + _cstr("Fz") + _cstr("Mx")


def _sdk_device_description() -> bytes:
    """UnpackDeviceDescription (aa38841 PacketClient.cpp:1821-1870, NatNet 3.0+): int32 id, name, serial,
    int32 device type, int32 channel data type, int32 channel count, channel names."""
    return struct.pack("<i", 3) + _cstr("NI-DAQ") + _cstr("SN77") + struct.pack("<ii", 1, 0) \
        + struct.pack("<i", 1) + _cstr("ai0")


@pytest.mark.parametrize("version", VERSIONS)
def test_sdk_modeldef_with_camera_force_plate_and_device_in_every_version(version: tuple[int, int, int, int]) -> None:
    """Finding 3: Camera (5), ForcePlate (3) and Device (4) descriptions parse in every version. Each description
    is int32 type, then from 4.1 an int32 size of that one description (a2eb0c0 PacketClient.cpp:1558-1567;
    the 4.1 Python sample reads it for 4.1 and later, 6764d86 NatNetClient.py:1406), then its fields."""
    sized = version[:2] >= (4, 1)

    def dataset(kind: int, data: bytes) -> bytes:
        return struct.pack("<i", kind) + (struct.pack("<i", len(data)) if sized else b"") + data

    payload = struct.pack("<i", 5) + dataset(5, _sdk_camera_description()) \
        + dataset(3, _sdk_force_plate_description()) + dataset(1, _sdk_rigid_body_description("base", 1, version[0])) \
        + dataset(4, _sdk_device_description()) + dataset(1, _sdk_rigid_body_description("person", 2, version[0]))
    definitions = decode_model_definitions(payload, version)
    assert [(b.name, b.body_id) for b in definitions.rigid_bodies] == [("base", 1), ("person", 2)]
    assert [(c.name, c.position) for c in definitions.cameras] == [("Prime13 #1", (1.0, 2.5, -3.0))]
    assert [(p.plate_id, p.serial, p.channel_names) for p in definitions.force_plates] == [(1, "FP-0042", ("Fz", "Mx"))]
    assert [(d.device_id, d.name, d.channel_names) for d in definitions.devices] == [(3, "NI-DAQ", ("ai0",))]
