"""A UR client's RTDE conversation with the emulator, every byte built and read here with struct from the
layout of UR's own Python client (RTDE_Python_Client_Library@647788c, cited per package; read from the mirror,
not vendored), none from this project's codec: protocol negotiation, the controller version, an output recipe
at 125 Hz (CB3) or 500 Hz (e-Series), an input recipe, data packages every control tick, input registers the
running URScript program echoes back, pause and start again.

The emulator runs without its clock: a data package leaves when the test steps a tick, so the rate is counted
in ticks, not measured on a wall clock.
"""

from __future__ import annotations

import socket
import struct
from collections.abc import Iterator

import pytest
from helpers import wait_until

from emulators.ur.config import EmulatorConfig
from emulators.ur.emulator import UREmulator
from emulators.ur.joint_source import FirstOrderJointModel

Q0 = (0.1, -1.5, 1.2, -0.5, 0.3, 0.1)
TIMEOUT_S = 10.0

ECHO_PROGRAM = """\
def echo():
  while True:
    write_output_integer_register(24, read_input_integer_register(24))
    write_output_float_register(24, read_input_float_register(24) * 2)
    sync()
  end
end
"""
"""Echoes the input registers 24 (the float doubled) on the output registers, every tick."""

OUTPUTS = ["timestamp", "actual_q", "output_int_register_24", "output_double_register_24", "runtime_state"]
OUTPUT_TYPES = ["DOUBLE", "VECTOR6D", "INT32", "DOUBLE", "UINT32"]
INPUTS = ["input_int_register_24", "input_double_register_24"]
FORMAT = {"DOUBLE": "d", "VECTOR6D": "6d", "INT32": "i", "UINT32": "I"}
"""rtde/serialize.py:179-199: the struct characters of each type."""


def package(command: str, payload: bytes = b"") -> bytes:
    """rtde/rtde.py:284-286: ``>HB`` (size including the 3 header bytes, command) and the payload."""
    return struct.pack(">HB", 3 + len(payload), ord(command)) + payload


class Client:
    """The socket side of UR's client (rtde/rtde.py:305-369 reads whole packages by their size field)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S)
        self.buffer = b""

    def read(self) -> tuple[str, bytes]:
        while len(self.buffer) < 3 or len(self.buffer) < struct.unpack_from(">H", self.buffer)[0]:
            chunk = self.sock.recv(4096)
            assert chunk, "the emulator closed the connection"
            self.buffer += chunk
        size, command = struct.unpack_from(">HB", self.buffer)  # serialize.py:37
        payload, self.buffer = self.buffer[3:size], self.buffer[size:]
        return chr(command), payload

    def ask(self, command: str, payload: bytes = b"") -> bytes:
        """Send a request and return the payload of the reply of the same command, as __sendAndReceive does
        (rtde.py:277-279); text messages in between are skipped."""
        self.sock.sendall(package(command, payload))
        while True:
            got, reply = self.read()
            if got == command:
                return reply

    def close(self) -> None:
        self.sock.close()


@pytest.fixture(params=[("cb3", 125.0, 1), ("e-series", 500.0, 1), ("e-series", 125.0, 4)],
                ids=["cb3-125Hz", "e-series-500Hz", "e-series-125Hz"])
def setup(request: pytest.FixtureRequest) -> Iterator[tuple[UREmulator, Client, float, int]]:
    series, frequency, every = request.param
    config = EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, series=series, q0=Q0)
    emu = UREmulator(config, FirstOrderJointModel(Q0, tau_s=0.0)).start(clock=False)
    emu.controller.power_on()
    emu.controller.brake_release()
    assert emu.run_script(ECHO_PROGRAM), emu.scripts_refused
    client = Client(emu.rtde_port)
    try:
        yield emu, client, frequency, every
    finally:
        client.close()
        emu.close()


def test_a_ur_client_negotiates_subscribes_reads_writes_pauses_and_starts_again(
        setup: tuple[UREmulator, Client, float, int]) -> None:
    emu, client, frequency, every = setup
    # negotiate_protocol_version: ">H" 2, the reply a ReturnValue ">B" (rtde.py:139-145, serialize.py:57)
    assert client.ask("V", struct.pack(">H", 2)) == b"\x01"
    # get_controller_version: empty request, four uint32 (rtde.py:117-136, serialize.py:47)
    major, _minor, _bugfix, _build = struct.unpack(">IIII", client.ask("v"))
    assert major == (3 if emu.config.series == "cb3" else 5)
    # send_output_setup: ">d" frequency and the names; the reply the recipe id and the types (rtde.py:163-178,
    # serialize.py:168-177)
    reply = client.ask("O", struct.pack(">d", frequency) + ",".join(OUTPUTS).encode())
    output_id, types = reply[0], reply[1:].decode().split(",")
    assert types == OUTPUT_TYPES and output_id >= 1
    # send_input_setup: the names; the reply the recipe id and the types (rtde.py:147-161)
    reply = client.ask("I", ",".join(INPUTS).encode())
    input_id, types = reply[0], reply[1:].decode().split(",")
    assert types == ["INT32", "DOUBLE"] and input_id >= 1
    assert client.ask("S") == b"\x01"  # send_start: ReturnValue (rtde.py:180-188)

    data_format = ">B" + "".join(FORMAT[t] for t in OUTPUT_TYPES)  # serialize.py:178, 210-211

    def data() -> dict[str, object]:
        command, payload = client.read()
        assert command == "U"
        values = struct.unpack(data_format, payload)
        assert values[0] == output_id
        return {"timestamp": values[1], "actual_q": values[2:8], "output_int_register_24": values[8],
                "output_double_register_24": values[9], "runtime_state": values[10]}

    def tick_until_data() -> tuple[int, dict[str, object]]:
        """Step ticks until a data package comes: (ticks stepped, its values)."""
        for n in range(1, every + 1):
            emu.step()
            if n % every == 0 or every == 1:
                return n, data()
        raise AssertionError("unreachable")

    dt_s = 1.0 / emu.config.control_rate_hz
    stamps = []
    for _ in range(10):
        ticks, values = tick_until_data()
        assert ticks == every  # one package every 1 / frequency: every tick at the full rate
        stamps.append(values["timestamp"])
        assert values["actual_q"] == pytest.approx(Q0, abs=1e-12) and values["runtime_state"] == 2  # PLAYING
    assert [round((b - a) / dt_s) for a, b in zip(stamps, stamps[1:], strict=False)] == [every] * 9

    # An input package: recipe id first, then the values (serialize.py:129-142, 206-208; rtde.py:200-208).
    client.sock.sendall(package("U", struct.pack(">Bid", input_id, 4242, 0.3125)))
    wait_until(lambda: emu.controller.input_value("input_int_register_24") == 4242, "the input registers",
               timeout_s=TIMEOUT_S)
    _, values = tick_until_data()
    assert values["output_int_register_24"] == 4242 and values["output_double_register_24"] == 0.625  # echoed

    # send_pause: ReturnValue (rtde.py:190-198); no data package while paused, then start again.
    assert client.ask("P") == b"\x01"
    paused_at = values["timestamp"]
    assert isinstance(paused_at, float)
    emu.step(5 * every)
    assert client.ask("S") == b"\x01"
    _, values = tick_until_data()
    # The first package after the restart is the next due after the 5 paused periods: none was sent meanwhile.
    assert round((values["timestamp"] - paused_at) / dt_s) == 6 * every  # type: ignore[operator]
