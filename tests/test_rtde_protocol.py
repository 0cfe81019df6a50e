"""The RTDE codec (protocols.rtde) byte for byte against the public specification, both ways, and on bad input."""

from __future__ import annotations

import math
import struct

import pytest

from protocols import rtde
from protocols.rtde.fields import EXTERNAL_REGISTERS
from stackbase.errors import InputError

C, R = rtde.Sender.CLIENT, rtde.Sender.CONTROLLER


def header(size: int, letter: str) -> bytes:
    return struct.pack(">HB", size, ord(letter))


def roundtrip(packet: object, sender: rtde.Sender, expected: bytes, version: int = 2) -> None:
    data = rtde.encode(packet, version)  # type: ignore[arg-type]
    assert data == expected, data.hex()
    assert rtde.decode(data, sender, version) == packet


def test_package_type_codes_are_the_ascii_letters() -> None:
    assert {t.name: t.value for t in rtde.PackageType} == {
        "REQUEST_PROTOCOL_VERSION": 86, "GET_URCONTROL_VERSION": 118, "TEXT_MESSAGE": 77, "DATA_PACKAGE": 85,
        "CONTROL_PACKAGE_SETUP_OUTPUTS": 79, "CONTROL_PACKAGE_SETUP_INPUTS": 73, "CONTROL_PACKAGE_START": 83,
        "CONTROL_PACKAGE_PAUSE": 80}


def test_request_protocol_version_both_ways() -> None:
    roundtrip(rtde.RequestProtocolVersion(2), C, b"\x00\x05V\x00\x02")  # uint16 version, big-endian
    roundtrip(rtde.ProtocolVersionReply(True), R, b"\x00\x04V\x01")  # uint8 accepted
    roundtrip(rtde.ProtocolVersionReply(False), R, b"\x00\x04V\x00")


def test_get_urcontrol_version_both_ways() -> None:
    roundtrip(rtde.GetControllerVersion(), C, b"\x00\x03v")
    roundtrip(rtde.ControllerVersion(5, 11, 1, 108318), R,
              header(19, "v") + struct.pack(">IIII", 5, 11, 1, 108318))


def test_text_message_v2_layout() -> None:
    msg = rtde.TextMessage("hello", "emu", rtde.MessageLevel.WARNING)
    expected = header(3 + 1 + 5 + 1 + 3 + 1, "M") + b"\x05hello\x03emu\x02"
    roundtrip(msg, R, expected)
    roundtrip(msg, C, expected)  # a client sends the same layout


def test_text_message_v1_layout_has_level_first_and_no_source() -> None:
    roundtrip(rtde.TextMessage("boot", "", rtde.MessageLevel.ERROR), R, header(8, "M") + b"\x01boot", version=1)


def test_setup_outputs_v2_request_carries_the_frequency() -> None:
    expected = header(3 + 8 + len(b"timestamp,actual_q"), "O") + struct.pack(">d", 125.0) + b"timestamp,actual_q"
    roundtrip(rtde.SetupOutputs(("timestamp", "actual_q"), 125.0), C, expected)


def test_setup_outputs_v1_request_has_no_frequency() -> None:
    roundtrip(rtde.SetupOutputs(("timestamp",)), C, header(12, "O") + b"timestamp", version=1)


def test_setup_outputs_reply_v2_has_a_recipe_id_v1_none() -> None:
    roundtrip(rtde.SetupOutputsReply(1, ("DOUBLE", "VECTOR6D")), R, header(19, "O") + b"\x01DOUBLE,VECTOR6D")
    roundtrip(rtde.SetupOutputsReply(None, ("DOUBLE", rtde.NOT_FOUND)), R, header(19, "O") + b"DOUBLE,NOT_FOUND",
              version=1)


def test_setup_inputs_both_ways() -> None:
    roundtrip(rtde.SetupInputs(("input_int_register_24",)), C, header(24, "I") + b"input_int_register_24")
    roundtrip(rtde.SetupInputsReply(3, ("INT32", rtde.IN_USE)), R, header(16, "I") + b"\x03INT32,IN_USE")
    assert not rtde.SetupInputsReply(3, ("INT32", rtde.IN_USE)).ok


