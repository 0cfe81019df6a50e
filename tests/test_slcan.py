"""The SLCAN codec and adapter (protocols.slcan) and the emulated CAN bus server (emulators.can_bus),
including python-can's real ``slcan`` interface against the server."""

from __future__ import annotations

import importlib
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from emulators.can_bus import SlcanBusServer, VirtualCanBus
from protocols.can_frame import CanFrame, CanFrameError
from protocols.puma import messages
from protocols.slcan.adapter import SlcanAdapter
from protocols.slcan.codec import (
    SlcanCommand,
    SlcanDecoder,
    SlcanLineError,
    StampedFrame,
    encode_command,
    encode_frame,
    parse_line,
)
from protocols.slcan.errors import SlcanError
from stackbase.errors import InputError
from tests.helpers import wait_until

TIMEOUT_S = 10.0


# --- codec -----------------------------------------------------------------------------------------------------
def test_extended_frame_bytes() -> None:
    frame = CanFrame(0x02020485, bytes([0, 0, 1, 0]))
    assert encode_frame(frame) == b"T020204854" + b"00000100" + b"\r"
    assert parse_line(b"T02020485400000100") == frame


@pytest.mark.parametrize(("frame", "line"), [
    (CanFrame(0x02020485, bytes([0, 0, 1, 0])), b"T02020485400000100\r"),
    (CanFrame(0x02021545, b""), b"T020215450\r"),
    (CanFrame(0x1FFFFFFF, bytes(range(8))), b"T1FFFFFFF80001020304050607\r"),
    (CanFrame(0x123, b"\xab\xcd", is_extended=False), b"t1232ABCD\r"),
    (CanFrame(0x7FF, b"", is_extended=False), b"t7FF0\r"),
    (CanFrame(0x140, b"", is_remote=True, dlc=4), b"R000001404\r"),
    (CanFrame(0x12, b"", is_extended=False, is_remote=True), b"r0120\r"),
])
def test_frames_byte_exact_and_round_trip(frame: CanFrame, line: bytes) -> None:
    assert encode_frame(frame) == line
    assert parse_line(line[:-1]) == frame


def test_python_can_format_strings_agree() -> None:
    # the format strings of python-can 4.6 slcanBus.send
    for arbitration_id, data in ((0x02020485, b"\x00\x00\x01\x00"), (0x5, b""), (0x1ABCDEF0, b"\xff" * 8)):
        expected = f"T{arbitration_id:08X}{len(data):d}" + data.hex().upper()
        assert encode_frame(CanFrame(arbitration_id, data)) == expected.encode() + b"\r"


@pytest.mark.parametrize(("line", "command"), [
    (b"O", SlcanCommand("O")), (b"L", SlcanCommand("L")), (b"C", SlcanCommand("C")), (b"S8", SlcanCommand("S", "8")),
    (b"s031C", SlcanCommand("s", "031C")), (b"V", SlcanCommand("V")), (b"N", SlcanCommand("N")),
    (b"F", SlcanCommand("F")), (b"", SlcanCommand("")), (b"Y2", SlcanCommand("Y", "2"))])
def test_commands(line: bytes, command: SlcanCommand) -> None:
    assert parse_line(line) == command
    assert encode_command(command.code, command.argument) == line + b"\r"


@pytest.mark.parametrize("line", [
    b"T0202048", b"T0202048590000000000000000", b"T02020485400", b"T0202048540000010G", b"TZZZZZZZZ0",
    b"T2000000000", b"t8000", b"t12391122", b"R000001404AA", b"D020204854", b"S", b"SA", b"s12", b"?", b"\xff\xfe",
    b"x" * 100, b"T\x01"])
def test_malformed_lines_are_refused(line: bytes) -> None:
    with pytest.raises(SlcanError):
        parse_line(line)


def test_frame_validation() -> None:
    with pytest.raises(CanFrameError):
        CanFrame(0x800, b"", is_extended=False)
    with pytest.raises(CanFrameError):
        CanFrame(1, b"\x00" * 9)
    with pytest.raises(CanFrameError):
        CanFrame(1, b"\x00", is_remote=True)
    assert issubclass(SlcanError, InputError) and issubclass(CanFrameError, InputError)


