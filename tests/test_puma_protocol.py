"""The Puma CAN codec (protocols.puma) against the numbers of PROTOCOLS.md and the real driver's encodings."""

from __future__ import annotations

import math
import struct

import pytest

from protocols.puma import ids, messages, units
from protocols.puma.encoding import (
    FIXED8_8_MAX,
    FIXED8_8_MIN,
    FIXED16_16_MAX,
    FIXED16_16_MIN,
    decode_fixed8_8,
    decode_fixed16_16,
    decode_uint,
    encode_fixed8_8,
    encode_fixed16_16,
    encode_uint,
)
from protocols.puma.errors import PumaProtocolError
from stackbase.errors import InputError

# PROTOCOLS.md, "Ridgeback base and Puma motor drivers".
DOCUMENTED_IDS = {
    "SPEED_SET": 0x02020480, "SPEED_ENABLE": 0x02020400, "VOLTAGE_SET": 0x02020080,
    "STATUS_SPEED": 0x02021540, "STATUS_POSITION": 0x02021500, "STATUS_CURRENT": 0x02021480,
    "STATUS_FAULT": 0x020215C0, "STATUS_POWER": 0x02021600,
    "SPEED_P": 0x020204C0, "SPEED_I": 0x02020500, "SPEED_D": 0x02020540, "SPEED_REFERENCE": 0x02020580,
    "CONFIG_ENCODER_LINES": 0x02021C40,
}
# can_proto.hpp: the system frames (device type and manufacturer 0, class 0).
SYSTEM_IDS = {"SYSTEM_HALT": 0x000, "SYSTEM_RESET": 0x040, "HEARTBEAT": 0x140, "SYNC": 0x180, "ENUMERATE": 0x240,
              "SYSTEM_RESUME": 0x280}


@pytest.mark.parametrize(("name", "value"), sorted({**DOCUMENTED_IDS, **SYSTEM_IDS}.items()))
def test_every_documented_id(name: str, value: int) -> None:
    assert getattr(ids, name) == value


def test_id_formula_of_protocols_md() -> None:
    for value in DOCUMENTED_IDS.values():
        f = ids.parse_id(value | 5)
        assert (f.device_type, f.manufacturer, f.device_number) == (0x02, 0x02, 5)
        assert (0x02 << 24 | 0x02 << 16 | f.api_class << 10 | f.api_index << 6 | 5) == value | 5


@pytest.mark.parametrize("fields", [(0x02, 0x02, 5, 2, 63), (0x1F, 0xFF, 0x3F, 0x0F, 0), (0, 0, 0, 5, 0),
                                    (0x02, 0x02, 7, 1, 4)])
def test_bit_fields_round_trip(fields: tuple[int, int, int, int, int]) -> None:
    value = ids.build_id(*fields)
    assert value <= ids.ID_MASK
    parsed = ids.parse_id(value)
    assert (parsed.device_type, parsed.manufacturer, parsed.api_class, parsed.api_index, parsed.device_number) == fields
    assert parsed.value == value
    assert parsed.api == value & ~0x3F


@pytest.mark.parametrize("bad", [(0x20, 0, 0, 0, 0), (0, 0x100, 0, 0, 0), (0, 0, 0x40, 0, 0), (0, 0, 0, 0x10, 0),
                                 (0, 0, 0, 0, 64), (0, 0, 0, 0, -1)])
def test_fields_out_of_range_are_refused(bad: tuple[int, int, int, int, int]) -> None:
    with pytest.raises(PumaProtocolError):
        ids.build_id(*bad)


def test_parse_refuses_more_than_29_bits_and_with_device() -> None:
    with pytest.raises(PumaProtocolError):
        ids.parse_id(0x2000_0000)
    assert ids.with_device(ids.SPEED_SET, 5) == 0x02020485
    assert ids.device_number_of(0x02020485) == 5 and ids.api_of(0x02020485) == ids.SPEED_SET
    with pytest.raises(PumaProtocolError):
        ids.with_device(0x02020485, 4)


def test_error_is_an_input_error() -> None:
    assert issubclass(PumaProtocolError, InputError)


@pytest.mark.parametrize("value", [0.0, 1.0, -1.0, 1.5, -1.5, 123.456, -3000.25, 2 ** -16, -(2 ** -16), 32767.0])
def test_fixed16_16_round_trip(value: float) -> None:
    encoded = encode_fixed16_16(value)
    assert len(encoded.data) == 4 and not encoded.saturated
    assert abs(decode_fixed16_16(encoded.data) - value) < 2 ** -16


def test_fixed16_16_bytes_are_little_endian_and_truncate_toward_zero() -> None:
    assert encode_fixed16_16(1.0).data == bytes([0, 0, 1, 0])
    assert encode_fixed16_16(-1.0).data == struct.pack("<i", -65536) == bytes([0, 0, 0xFF, 0xFF])
    assert encode_fixed16_16(1.75).data == struct.pack("<i", 0x1C000)
    assert struct.unpack("<i", encode_fixed16_16(-1.5 * 2 ** -16).data)[0] == -1  # toward zero, like a C cast