def test_trailing_comma_of_ur_rtde_is_accepted() -> None:
    assert rtde.decode(header(7, "I") + b"a,b,", C) == rtde.SetupInputs(("a", "b"))


def test_start_and_pause_both_ways() -> None:
    roundtrip(rtde.Start(), C, b"\x00\x03S")
    roundtrip(rtde.StartReply(True), R, b"\x00\x04S\x01")
    roundtrip(rtde.Pause(), C, b"\x00\x03P")
    roundtrip(rtde.PauseReply(False), R, b"\x00\x04P\x00")


def test_data_package_v2_leads_with_the_recipe_id_v1_does_not() -> None:
    recipe = rtde.Recipe(7, ("timestamp", "robot_mode"), (rtde.FieldType.DOUBLE, rtde.FieldType.INT32))
    package = recipe.pack({"timestamp": 2.5, "robot_mode": 7})
    body = struct.pack(">di", 2.5, 7)
    roundtrip(package, R, header(3 + 1 + 12, "U") + b"\x07" + body)
    assert recipe.unpack(rtde.decode(rtde.encode(package), R)) == {"timestamp": 2.5, "robot_mode": 7}
    v1 = rtde.Recipe(None, recipe.names, recipe.types)  # the controller's output recipe in protocol 1: no id
    roundtrip(v1.pack({"timestamp": 2.5, "robot_mode": 7}), R, header(15, "U") + body, version=1)


def test_protocol_1_input_packages_carry_the_recipe_id_as_urs_clients_send_them() -> None:
    # Universal_Robots_Client_Library@c5d1e26c src/rtde/data_package.cpp:512-522 writes the recipe id into every
    # package it serializes (the client's inputs) whatever the protocol, and reads one from the controller's only
    # in protocol 2 (:480-485); RTDE_Python_Client_Library@647788c rtde/serialize.py:133-134 packs it first too.
    expected = struct.pack(">HBBi", 3 + 1 + 4, ord("U"), 3, -5)  # size, 'U', recipe id 3, INT32 -5
    package = rtde.Recipe(3, ("input_int_register_24",), (rtde.FieldType.INT32,)).pack({"input_int_register_24": -5})
    assert rtde.encode(package, 1) == expected
    assert rtde.decode(expected, C, 1) == rtde.DataPackage(3, struct.pack(">i", -5))
    assert rtde.decode(struct.pack(">HBi", 7, ord("U"), 7), R, 1) == rtde.DataPackage(None, struct.pack(">i", 7))
    with pytest.raises(rtde.RTDEProtocolError, match="recipe id"):
        rtde.decode(struct.pack(">HB", 3, ord("U")), C, 1)