def test_decoder_streams_and_resyncs_after_garbage() -> None:
    decoder = SlcanDecoder()
    stream = b"O\rhello world\rT02020485400000100\r\x00\xff\rS8\r\nt1232ABCD\r"
    items = [item for byte in stream for item in decoder.feed(bytes([byte]))]  # byte by byte
    assert items[0] == SlcanCommand("O")
    assert isinstance(items[1], SlcanLineError) and items[1].line == b"hello world"
    assert items[2] == CanFrame(0x02020485, bytes([0, 0, 1, 0]))
    assert isinstance(items[3], SlcanLineError)
    assert items[4] == SlcanCommand("S", "8")
    assert items[5] == CanFrame(0x123, b"\xab\xcd", is_extended=False)
    assert len(items) == 6 and decoder.pending == b""
    assert SlcanDecoder().feed(stream) == items  # the same in one chunk


def test_decoder_overlong_line_is_one_error_then_resync() -> None:
    decoder = SlcanDecoder()
    items = decoder.feed(b"A" * 500 + b"\rV\r")
    assert len(items) == 2 and isinstance(items[0], SlcanLineError) and items[1] == SlcanCommand("V")
    assert decoder.feed(b"T0202") == [] and decoder.pending == b"T0202"


def test_receive_timestamps_are_four_hex_digits_of_milliseconds_modulo_a_minute() -> None:
    frame = CanFrame(0x02021545, b"\x00\x00\x01\x00")
    assert encode_frame(frame, 0xEA5F) == b"T02021545400000100EA5F\r"
    assert parse_line(b"T02021545400000100EA5F") == StampedFrame(frame, 59999)
    assert parse_line(b"T0202160500001") == StampedFrame(CanFrame(0x02021605), 1)  # a request, stamped
    assert parse_line(b"R0000014040010") == StampedFrame(CanFrame(0x140, is_remote=True, dlc=4), 16)
    for bad in (60000, -1, 1.5, True):
        with pytest.raises(SlcanError):
            encode_frame(frame, bad)  # type: ignore[arg-type]
    with pytest.raises(SlcanError, match="0xEA5F"):
        parse_line(b"T02021545400000100EA60")


# --- adapter ---------------------------------------------------------------------------------------------------
def test_adapter_answers_python_cans_open_sequence() -> None:
    adapter = SlcanAdapter(hardware_version=10, software_version=13, serial_number="A123")
    decoder = SlcanDecoder()
    replies = [adapter.handle(item).reply for item in decoder.feed(b"C\rS8\r\rO\rV\rN\rF\r")]
    assert replies == [b"\a", b"\r", b"\r", b"\r", b"V1013\r", b"NA123\r", b"F00\r"]
    assert adapter.is_open and adapter.bitrate == 1_000_000 and not adapter.listen_only
    assert adapter.handle(SlcanCommand("S", "4")).reply == b"\a"  # not while open
    frame = CanFrame(0x02020485, b"\x00\x00\x01\x00")
    response = adapter.handle(frame)
    assert response.reply == b"Z\r" and response.transmit == frame
    assert adapter.handle(CanFrame(0x12, b"", is_extended=False)).reply == b"z\r"
    assert adapter.deliver(frame) == b"T02020485400000100\r"
    assert adapter.handle(SlcanLineError(b"?", "garbage")).reply == b"\a"
    assert adapter.handle(SlcanCommand("C")).reply == b"\r" and not adapter.is_open
    assert adapter.handle(frame) == type(response)(b"\a", None)  # closed: refused
    assert adapter.deliver(frame) == b""


def test_adapter_stamps_what_it_delivers_once_asked_to() -> None:
    adapter = SlcanAdapter()
    frame = CanFrame(0x02021545, b"\x01")
    assert [adapter.handle(SlcanCommand(c, a)).reply for c, a in (("O", ""), ("Z", "1"))] == [b"\r", b"\r"]
    assert adapter.timestamps and adapter.deliver(frame, 1234) == b"T020215451" + b"01" + b"04D2\r"
    assert adapter.handle(SlcanCommand("Z", "0")).reply == b"\r" and adapter.deliver(frame, 1234) == b"T02021545101\r"
    assert adapter.handle(SlcanCommand("Z", "2")).reply == b"\a"
    assert adapter.handle(StampedFrame(frame, 5)).reply == b"\a"  # a host's frame is never stamped


