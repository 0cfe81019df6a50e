"""``can_interface: slcan_tcp`` (drivers.ridgeback.slcan_tcp_bus): SLCAN over TCP read in chunks, each frame stamped
with its arrival at the adapter, against the emulated bus's SLCAN server."""

from __future__ import annotations

import time

import can
import pytest
from helpers import wait_until

from drivers.ridgeback.slcan_tcp_bus import AdapterClock, SlcanTcpBus, parse_channel
from emulators.can_bus import SlcanBusServer
from protocols.can_frame import CanFrame


def test_the_adapter_clock_learns_its_offset_from_the_quickest_delivery() -> None:
    clock = AdapterClock()
    # the adapter's counter is 12 345.6 s behind the local clock, modulo a minute; deliveries take 1-3 ms
    def stamp(local_s: float) -> int:
        return int((local_s - 12345.6) * 1000) % 60000

    assert clock.arrival(stamp(100.000), 100.003) == pytest.approx(100.003)  # the first: taken as prompt
    assert clock.arrival(stamp(100.010), 100.011) == pytest.approx(100.011)  # quicker: the offset moves
    assert clock.arrival(stamp(100.020), 100.523) == pytest.approx(100.020, abs=0.002)  # read 0.5 s late
    assert clock.arrival(stamp(159.990), 160.0105) == pytest.approx(159.990, abs=0.002)  # across the rollover
    assert clock.arrival(stamp(160.002), 160.003) == pytest.approx(160.002, abs=0.002)


def test_channels() -> None:
    assert parse_channel("socket://127.0.0.1:29537") == ("127.0.0.1", 29537)
    assert parse_channel("localhost:1") == ("localhost", 1)
    for bad in ("can0", "socket://127.0.0.1", "socket://:12", "127.0.0.1:99999"):
        with pytest.raises(can.CanInitializationError):
            parse_channel(bad)


def test_frames_both_ways_with_the_adapters_timestamps() -> None:
    with SlcanBusServer() as server:
        seen: list[tuple[int, bytes]] = []
        server.add_listener(lambda i, d, e: seen.append((i, d)))
        bus = SlcanTcpBus(server.channel)
        try:
            wait_until(lambda: server.open_channel_count == 1, "the channel open", timeout_s=10.0)
            bus.send(can.Message(arbitration_id=0x02020485, data=b"\x00\x00\x01\x00", is_extended_id=True))
            bus.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
            wait_until(lambda: len(seen) == 2, "the frames on the bus", timeout_s=10.0)
            assert seen == [(0x02020485, b"\x00\x00\x01\x00"), (0x123, b"\x01")]
            before = time.time()
            for k in range(200):  # a burst: read in chunks, each frame stamped at the adapter
                server.send(0x02021545, bytes([k, 0, 0, 0]))
            got = []
            while len(got) < 200:
                message = bus.recv(timeout=5.0)
                assert message is not None, len(got)
                got.append(message)
            assert [m.data[0] for m in got] == list(range(200))
            assert all(m.is_extended_id and m.dlc == 4 for m in got)
            assert all(before - 0.01 <= m.timestamp <= time.time() + 0.01 for m in got)
            assert bus.recv(timeout=0.05) is None
            assert bus.skipped_lines == 0  # the acks and the empty replies are not counted
            server.send(0x02021545, CanFrame(0x02021545, b"\x01").data)
            message = bus.recv(timeout=5.0)
            assert message is not None and message.data == b"\x01"
        finally:
            bus.shutdown()


def test_an_unreachable_adapter_and_a_closed_connection() -> None:
    server = SlcanBusServer()
    channel = server.channel
    bus = SlcanTcpBus(channel)
    wait_until(lambda: server.open_channel_count == 1, "the channel open", timeout_s=10.0)
    server.close()
    with pytest.raises(can.CanOperationError):
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            bus.recv(timeout=0.1)
    bus.shutdown()
    with pytest.raises(can.CanInitializationError):
        SlcanTcpBus(channel)
    with pytest.raises(can.CanInitializationError, match="bitrate"):
        SlcanTcpBus(channel, bitrate=123)