@pytest.mark.parametrize("value", [0.0, 1.0, -1.0, 12.5, -12.5, 127.99609375, -128.0, 2 ** -8])
def test_fixed8_8_round_trip(value: float) -> None:
    encoded = encode_fixed8_8(value)
    assert len(encoded.data) == 2 and not encoded.saturated
    assert abs(decode_fixed8_8(encoded.data) - value) < 2 ** -8


def test_fixed8_8_bytes() -> None:
    assert encode_fixed8_8(24.0).data == bytes([0, 24])
    assert encode_fixed8_8(-0.5).data == struct.pack("<h", -128)


@pytest.mark.parametrize(("encode", "decode", "low", "high"), [
    (encode_fixed16_16, decode_fixed16_16, FIXED16_16_MIN, FIXED16_16_MAX),
    (encode_fixed8_8, decode_fixed8_8, FIXED8_8_MIN, FIXED8_8_MAX)])
def test_saturation_clips_and_is_reported(encode, decode, low: float, high: float) -> None:  # type: ignore[no-untyped-def]
    for value, extreme in ((1e12, high), (high + 1.0, high), (-1e12, low), (low - 1.0, low)):
        encoded = encode(value)
        assert encoded.saturated
        assert decode(encoded.data) == extreme  # clipped, never wrapped around
    assert not encode(high).saturated and not encode(low).saturated


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, "1.0x"])
def test_nan_and_inf_are_refused(value: object) -> None:
    with pytest.raises(PumaProtocolError, match="finite|number"):
        encode_fixed16_16(value)  # type: ignore[arg-type]
    with pytest.raises(PumaProtocolError):
        encode_fixed8_8(value)  # type: ignore[arg-type]
    with pytest.raises(PumaProtocolError):
        messages.SpeedSet(5, value)  # type: ignore[arg-type]


def test_uints() -> None:
    assert encode_uint(1024, 2) == bytes([0x00, 0x04]) and decode_uint(bytes([0x00, 0x04]), 2) == 1024
    with pytest.raises(PumaProtocolError):
        encode_uint(256, 1)
    with pytest.raises(PumaProtocolError):
        decode_fixed16_16(b"\x00\x00")


@pytest.mark.parametrize("message", [
    messages.SpeedSet(5, 1234.5), messages.SpeedSet(4, -1234.5), messages.VoltageSet(2, -0.25),
    messages.SpeedP(3, 0.125), messages.SpeedI(3, 0.015625), messages.SpeedD(3, 0.0),
    messages.SpeedReference(5, ids.ReferenceSource.QUADRATURE_ENCODER),
    messages.PositionReference(5, ids.ReferenceSource.ENCODER), messages.EncoderLines(5, 1024),
    messages.StatusSpeed(5, -250.0), messages.StatusPosition(4, 1000.75), messages.StatusCurrent(2, -3.5),
    messages.StatusBusVoltage(3, 48.25), messages.StatusTemperature(3, 41.0), messages.StatusFault(5, 0x05),
    messages.StatusPower(5, 1), messages.StatusControlMode(5, ids.ControlMode.SPEED),
    messages.StatusOutputVoltage(5, 12.0), messages.StatusDutyCycle(5, 64.0),
    messages.SpeedEnable(5), messages.SpeedDisable(4), messages.VoltageEnable(2), messages.VoltageDisable(3),
    messages.SystemHalt(), messages.SystemResume(), messages.SystemReset(), messages.Heartbeat(),
    messages.Enumerate(), messages.Request.of(messages.StatusSpeed, 5), messages.Request(ids.STATUS_POWER, 3)])
def test_messages_round_trip(message: messages.PumaMessage) -> None:
    arbitration_id, data = message.to_frame()
    assert arbitration_id <= ids.ID_MASK and len(data) <= 8
    assert messages.decode(arbitration_id, data) == message


def test_frames_byte_exact() -> None:
    assert messages.SpeedSet(5, 1.0).to_frame() == (0x02020485, bytes([0, 0, 1, 0]))
    assert messages.SpeedEnable(4).to_frame() == (0x02020404, b"")
    assert messages.EncoderLines(2, 1024).to_frame() == (0x02021C42, bytes([0, 4]))
    assert messages.Heartbeat().to_frame() == (0x140, b"")
    assert messages.Request.of(messages.StatusSpeed, 3).to_frame() == (0x02021543, b"")


def test_request_versus_reply() -> None:
    request = messages.decode(0x02021545, b"")
    assert isinstance(request, messages.Request) and request.message_type is messages.StatusSpeed
    reply = messages.decode(0x02021545, encode_fixed16_16(-10.5).data)
    assert reply == messages.StatusSpeed(5, -10.5)
    assert isinstance(messages.decode(0x02020405, b""), messages.SpeedEnable)  # data-less command, not a request