def test_adapter_listen_only_and_bus_off() -> None:
    adapter = SlcanAdapter()
    assert adapter.handle(SlcanCommand("L")).reply == b"\r" and adapter.listen_only
    frame = CanFrame(1, b"\x01")
    assert adapter.handle(frame).transmit is None and adapter.deliver(frame)
    adapter.bus_off = True
    assert adapter.deliver(frame) == b"" and adapter.handle(SlcanCommand("F")).reply == b"FA0\r"


# --- the bus ---------------------------------------------------------------------------------------------------
def test_virtual_bus_delivery_rules() -> None:
    bus = VirtualCanBus()
    a: list[CanFrame] = []
    b: list[CanFrame] = []
    heard: list[tuple[int, bytes, bool]] = []
    node_a, _ = bus.attach(a.append), bus.attach(b.append)
    bus.add_listener(lambda *args: heard.append(args))
    frame = CanFrame(0x02020485, b"\x01")
    assert bus.publish(frame, node_a)
    assert a == [] and b == [frame] and heard == [(0x02020485, b"\x01", True)]
    assert bus.send(0x140, b"")  # in-process: every node, no listener
    assert len(a) == 1 and len(b) == 2 and len(heard) == 1
    bus.set_bus_off(True)
    assert not bus.send(0x140, b"") and not bus.publish(frame, node_a)
    bus.set_bus_off(False)
    bus.drop_rate = 1.0
    assert not bus.send(0x140, b"")
    assert bus.dropped == 3 and bus.delivered == 2
    with pytest.raises(InputError):
        bus.drop_rate = 1.5


def test_listener_failure_does_not_stop_the_bus() -> None:
    bus = VirtualCanBus()
    got: list[CanFrame] = []
    node = bus.attach(lambda f: None)
    bus.attach(got.append)

    def broken(*_: Any) -> None:
        raise RuntimeError("listener bug")

    bus.add_listener(broken)
    assert bus.publish(CanFrame(1, b""), node) and len(got) == 1


# --- the TCP server --------------------------------------------------------------------------------------------
@pytest.fixture
def server() -> Iterator[SlcanBusServer]:
    before = set(threading.enumerate())
    with SlcanBusServer() as srv:
        yield srv
    leaked = [t for t in set(threading.enumerate()) - before if t.is_alive()]
    assert leaked == [], f"threads left running: {leaked}"


class RawClient:
    """A bare TCP client speaking SLCAN lines (reads until a \\r or \\a reply)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S)
        self.buffer = b""

    def send(self, data: bytes) -> None:
        self.sock.sendall(data)

    def reply(self) -> bytes:
        while not any(t in self.buffer for t in (b"\r", b"\a")):
            chunk = self.sock.recv(4096)
            assert chunk, "server closed the connection"
            self.buffer += chunk
        end = min(i for i in (self.buffer.find(b"\r"), self.buffer.find(b"\a")) if i >= 0) + 1
        line, self.buffer = self.buffer[:end], self.buffer[end:]
        return line

    def close(self) -> None:
        self.sock.close()


def test_server_answers_like_an_adapter_and_survives_garbage(server: SlcanBusServer) -> None:
    client = RawClient(server.port)
    try:
        client.send(b"V\r")
        assert client.reply() == b"V0101\r"
        client.send(b"N\r")
        assert client.reply() == b"NEMU1\r"
        client.send(b"\x00garbage\xff\rS8\rO\r")
        assert [client.reply(), client.reply(), client.reply()] == [b"\a", b"\r", b"\r"]
        client.send(b"T02020485400000100\r")
        assert client.reply() == b"Z\r"
    finally:
        client.close()
    wait_until(lambda: server.client_count == 0, "the server to drop the closed client", TIMEOUT_S)


def test_raw_clients_exchange_frames_and_listener(server: SlcanBusServer) -> None:
    heard: list[tuple[int, bytes, bool]] = []
    server.add_listener(lambda *args: heard.append(args))
    a, b = RawClient(server.port), RawClient(server.port)
    try:
        for c in (a, b):
            c.send(b"S8\rO\r")
            assert c.reply() == b"\r" and c.reply() == b"\r"
        a.send(b"T02020485400000100\r")
        assert a.reply() == b"Z\r"
        assert b.reply() == b"T02020485400000100\r"
        wait_until(lambda: heard == [(0x02020485, bytes([0, 0, 1, 0]), True)], "the listener", TIMEOUT_S)
        assert server.send(0x02021545, b"\x00\x00\x02\x00")
        assert a.reply() == b.reply() == b"T02021545400000200\r"
    finally:
        a.close()
        b.close()


# --- python-can's real slcan interface -------------------------------------------------------------------------
@pytest.fixture
def python_can_slcan() -> Any:
    """python-can, whose slcan interface opens ``socket://`` channels with pyserial (a project dependency)."""
    import can
    slcan = importlib.import_module("can.interfaces.slcan")
    assert slcan.serial is not None, "pyserial is missing: install the project's dependencies (constraints.txt)"
    return can


