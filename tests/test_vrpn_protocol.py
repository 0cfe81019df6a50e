"""The VRPN codec against the layouts of vrpn/vrpn (vrpn_Connection.C, vrpn_Tracker.C), byte for byte."""

from __future__ import annotations

import struct

import pytest

from protocols.vrpn import (
    COOKIE_SIZE,
    SENDER_DESCRIPTION,
    TYPE_DESCRIPTION,
    Cookie,
    NameTable,
    TrackerPose,
    VrpnDecoder,
    VrpnMessage,
    VrpnProtocolError,
    decode_cookie,
    decode_description,
    decode_lob,
    decode_pos_quat,
    encode_cookie,
    encode_description,
    encode_lob,
    encode_message,
    encode_pos_quat,
    padded,
)


def test_cookie_is_the_magic_two_spaces_the_log_mode_and_nul_padding_to_24_bytes() -> None:
    assert encode_cookie() == b"vrpn: ver. 07.38  0" + b"\0" * 5
    assert len(encode_cookie(3)) == COOKIE_SIZE
    assert encode_cookie(3)[18:19] == b"3"
    assert decode_cookie(encode_cookie(2)) == Cookie(7, 38, 2)


def test_a_minor_version_difference_is_accepted_a_major_one_is_not() -> None:
    assert decode_cookie(b"vrpn: ver. 07.35  0".ljust(24, b"\0")) == Cookie(7, 35, 0)
    with pytest.raises(VrpnProtocolError, match="major version 06"):
        decode_cookie(b"vrpn: ver. 06.00  0".ljust(24, b"\0"))
    for bad in (b"HTTP/1.1 200 OK\r\n".ljust(24, b"\0"), b"vrpn: ver. 07.38  9".ljust(24, b"\0"), b"vrpn"):
        with pytest.raises(VrpnProtocolError):
            decode_cookie(bad)
    with pytest.raises(VrpnProtocolError):
        encode_cookie(4)


def test_header_length_counts_the_padded_header_and_the_unpadded_body() -> None:
    wire = encode_message(VrpnMessage(sender=3, type=7, seconds=1_700_000_000, microseconds=250_000,
                                  payload=b"abcde", sequence=9))
    assert wire[:24] == struct.pack(">IIIiiI", 24 + 5, 1_700_000_000, 250_000, 3, 7, 9)
    assert wire[24:] == b"abcde\0\0\0"
    assert len(wire) == 32
    assert [padded(n) for n in (0, 1, 8, 9, 64)] == [0, 8, 8, 16, 64]
    assert len(encode_message(VrpnMessage(0, 1, 0, 0))) == 24  # an empty body: the header alone


def test_descriptions_carry_the_id_in_the_sender_field_and_the_name_with_its_nul() -> None:
    sender = encode_description(SENDER_DESCRIPTION, 4, "base", 2_000_000_123_000)
    assert (sender.sender, sender.type, sender.seconds, sender.microseconds) == (4, -1, 2000, 123)
    assert sender.payload == struct.pack(">i", 5) + b"base\0"
    wire = encode_message(sender)
    assert wire[:4] == struct.pack(">I", 24 + 9) and len(wire) == 24 + 16
    kind = encode_description(TYPE_DESCRIPTION, 6, "vrpn_Tracker Pos_Quat")
    assert kind.type == -2 and decode_description(kind.payload) == "vrpn_Tracker Pos_Quat"
    table = NameTable()
    assert table.learn(sender) and table.learn(kind) and not table.learn(VrpnMessage(4, 6, 0, 0))
    assert table.senders == {4: "base"} and table.types == {6: "vrpn_Tracker Pos_Quat"}
    for bad in (b"", struct.pack(">i", 50) + b"base\0", struct.pack(">i", 0) + b"x", struct.pack(">i", 3) + b"a\0b"):
        with pytest.raises(VrpnProtocolError):
            decode_description(bad)
    with pytest.raises(VrpnProtocolError):
        encode_description(SENDER_DESCRIPTION, 0, "x" * 100)


def test_pos_quat_is_sensor_alignment_word_position_quaternion_in_big_endian_doubles() -> None:
    pose = TrackerPose(0, (1.25, -0.5, 0.1), (0.0, 0.0, 0.38268343236509, 0.923879532511287))
    body = encode_pos_quat(pose)
    assert body == struct.pack(">ii", 0, 0) + struct.pack(">7d", 1.25, -0.5, 0.1, 0.0, 0.0, 0.38268343236509,
                                                          0.923879532511287)
    assert len(body) == 64
    assert decode_pos_quat(body) == pose
    assert decode_pos_quat(struct.pack(">ii7d", 2, 12345, 1, 2, 3, 0, 0, 0, 1)) == TrackerPose(2, (1, 2, 3),
                                                                                              (0, 0, 0, 1))
    for bad in (body[:-1], body + b"\0", struct.pack(">ii7d", 0, 0, float("nan"), 0, 0, 0, 0, 0, 1)):
        with pytest.raises(VrpnProtocolError):
            decode_pos_quat(bad)


def test_udp_lob_is_host_space_port_nul_terminated() -> None:
    assert encode_lob("127.0.0.1", 51221) == b"127.0.0.1 51221\0"
    assert decode_lob(b"127.0.0.1 51221\0") == ("127.0.0.1", 51221)
    for bad in (b"", b"127.0.0.1\0", b"127.0.0.1 port\0", b"127.0.0.1 0\0", b"\xff\xfe 1\0"):
        with pytest.raises(VrpnProtocolError):
            decode_lob(bad)


def test_decoder_takes_the_cookie_then_messages_in_any_chunks() -> None:
    messages = [encode_description(SENDER_DESCRIPTION, 1, "base", 5_000_000),
                VrpnMessage(1, 6, 5, 1, encode_pos_quat(TrackerPose(0, (1, 2, 3), (0, 0, 0, 1))), 2),
                VrpnMessage(0, 4, 5, 2)]
    stream = encode_cookie() + b"".join(encode_message(m) for m in messages)
    for chunk in (1, 7, 24, len(stream)):
        decoder = VrpnDecoder()
        out = []
        for i in range(0, len(stream), chunk):
            out += decoder.feed(stream[i:i + chunk])
        assert decoder.cookie == Cookie(7, 38, 0)
        assert out == messages
        assert decoder.pending == 0


@pytest.mark.parametrize("garbage", [
    b"GET / HTTP/1.1\r\n\r\n",
    b"vrpn: ver. 05.00  0".ljust(24, b"\0"),
    encode_cookie() + struct.pack(">IIIiiI", 3, 0, 0, 0, 0, 0),  # shorter than its own header
    encode_cookie() + struct.pack(">IIIiiI", 10**6, 0, 0, 0, 0, 0),  # longer than any VRPN message
    encode_cookie() + struct.pack(">IIIiiI", 24, 0, 2_000_000, 0, 0, 0),  # 2 s of microseconds
])
def test_decoder_rejects_garbage_with_a_protocol_error(garbage: bytes) -> None:
    with pytest.raises(VrpnProtocolError):
        VrpnDecoder().feed(garbage)


def test_a_truncated_message_waits_for_the_rest_and_is_an_input_error() -> None:
    from stackbase.errors import InputError

    wire = encode_message(VrpnMessage(1, 2, 0, 0, b"12345678"))
    decoder = VrpnDecoder(cookie=False)
    assert decoder.feed(wire[:-3]) == []
    assert decoder.pending == len(wire) - 3
    assert decoder.feed(wire[-3:]) == [VrpnMessage(1, 2, 0, 0, b"12345678")]
    assert issubclass(VrpnProtocolError, InputError)