def test_every_field_type_packs_big_endian() -> None:
    names = tuple(t.value.lower() for t in rtde.FieldType)
    recipe = rtde.Recipe(1, names, tuple(rtde.FieldType))
    values = {"bool": True, "uint8": 255, "uint32": 2**32 - 1, "int32": -2**31, "uint64": 2**64 - 1,
              "double": math.pi, "vector3d": (1.0, -2.0, 3.5), "vector6d": (0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
              "vector6int32": (-1, 2, -3, 4, -5, 6), "vector6uint32": (1, 2, 3, 4, 5, 2**32 - 1)}
    package = recipe.pack(values)
    expected = struct.pack(">?BIiQd3d6d6i6I", True, 255, 2**32 - 1, -2**31, 2**64 - 1, math.pi, 1.0, -2.0, 3.5,
                           0.1, 0.2, 0.3, 0.4, 0.5, 0.6, -1, 2, -3, 4, -5, 6, 1, 2, 3, 4, 5, 2**32 - 1)
    assert package.payload == expected
    assert [t.size for t in rtde.FieldType] == [1, 1, 4, 4, 8, 8, 24, 48, 24, 24]
    assert recipe.unpack(package) == values


def test_field_tables_hold_the_names_the_stack_needs() -> None:
    assert rtde.OUTPUTS["timestamp"] is rtde.FieldType.DOUBLE
    for name in ("actual_q", "actual_qd", "target_q"):
        assert rtde.OUTPUTS[name] is rtde.FieldType.VECTOR6D
    assert rtde.OUTPUTS["robot_mode"] is rtde.OUTPUTS["safety_mode"] is rtde.FieldType.INT32
    assert rtde.OUTPUTS["runtime_state"] is rtde.FieldType.UINT32
    assert rtde.OUTPUTS["joint_mode"] is rtde.FieldType.VECTOR6INT32
    assert rtde.OUTPUTS["actual_digital_output_bits"] is rtde.FieldType.UINT64
    assert rtde.INPUTS["speed_slider_fraction"] is rtde.FieldType.DOUBLE
    assert rtde.INPUTS["speed_slider_mask"] is rtde.FieldType.UINT32
    assert rtde.INPUTS["standard_digital_output"] is rtde.FieldType.UINT8
    for n in range(48):
        for direction, table in (("input", rtde.INPUTS), ("output", rtde.OUTPUTS)):
            assert table[f"{direction}_int_register_{n}"] is rtde.FieldType.INT32
            assert table[f"{direction}_double_register_{n}"] is rtde.FieldType.DOUBLE
        assert rtde.OUTPUTS[f"input_int_register_{n}"] is rtde.FieldType.INT32  # inputs can be read back
    assert "output_int_register_48" not in rtde.OUTPUTS and "actual_q" not in rtde.INPUTS
    assert list(EXTERNAL_REGISTERS) == list(range(24, 48))


def test_recipe_from_reply_names_the_refused_fields() -> None:
    reply = rtde.SetupOutputsReply(1, ("DOUBLE", rtde.NOT_FOUND))
    with pytest.raises(rtde.RTDEProtocolError, match=r"bogus \(NOT_FOUND\)"):
        rtde.Recipe.from_reply(("timestamp", "bogus"), reply)
    reply_1 = rtde.SetupOutputsReply(1, ("DOUBLE",))
    assert rtde.Recipe.from_reply(("timestamp",), reply_1).types == (rtde.FieldType.DOUBLE,)


def test_recipe_rejects_wrong_sizes_and_ids() -> None:
    recipe = rtde.Recipe(2, ("actual_q",), (rtde.FieldType.VECTOR6D,))
    with pytest.raises(rtde.RTDEProtocolError, match="needs 6 values"):
        recipe.pack({"actual_q": (1.0, 2.0)})
    with pytest.raises(rtde.RTDEProtocolError, match="no value"):
        recipe.pack({})
    with pytest.raises(rtde.RTDEProtocolError, match="expected 48"):
        recipe.unpack(rtde.DataPackage(2, b"\x00" * 47))
    with pytest.raises(rtde.RTDEProtocolError, match="recipe id 3"):
        recipe.unpack(rtde.DataPackage(3, b"\x00" * 48))
    with pytest.raises(rtde.RTDEProtocolError, match="uint8"):
        rtde.Recipe(256, ("timestamp",), (rtde.FieldType.DOUBLE,))
    with pytest.raises(rtde.RTDEProtocolError, match="cannot pack"):
        rtde.Recipe(1, ("robot_mode",), (rtde.FieldType.INT32,)).pack({"robot_mode": 2**40})


# -- robustness ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("data, match", [
    (b"", "cannot hold"),
    (b"\x00\x05", "cannot hold"),
    (b"\x00\x02V", "less than the header"),
    (b"\x00\x06V\x00\x02", "announces 6 bytes but 5"),
    (b"\x00\x03X", "unknown RTDE package type 88"),
    (b"\x00\x04V\x00", "expected 2"),  # truncated version request
    (b"\x00\x06V\x00\x02\x00", "expected 2"),  # oversize version request
    (b"\x00\x04v\x00", "unexpected payload"),
    (b"\x00\x03O", "before its frequency"),
    (b"\x00\x0bO" + struct.pack(">d", 125.0), "empty field list"),
    (b"\x00\x05I\xff\xfe", "not ASCII"),
    (b"\x00\x04S\x01", "unexpected payload"),
    (b"\x00\x03U", "no recipe id"),
])
def test_malformed_client_packets_raise_a_clear_error(data: bytes, match: str) -> None:
    with pytest.raises(rtde.RTDEProtocolError, match=match):
        rtde.decode(data, C)