def _open_bus(can: Any, server: SlcanBusServer) -> Any:
    return can.Bus(interface="slcan", channel=server.channel, bitrate=1_000_000, sleep_after_open=0)


def _recv(bus: Any, timeout_s: float = TIMEOUT_S) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.2)
        if msg is not None:
            return msg
    raise AssertionError("no frame received")


def test_python_can_buses_exchange_frames_through_the_server(server: SlcanBusServer, python_can_slcan: Any) -> None:
    can = python_can_slcan
    heard: list[tuple[int, bytes, bool]] = []
    server.add_listener(lambda *args: heard.append(args))
    bus1 = _open_bus(can, server)
    bus2 = _open_bus(can, server)
    try:
        wait_until(lambda: server.open_channel_count == 2, "both python-can buses to open", TIMEOUT_S)
        arbitration_id, data = messages.SpeedSet(5, 120.5).to_frame()
        bus1.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))
        msg = _recv(bus2)
        assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id) == (arbitration_id, data, True)
        assert messages.decode(msg.arbitration_id, bytes(msg.data)) == messages.SpeedSet(5, 120.5)
        wait_until(lambda: heard == [(arbitration_id, data, True)], "the in-process listener", TIMEOUT_S)

        reply_id, reply = messages.StatusSpeed(5, -3.25).to_frame()
        assert server.send(reply_id, reply)
        for bus in (bus1, bus2):
            msg = _recv(bus)
            assert (msg.arbitration_id, bytes(msg.data)) == (reply_id, reply)

        assert bus1.get_version(TIMEOUT_S) == (1, 1)
        assert bus1.get_serial_number(TIMEOUT_S) is not None
    finally:
        bus1.shutdown()
        bus2.shutdown()
    wait_until(lambda: server.client_count == 0, "the server to see both buses close", TIMEOUT_S)


def test_python_can_sees_silence_while_the_bus_is_off(server: SlcanBusServer, python_can_slcan: Any) -> None:
    can = python_can_slcan
    heard: list[tuple[int, bytes, bool]] = []
    server.add_listener(lambda *args: heard.append(args))
    bus1 = _open_bus(can, server)
    bus2 = _open_bus(can, server)
    try:
        wait_until(lambda: server.open_channel_count == 2, "both python-can buses to open", TIMEOUT_S)
        server.set_bus_off(True)
        assert not server.send(0x140, b"")
        bus1.send(can.Message(arbitration_id=0x02020485, data=b"\x00\x00\x01\x00", is_extended_id=True))
        assert bus2.recv(timeout=0.3) is None and bus1.recv(timeout=0.3) is None
        server.set_bus_off(False)
        server.drop_rate = 1.0
        assert not server.send(0x140, b"")
        server.drop_rate = 0.0
        assert server.send(0x02021545, b"\x00\x00\x01\x00")
        msg = _recv(bus2)
        assert msg.arbitration_id == 0x02021545  # the frames during the bus-off never arrive
        assert heard == []
    finally:
        bus1.shutdown()
        bus2.shutdown()