def test_saturated_message_is_sent_clipped() -> None:
    message = messages.SpeedSet(5, 1e9)
    assert message.saturated
    decoded = messages.decode(*message.to_frame())
    assert isinstance(decoded, messages.SpeedSet) and decoded.value == FIXED16_16_MAX
    assert not messages.SpeedSet(5, 100.0).saturated


@pytest.mark.parametrize(("arbitration_id", "data"), [
    (0x02021545, b"\x00\x00\x01"),         # status speed: 4 bytes
    (0x02021545, b"\x00" * 5),
    (0x02021485, b"\x00"),                 # current: 2 bytes
    (0x020215C5, b"\x00\x00"),             # fault: 1 byte
    (0x02021C45, b"\x00"),                 # encoder lines: 2 bytes
    (0x02020405, b"\x01"),                 # speed enable: no data
    (0x140, b"\x00"),                      # heartbeat: no data
    (0x02020485, b"\x00" * 9),             # more than 8 bytes
])
def test_decode_wrong_lengths(arbitration_id: int, data: bytes) -> None:
    with pytest.raises(PumaProtocolError):
        messages.decode(arbitration_id, data)


@pytest.mark.parametrize("arbitration_id", [0x02020C85, 0x03020485, 0x02030485, 0x02021FC5, 0x1FFFFFFF, 0x7FF])
def test_decode_unknown_ids(arbitration_id: int) -> None:
    with pytest.raises(PumaProtocolError, match="unknown"):
        messages.decode(arbitration_id, b"\x00\x00\x00\x00")


def test_bad_device_numbers_and_request_of_a_command() -> None:
    with pytest.raises(PumaProtocolError):
        messages.SpeedSet(64, 0.0)
    with pytest.raises(PumaProtocolError):
        messages.Request(ids.SPEED_ENABLE, 5)


def test_rpm_conversions_through_a_signed_gear_ratio() -> None:
    # one wheel revolution per second = 60 wheel RPM = 60 * ratio motor RPM (driver.cpp:109-112, 616-626)
    for ratio in (34.97, -34.97, 24.0):
        assert units.wheel_rad_s_to_motor_rpm(2 * math.pi, ratio) == pytest.approx(60 * ratio, rel=1e-12)
        assert units.motor_rpm_to_wheel_rad_s(60 * ratio, ratio) == pytest.approx(2 * math.pi, rel=1e-12)
        assert units.motor_revs_to_wheel_rad(ratio, ratio) == pytest.approx(2 * math.pi)
        for w in (-12.3, 0.0, 0.5, 7.0):
            assert units.motor_rpm_to_wheel_rad_s(units.wheel_rad_s_to_motor_rpm(w, ratio), ratio) == pytest.approx(
                w, abs=1e-12)
            assert units.motor_revs_to_wheel_rad(units.wheel_rad_to_motor_revs(w, ratio), ratio) == pytest.approx(
                w, abs=1e-12)
    # the order of operations of Clearpath's driver: cmd * ((60 * ratio) / (2 pi)), bit for bit
    assert units.wheel_rad_s_to_motor_rpm(1 / 0.0759, -34.97) == (1 / 0.0759) * ((60 * -34.97) / (2 * math.pi))
    assert units.motor_revs_to_counts(2.0, 1024) == 2048
    for bad in ((math.nan, 34.97), (1.0, 0.0), (1.0, math.inf)):
        with pytest.raises(PumaProtocolError):
            units.wheel_rad_s_to_motor_rpm(*bad)


def test_unrepresentable_gain_round_trips_to_the_same_bytes() -> None:
    frame = messages.SpeedI(3, 0.01).to_frame()  # the real driver's default I gain
    decoded = messages.decode(*frame)
    assert decoded.to_frame() == frame and abs(decoded.value - 0.01) < 2 ** -16  # type: ignore[union-attr]


def test_configuration_sequence_of_the_real_driver() -> None:
    from protocols.puma import sequence

    steps = sequence.configuration_steps(5)
    sent = [message.to_frame() for message, _ in steps]
    assert sent[0] == (0x02021605, b"\x01")                    # clear the power flag
    assert sent[2] == (0x02020585, bytes([3]))                 # speed reference: quadrature encoder
    assert sent[3] == (0x02021C45, (1024).to_bytes(2, "little"))
    assert sent[4] == sent[5] == (0x02020405, b"")             # speed enable, no data
    assert [s[0] for s in sent[6:]] == [0x020204C5, 0x02020505, 0x02020545]
    for message, request in steps:
        assert request.to_frame()[1] == b"" and request.device == 5
        assert isinstance(messages.decode(*message.to_frame()), type(message))
    assert [r.to_frame() for r in sequence.periodic_requests(3)] == [(0x02021603, b""), (0x02020483, b"")]