@pytest.mark.parametrize("data, match", [
    (b"\x00\x03S", "expected 1"),
    (b"\x00\x05P\x01\x01", "expected 1"),
    (header(18, "v") + b"\x00" * 15, "expected 16"),
    (b"\x00\x03O", "no recipe id"),
    (b"\x00\x06M\x05hi", "truncated"),
    (b"\x00\x08M\x01h\x00\x03\x09", "after its source"),
    (b"\x00\x06M\x00\x00\x09", "level 9"),
])
def test_malformed_controller_packets_raise_a_clear_error(data: bytes, match: str) -> None:
    with pytest.raises(rtde.RTDEProtocolError, match=match):
        rtde.decode(data, R)


def test_errors_are_input_errors() -> None:
    assert issubclass(rtde.RTDEProtocolError, InputError)


def test_oversize_and_invalid_encodings_are_refused() -> None:
    with pytest.raises(rtde.RTDEProtocolError, match="exceeds"):
        rtde.encode(rtde.SetupInputs(tuple("x" * 100 for _ in range(700))))
    with pytest.raises(rtde.RTDEProtocolError, match="at most 255"):
        rtde.encode(rtde.TextMessage("x" * 256))
    with pytest.raises(rtde.RTDEProtocolError, match="needs a frequency"):
        rtde.encode(rtde.SetupOutputs(("timestamp",)))
    with pytest.raises(rtde.RTDEProtocolError, match="invalid field name"):
        rtde.encode(rtde.SetupInputs(("a,b",)))
    with pytest.raises(rtde.RTDEProtocolError, match="protocol version 3"):
        rtde.encode(rtde.Start(), 3)


def test_reader_splits_a_stream_at_any_chunking() -> None:
    stream = rtde.encode(rtde.RequestProtocolVersion(2)) + rtde.encode(rtde.GetControllerVersion()) + rtde.encode(
        rtde.SetupOutputs(("timestamp",), 500.0)) + rtde.encode(rtde.Start())
    for step in (1, 2, 3, 7, len(stream)):
        reader = rtde.PacketReader()
        frames = []
        for i in range(0, len(stream), step):
            frames += reader.feed(stream[i:i + step])
        assert [chr(k) for k, _ in frames] == ["V", "v", "O", "S"]
        assert reader.pending == 0


def test_reader_rejects_garbage_and_oversize_frames() -> None:
    with pytest.raises(rtde.RTDEProtocolError, match="out of sync"):
        rtde.PacketReader().feed(b"\x00\x00garbage")
    with pytest.raises(rtde.RTDEProtocolError, match="out of sync"):
        rtde.PacketReader(max_size=2048).feed(b"\x10\x00I" + b"a" * 10)
    reader = rtde.PacketReader()
    assert reader.feed(b"\x00\x10") == [] and reader.pending == 2  # truncated: waits, does not crash


def test_random_garbage_never_crashes_the_decoder() -> None:
    import random

    rng = random.Random(0)
    for _ in range(3000):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 24)))
        for sender in (C, R):
            for version in (1, 2):
                try:
                    rtde.decode(data, sender, version)
                except rtde.RTDEProtocolError:
                    pass


# -- golden vectors: the packages as UR's own Python client builds and reads them ----------------------------
# RTDE_Python_Client_Library@647788c (BSD-3-Clause; read from the mirror, not vendored): every expected byte string
# below is built here with struct from the layout that client uses (file:line cited), never from this codec.


def ur_package(command: str, payload: bytes) -> bytes:
    """rtde/rtde.py:284-286: ``struct.pack(">HB", calcsize(">HB") + len(payload), command) + payload``."""
    return struct.pack(">HB", struct.calcsize(">HB") + len(payload), ord(command)) + payload


UR_FORMAT = {"BOOL": "?", "UINT8": "B", "UINT32": "I", "INT32": "i", "UINT64": "Q", "DOUBLE": "d",
             "VECTOR3D": "ddd", "VECTOR6D": "d" * 6, "VECTOR6INT32": "i" * 6, "VECTOR6UINT32": "I" * 6}
"""rtde/serialize.py:179-199: each type's struct characters (DataConfig.unpack_recipe builds fmt from them)."""


