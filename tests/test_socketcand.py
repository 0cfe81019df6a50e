"""The socketcand codec (protocols.socketcand) and SocketcandBusServer against python-can's real
``socketcand`` interface (which needs no extra package)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import can
import pytest
from can.interfaces.socketcand.socketcand import (
    convert_ascii_message_to_can_message,
    convert_can_message_to_ascii_message,
)

from emulators.can_bus import SlcanBusServer, SocketcandBusServer, VirtualCanBus
from protocols.can_frame import CanFrame
from protocols.puma import messages
from protocols.socketcand.codec import (
    SocketcandCommand,
    SocketcandDecoder,
    SocketcandElementError,
    encode_error,
    encode_frame,
    encode_send,
    parse_element,
)
from protocols.socketcand.errors import SocketcandError
from tests.helpers import wait_until

TIMEOUT_S = 10.0


@pytest.mark.parametrize("frame", [CanFrame(0x02020485, b"\x00\x00\x01\x00"), CanFrame(0x02021545, b""),
                                   CanFrame(0x123, b"\x0a\xff", is_extended=False), CanFrame(0x1FFFFFFF, bytes(8))])
def test_send_is_byte_exact_with_python_can(frame: CanFrame) -> None:
    msg = can.Message(arbitration_id=frame.arbitration_id, data=frame.data, is_extended_id=frame.is_extended)
    assert encode_send(frame) == convert_can_message_to_ascii_message(msg).encode()
    assert parse_element(encode_send(frame)) == frame


@pytest.mark.parametrize("frame", [CanFrame(0x02020485, b"\x00\x00\x01\x00"), CanFrame(0x02021545, b""),
                                   CanFrame(0x123, b"\x0a\xff", is_extended=False)])
def test_frames_parse_in_python_can(frame: CanFrame) -> None:
    line = encode_frame(frame, 1234.5)
    assert line.startswith(b"< frame ") and b" 1234.500000 " in line
    msg = convert_ascii_message_to_can_message(line.decode())
    assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id, msg.timestamp) == (
        frame.arbitration_id, frame.data, frame.is_extended, 1234.5)


def test_error_parses_as_an_error_frame() -> None:
    msg = convert_ascii_message_to_can_message(encode_error(0x40, 1.0).decode())
    assert msg.is_error_frame and msg.arbitration_id == 0x40


def test_elements_and_refusals() -> None:
    assert parse_element(b"< open can0 >") == SocketcandCommand("open", ("can0",))
    assert parse_element(b"< rawmode >") == SocketcandCommand("rawmode")
    for bad in (b"< send 0202048 0  >", b"< send 02020485 2 1 >", b"< send 02020485 9 1 2 3 4 5 6 7 8 9 >",
                b"< send 02020485 1 100 >", b"< send 02020485 1 zz >", b"< send 800 0  >", b"open can0", b"<  >",
                b"< send >"):
        with pytest.raises(SocketcandError):
            parse_element(bad)
    with pytest.raises(SocketcandError):
        encode_frame(CanFrame(1, b"", is_remote=True), 0.0)


def test_decoder_resyncs() -> None:
    decoder = SocketcandDecoder()
    stream = b"< open can0 >junk< rawmode >< send 02020485 4 0 0 1 0 >< broken < send 123 1 ff >\n"
    items = [item for byte in stream for item in decoder.feed(bytes([byte]))]
    kinds = [type(item).__name__ for item in items]
    assert kinds == ["SocketcandCommand", "SocketcandElementError", "SocketcandCommand", "CanFrame",
                     "SocketcandElementError", "CanFrame"]
    assert items[3] == CanFrame(0x02020485, b"\x00\x00\x01\x00")
    assert items[5] == CanFrame(0x123, b"\xff", is_extended=False)
    assert isinstance(decoder.feed(b"x" * 300)[0], SocketcandElementError)


@pytest.fixture
def server() -> Iterator[SocketcandBusServer]:
    before = set(threading.enumerate())
    with SocketcandBusServer() as srv:
        yield srv
    leaked = [t for t in set(threading.enumerate()) - before if t.is_alive()]
    assert leaked == [], f"threads left running: {leaked}"


def _open(server: SocketcandBusServer) -> Any:
    return can.Bus(interface="socketcand", host="127.0.0.1", port=server.port, channel="can0")


def _recv(bus: Any) -> Any:
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.2)
        if msg is not None:
            return msg
    raise AssertionError("no frame received")


def test_python_can_socketcand_through_the_server(server: SocketcandBusServer) -> None:
    heard: list[tuple[int, bytes, bool]] = []
    server.add_listener(lambda *args: heard.append(args))
    bus1, bus2 = _open(server), _open(server)
    try:
        wait_until(lambda: server.receiving_client_count == 2, "both buses in raw mode", TIMEOUT_S)
        arbitration_id, data = messages.SpeedSet(4, -55.5).to_frame()
        bus1.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))
        msg = _recv(bus2)
        assert (msg.arbitration_id, bytes(msg.data), msg.is_extended_id) == (arbitration_id, data, True)
        wait_until(lambda: heard == [(arbitration_id, data, True)], "the listener", TIMEOUT_S)
        reply_id, reply = messages.StatusPosition(4, 12.25).to_frame()
        assert server.send(reply_id, reply)
        for bus in (bus1, bus2):
            msg = _recv(bus)
            assert messages.decode(msg.arbitration_id, bytes(msg.data)) == messages.StatusPosition(4, 12.25)

        server.set_bus_off(True)
        for bus in (bus1, bus2):
            msg = _recv(bus)
            assert msg.is_error_frame and msg.arbitration_id == 0x40  # CAN_ERR_BUSOFF
        assert not server.send(reply_id, reply)
        server.set_bus_off(False)
        msg = _recv(bus1)
        assert msg.is_error_frame and msg.arbitration_id == 0x100  # CAN_ERR_RESTARTED
    finally:
        bus1.shutdown()
        bus2.shutdown()
    wait_until(lambda: server.client_count == 0, "the server to see both buses close", TIMEOUT_S)


def test_wrong_channel_is_refused(server: SocketcandBusServer) -> None:
    with pytest.raises(can.CanError):
        can.Bus(interface="socketcand", host="127.0.0.1", port=server.port, channel="can7")
    wait_until(lambda: server.client_count == 0, "the refused client to go", TIMEOUT_S)


def test_slcan_and_socketcand_servers_share_one_bus() -> None:
    bus = VirtualCanBus()
    before = set(threading.enumerate())
    with SocketcandBusServer(bus=bus) as scd, SlcanBusServer(bus=bus) as slc:
        import socket
        raw = socket.create_connection(("127.0.0.1", slc.port), timeout=TIMEOUT_S)
        bus1 = _open(scd)
        try:
            raw.sendall(b"S8\rO\r")
            wait_until(lambda: slc.open_channel_count == 1 and scd.receiving_client_count == 1, "both open", TIMEOUT_S)
            raw.sendall(b"T02020485400000100\r")
            msg = _recv(bus1)
            assert (msg.arbitration_id, bytes(msg.data)) == (0x02020485, b"\x00\x00\x01\x00")
        finally:
            bus1.shutdown()
            raw.close()
    leaked = [t for t in set(threading.enumerate()) - before if t.is_alive()]
    assert leaked == []