def test_golden_client_packages_are_urs() -> None:
    assert rtde.encode(rtde.RequestProtocolVersion(2)) == ur_package("V", struct.pack(">H", 2))  # rtde.py:140-142
    assert rtde.encode(rtde.GetControllerVersion()) == ur_package("v", b"")  # rtde.py:118-119
    names = ["timestamp", "actual_q", "output_int_register_24"]
    assert rtde.encode(rtde.SetupOutputs(tuple(names), 500.0)) == ur_package(  # rtde.py:164-166
        "O", struct.pack(">d", 500.0) + ",".join(names).encode("utf-8"))
    inputs = ["input_double_register_24", "input_int_register_24"]
    assert (rtde.encode(rtde.SetupInputs(tuple(inputs)))
            == ur_package("I", bytearray(",".join(inputs), "utf-8")))  # :148-149
    assert rtde.encode(rtde.Start()) == ur_package("S", b"")  # :181-182
    assert rtde.encode(rtde.Pause()) == ur_package("P", b"")  # :191-192
    # An input package: DataObject.pack puts the recipe id first (serialize.py:133-134), then the values in
    # order (:135-141), packed with ">B" + the types' characters (:178, 206-208); sent as "U" (rtde.py:208).
    recipe = rtde.Recipe(2, tuple(inputs), (rtde.FieldType.DOUBLE, rtde.FieldType.INT32))
    expected = ur_package("U", struct.pack(">B" + UR_FORMAT["DOUBLE"] + UR_FORMAT["INT32"], 2, 0.25, -7))
    assert rtde.encode(recipe.pack({"input_double_register_24": 0.25, "input_int_register_24": -7})) == expected
    for version in (1, 2):  # the same in protocol 1 (UR's client negotiates 2 only, rtde.py:139-145; URCL both)
        values = {"input_double_register_24": 0.25, "input_int_register_24": -7}
        assert rtde.encode(recipe.pack(values), version) == expected
    # send_message: ">B%dsB%dsB" % (len(message), len(source)), then level (rtde.py:253-254)
    message, source = b"hello", b"Python Client"
    assert rtde.encode(rtde.TextMessage("hello", "Python Client", rtde.MessageLevel.INFO)) == ur_package(
        "M", struct.pack(f">B{len(message)}sB{len(source)}sB", len(message), message, len(source), source, 3))


def test_golden_controller_packages_read_as_urs_client_reads_them() -> None:
    assert rtde.decode(ur_package("V", struct.pack(">B", 1)), R) == rtde.ProtocolVersionReply(True)  # ReturnValue: :57
    assert rtde.decode(ur_package("S", struct.pack(">B", 0)), R) == rtde.StartReply(False)
    assert (rtde.decode(ur_package("v", struct.pack(">IIII", 3, 15, 7, 106331)), R)
            == rtde.ControllerVersion(3, 15, 7, 106331))
    # DataConfig.unpack_recipe: the id is buf[0], the types buf[1:] split at commas (serialize.py:176-177)
    types = ["DOUBLE", "VECTOR6D", "INT32", "UINT32"]
    reply = rtde.decode(ur_package("O", bytes([5]) + ",".join(types).encode()), R)
    assert reply == rtde.SetupOutputsReply(5, tuple(types))
    # A data package: struct.unpack_from(">B" + fmt) with the recipe id first (serialize.py:150, 178, 210-211)
    q = (0.1, -1.5, 1.2, -0.5, 0.3, 0.1)
    payload = struct.pack(">B" + "".join(UR_FORMAT[t] for t in types), 5, 12.5, *q, 7, 2)
    recipe = rtde.Recipe.from_reply(("timestamp", "actual_q", "robot_mode", "runtime_state"), reply)  # type: ignore[arg-type]
    assert recipe.unpack(rtde.decode(ur_package("U", payload), R)) == {  # type: ignore[arg-type]
        "timestamp": 12.5, "actual_q": q, "robot_mode": 7, "runtime_state": 2}
    # Message (protocol 2): uint8 length, message, uint8 length, source, uint8 level (serialize.py:85-94);
    # MessageV1: the level, then the message to the end, no source (serialize.py:66-69)
    v2 = struct.pack(">B4sB3sB", 4, b"boot", 3, b"emu", 1)
    assert rtde.decode(ur_package("M", v2), R) == rtde.TextMessage("boot", "emu", rtde.MessageLevel.ERROR)
    v1 = struct.pack(">B", 2) + b"boot"
    assert rtde.decode(ur_package("M", v1), R, 1) == rtde.TextMessage("boot", "", rtde.MessageLevel.WARNING)
