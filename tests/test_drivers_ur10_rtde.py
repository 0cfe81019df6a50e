"""The UR10 ``rtde`` backend against the UR controller emulator, and the emulator's htmpc_speedj program.

The emulator runs without its clock (``start(clock=False)``): a data package leaves only when the test steps
a control tick, and each command is waited for in the emulator's input registers before the next tick, so
the arm's motion is the same tick for tick on a loaded machine. Waits on the backend's threads poll with a
generous timeout; no test asserts a duration.
"""

from __future__ import annotations

import logging
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from drivers.errors import DriverError
from drivers.ur10.backend import ARM_BACKENDS, ArmReading
from drivers.ur10.config import UR10Config
from drivers.ur10.rtde_backend import (
    OUTPUT_FIELDS,
    SPEEDJ_ACCEL_RAD_S2,
    STOP_ACCEL_RAD_S2,
    PackageSkips,
    RTDEArmBackend,
    connect,
    send_script,
)
from drivers.ur10.rtde_settings import RTDESettings
from drivers.ur10.urscript import speedj_program
from emulators.ur.config import EmulatorConfig
from emulators.ur.emulator import UREmulator
from emulators.ur.joint_source import FirstOrderJointModel
from emulators.ur.modes import RobotMode, RuntimeState, SafetyMode
from emulators.ur.program import compile_script
from emulators.ur.urscript.errors import CompileError
from htmpc_stack.runtime.clock_mapping import ClockMapping
from protocols.rtde import (
    ControllerVersion,
    PacketReader,
    Sender,
    SetupInputs,
    SetupInputsReply,
    decode_payload,
    encode,
)
from stackbase.errors import ConfigError, DeviceError

Q0 = (1.0, -1.5, 1.2, -0.5, 0.3, 0.1)
DT_S = 1.0 / 125.0
WAIT_S = 30.0
LOG = logging.getLogger("test_drivers_ur10_rtde")


def wait_for(predicate: Callable[[], Any], what: str, timeout_s: float = WAIT_S) -> Any:
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.002)


@contextmanager
def running_emulator(**settings: Any) -> Iterator[UREmulator]:
    """An emulator without its clock, the arm powered and its brakes released, no program running."""
    config = EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, q0=Q0, unlock_delay_s=0.0, **settings)
    emu = UREmulator(config, FirstOrderJointModel(Q0, tau_s=0.0)).start(clock=False)
    emu.controller.power_on()
    emu.controller.brake_release()
    try:
        yield emu
    finally:
        emu.close()


@pytest.fixture
def emulator() -> Iterator[UREmulator]:
    with running_emulator() as emu:
        yield emu


class Arm:
    """The backend under test with its announced readings."""

    def __init__(self, emu: UREmulator, **settings: Any) -> None:
        self.emu = emu
        c = emu.config  # fixed ports are known before the emulator has started
        ports = {"rtde_port": c.rtde_port or emu.rtde_port, "secondary_port": c.secondary_port or emu.secondary_port,
                 "dashboard_port": c.dashboard_port or emu.dashboard_port}
        self.config = UR10Config(name="ur10", backend="rtde",
                                 backend_settings={"connect_timeout_s": 10.0, **ports, **settings})
        self.rtde = RTDESettings.of(self.config)
        self.backend = RTDEArmBackend(SimpleNamespace(log=LOG), self.config)  # type: ignore[arg-type]
        self.readings: list[ArmReading] = []
        self.backend.on_reading(self.readings.append)

    def tick(self, n: int = 1) -> None:
        """Step the emulator ``n`` ticks, each time waiting until the backend has the new package."""
        for _ in range(n):
            before = len(self.readings)
            self.emu.step()
            wait_for(lambda b=before: len(self.readings) > b, "the data package")  # type: ignore[misc]

    def command(self, qd: tuple[float, ...], ticks: int) -> None:
        """Send ``qd`` before each of ``ticks`` ticks, as the driver does, each applied before the tick."""
        counter = self.emu.controller.input_value(self.backend.counter_field)
        for _ in range(ticks):
            self.backend.send(np.array(qd))
            counter = self.backend.counter
            wait_for(lambda c=counter: self.emu.controller.input_value(self.backend.counter_field) == c,
                     "the command in the registers")
            self.tick()
        del counter

    def until_commanding(self, timeout_s: float = WAIT_S) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.backend.commanding:
                return
            self.tick()
            time.sleep(0.005)  # the program goes over the secondary port meanwhile
        raise AssertionError(f"backend never started commanding: {self.backend.fault()}")

    def close(self) -> None:
        self.backend.close()


@pytest.fixture
def arm(emulator: UREmulator) -> Iterator[Arm]:
    a = Arm(emulator)
    try:
        yield a
    finally:
        a.close()


# -- the program: file, fields, recognition --------------------------------------------------------------------


def _program(**overrides: Any) -> str:
    fields: dict[str, Any] = {"speed_register": 24, "counter_register": 24, "watchdog_s": 0.1,
                              "stop_accel_rad_s2": 4.0, "backstop_s": 1.0}
    return speedj_program(**{**fields, **overrides})


def test_the_program_file_is_filled_and_compiles_in_the_emulator() -> None:
    text = _program(speed_register=30, counter_register=31, watchdog_s=0.25)
    assert "{{" not in text
    assert "speedj(qd, accel, STEP_S)" in text and "stopj(STOP_ACCEL)" in text and "get_steptime()" in text
    assert 'rtde_set_watchdog("input_int_register_31", BACKSTOP_HZ, "stop")' in text
    compiled = compile_script(text)
    assert compiled.program.name == "htmpc_speedj" and set(compiled.threads) == set()  # one loop, no thread


@pytest.mark.parametrize(("script", "why"), [
    ("movej([0, 0, 0, 0, 0, 0])\n", "unknown function 'movej'"),
    ("def htmpc_speedj():\n  SPEED_REG = {{SPEED_REG}}\nend\n", "line 2: unexpected character"),
    ("def f():\n  x = p[0, 0, 0, 0, 0, 0]\nend\n", "line 2: syntax error"),
    ("def f():\n  while True:\n    sync()\nend\n", "missing 'end'"),
])
def test_the_emulator_refuses_a_script_outside_its_urscript_subset(script: str, why: str) -> None:
    with pytest.raises(CompileError, match=why):
        compile_script(script)


def test_a_refused_script_is_reported_over_rtde_as_an_error(emulator: UREmulator) -> None:
    reader, sock = PacketReader(), socket.create_connection(("127.0.0.1", emulator.rtde_port), timeout=10.0)
    try:
        wait_for(lambda: emulator.rtde is not None and emulator.rtde.sessions(), "the RTDE session")
        send_script("127.0.0.1", emulator.secondary_port, "movej([0, 0, 0, 0, 0, 0])\n", 10.0)
        wait_for(lambda: emulator.scripts_refused, "the refusal")
        frames: list[tuple[int, bytes]] = []
        while not frames:
            frames = reader.feed(sock.recv(4096))
        message = decode_payload(*frames[0], Sender.CONTROLLER, 1)
        assert "unknown function 'movej'" in message.message and message.level <= 1  # type: ignore[union-attr]
        assert emulator.controller.runtime_state is RuntimeState.STOPPED
    finally:
        sock.close()


# -- settings ----------------------------------------------------------------------------------------------------


def test_rtde_settings_are_checked_and_the_backend_is_registered() -> None:
    config = RTDESettings.of(UR10Config(name="ur10", backend="rtde"))
    assert (config.host, config.rtde_port, config.secondary_port, config.program) == ("127.0.0.1", 30004, 30002,
                                                                                      "send")
    assert ARM_BACKENDS.load("rtde") is RTDEArmBackend and ARM_BACKENDS.settings_class("rtde") is RTDESettings
    assert (config.dashboard_port, config.use_dashboard, config.auto_power_on, config.startup_timeout_s,
            config.echo_timeout_s) == (29999, True, False, 30.0, 1.0)
    for bad in ({"program": "upload"}, {"register": 23}, {"register": 42}, {"program_watchdog_s": 0.01},
                {"rtde_rate_hz": 0.0}, {"resume_after_fault": "yes"}, {"host": ""}, {"echo_timeout_s": 0.05},
                {"dashboard_port": 0}, {"use_dashboard": 1}, {"auto_power_on": "true"}, {"startup_timeout_s": 0.0},
                {"auto_power_on": True, "use_dashboard": False}):
        with pytest.raises(ConfigError, match=f"^rtde\\.{next(iter(bad))}[ :]"):
            UR10Config(name="ur10", backend="rtde", backend_settings=bad)


# -- against the emulator ----------------------------------------------------------------------------------------


def test_a_joint_speed_step_is_executed_at_the_commanded_speed(arm: Arm) -> None:
    arm.until_commanding()
    program = arm.emu.controller.program
    assert program is not None and program.interpreter.globals["WATCHDOG_S"] == arm.rtde.program_watchdog_s
    q_start = np.array(arm.readings[-1].q)
    qd = (0.2, 0.0, -0.1, 0.0, 0.0, 0.3)
    arm.command(qd, ticks=50)
    last = arm.readings[-1]
    np.testing.assert_allclose(last.qd, qd, atol=1e-9)  # the speedj ramp (3.2 rad/s^2) is over after 12 ticks
    ramp_s = max(abs(v) for v in qd) / SPEEDJ_ACCEL_RAD_S2
    expected = q_start + np.array(qd) * (50 * DT_S - ramp_s / 2)
    np.testing.assert_allclose(last.q, expected, atol=2 * 0.3 * DT_S)
    assert arm.backend.echo == arm.backend.counter  # the program acted on the last command
    stamps = [r.stamp_ns for r in arm.readings]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert arm.backend.clock.offset_ns is not None and arm.backend.clock.jitter_ns is not None
    assert arm.backend.fault() is None


def test_the_counter_watchdog_stops_the_arm_when_the_driver_stops_sending(arm: Arm) -> None:
    arm.until_commanding()
    qd = (0.0, 0.5, 0.0, 0.0, 0.0, 0.0)
    arm.command(qd, ticks=30)
    assert arm.readings[-1].qd[1] == pytest.approx(0.5)
    watchdog_ticks = round(arm.rtde.program_watchdog_s / DT_S)
    arm.tick(watchdog_ticks - 1)  # no command: the arm holds its speed until the watchdog time
    assert arm.readings[-1].qd[1] == pytest.approx(0.5)
    arm.tick(40)
    speeds = [r.qd[1] for r in arm.readings[-42:]]
    assert speeds[-1] == 0.0
    steps = np.diff(speeds)
    assert np.all(steps <= 1e-12) and np.min(steps) >= -STOP_ACCEL_RAD_S2 * DT_S - 1e-9  # within the bound
    program = arm.emu.controller.program
    assert program is not None and program.stopping and program.stops == 1


def test_a_protective_stop_stops_commanding_and_is_reported_in_the_robots_words(arm: Arm) -> None:
    arm.until_commanding()
    arm.command((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=5)
    arm.emu.protective_stop()
    arm.tick()
    fault = wait_for(lambda: (f := arm.backend.fault()) and "emulated fault" in f and "PROTECTIVE_STOP" in f and f,
                     "the robot's words")
    assert "Protective stop: emulated fault" in fault and "PROTECTIVE_STOP" in fault
    assert not arm.backend.commanding
    sent = arm.backend.sent_packages
    arm.backend.send(np.full(6, 0.1))
    assert arm.backend.sent_packages == sent  # no command goes out
    # Cleared on the robot: resume_after_fault is false, so the driver does not command again.
    assert arm.emu.controller.unlock_protective_stop()
    assert arm.emu.controller.play()
    arm.tick(20)
    assert not arm.backend.commanding and arm.backend.fault() is not None
    assert arm.backend.sent_packages == sent


def test_after_a_protective_stop_the_driver_resumes_once_the_robot_is_ready_if_allowed(emulator: UREmulator) -> None:
    arm = Arm(emulator, resume_after_fault=True)
    try:
        arm.until_commanding()
        emulator.protective_stop()
        arm.tick(3)
        wait_for(lambda: not arm.backend.commanding, "the fault")
        arm.tick(10)
        assert not arm.backend.commanding  # still in a protective stop: not ready
        assert emulator.controller.unlock_protective_stop()
        arm.until_commanding()  # the program is sent again and plays
        assert emulator.controller.runtime_state is RuntimeState.PLAYING
        arm.command((0.0, 0.0, 0.0, 0.0, 0.2, 0.0), ticks=20)
        assert arm.readings[-1].qd[4] == pytest.approx(0.2)
    finally:
        arm.close()


def test_reconnect_after_a_dropped_connection(emulator: UREmulator) -> None:
    arm = Arm(emulator, resume_after_fault=True, reconnect_period_s=0.05)
    try:
        arm.until_commanding()
        arm.command((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=5)
        emulator.disconnect_clients()
        wait_for(lambda: (f := arm.backend.fault()) and "connection" in f, "the lost connection")
        assert not arm.backend.commanding
        count = len(arm.readings)
        # Nothing stale is announced while disconnected; after the reconnection readings flow again.
        wait_for(lambda: arm.backend.protocol_version is not None, "the reconnection")  # set up and started
        assert len(arm.readings) == count
        arm.until_commanding()
        arm.command((0.0, -0.2, 0.0, 0.0, 0.0, 0.0), ticks=20)
        assert arm.readings[-1].qd[1] == pytest.approx(-0.2)
        assert arm.backend.fault() is None
    finally:
        arm.close()


def test_an_emergency_stop_and_a_stopped_program_are_faults(arm: Arm) -> None:
    arm.until_commanding()
    arm.emu.controller.stop()  # the operator stops the program on the pendant
    arm.tick()
    wait_for(lambda: (f := arm.backend.fault()) and "program STOPPED" in f, "the stopped program")
    assert not arm.backend.commanding
    arm.emu.emergency_stop()
    arm.tick()
    fault = wait_for(lambda: (f := arm.backend.fault()) and "emergency stop" in f and f, "the e-stop words")
    assert "ROBOT_EMERGENCY_STOP" in fault and "program STOPPED" in fault  # the first fault, then the robot's


@pytest.mark.parametrize(("code", "name"), [(14, "TP_THREE_POSITION_ENABLING_STOP"), (16, "IMMI_SAFEGUARD_STOP"),
                                            (19, "PROFISAFE_SAFEGUARD_STOP"), (22, "SAFETY_API_SAFEGUARD_STOP"),
                                            (23, "IO_PLANE_STOP")])
def test_an_e_series_safety_stop_is_a_named_fault(code: int, name: str) -> None:
    # The codes and names of Universal_Robots_ROS2_Driver@696e1a7b ur_dashboard_msgs/msg/SafetyStatus.msg:14-22.
    with running_emulator(series="e-series") as emu:
        arm = Arm(emu, rtde_rate_hz=500.0)
        try:
            arm.until_commanding()
            emu.safety_stop(SafetyMode(code))
            arm.tick()
            fault = wait_for(lambda: arm.backend.fault(), "the fault")
            assert f"safety mode {name}" in fault and not arm.backend.commanding
        finally:
            arm.close()


def _with_trailing_bytes(package: bytes, extra: bytes) -> bytes:
    """``package`` with ``extra`` bytes after its payload and its size field (uint16, header included) grown."""
    return struct.pack(">H", len(package) + len(extra)) + package[2:] + extra


def _odd_packages(emu: UREmulator) -> dict[str, bytes]:
    """Packages as the RTDE guide lays them out (uint16 size incl. the 3-byte header, uint8 type, payload),
    built here from that layout, not from the project's codec."""
    session = emu.rtde.sessions()[0]  # type: ignore[union-attr]
    data_package = session.due(0)  # the driver's output recipe, as the emulator sends it each tick
    text = b"\x02hi\x03emu\x02"  # protocol 2: uint8 length + message, uint8 length + source, uint8 level
    return {
        "unknown type": struct.pack(">HB", 3 + 4, ord("X")) + b"\x00\x01\x02\x03",
        "text level 7": struct.pack(">HB", 3 + len(text), ord("M")) + text[:-1] + b"\x07",
        "text with trailing bytes": _with_trailing_bytes(struct.pack(">HB", 3 + len(text), ord("M")) + text, b"\0\0"),
        "data with trailing bytes": _with_trailing_bytes(data_package, b"\xff" * 5),
    }


@pytest.mark.parametrize("kind", ["unknown type", "text level 7", "text with trailing bytes",
                                  "data with trailing bytes"])
def test_an_odd_package_is_logged_and_skipped_never_a_dropped_connection(
        arm: Arm, kind: str, caplog: pytest.LogCaptureFixture) -> None:
    # UR's client logs an unknown package type and goes on (RTDE_Python_Client_Library@647788c rtde/rtde.py:274-275),
    # has no branch for a level outside 0-3 (rtde.py:443-451), and reads with struct.unpack_from, which leaves
    # trailing bytes unread (rtde/serialize.py:85-94, 211); Universal_Robots_Client_Library@c5d1e26c
    # src/rtde/rtde_parser.cpp:149-154 logs a package "not parsed completely" and skips it.
    arm.until_commanding()
    arm.emu.send_raw(_odd_packages(arm.emu)[kind])
    wait_for(lambda: getattr(arm.backend, "skipped_packages", 0) or arm.backend.fault(), "the package handled")
    assert arm.backend.fault() is None, arm.backend.fault()
    arm.command((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=20)
    assert arm.readings[-1].qd[0] == pytest.approx(0.1)
    assert arm.backend.commanding and arm.backend.fault() is None, arm.backend.fault()
    assert arm.backend.skipped_packages == 1
    assert "skipped" in caplog.text


OUTPUT_TYPES = b"DOUBLE,VECTOR6D,VECTOR6D,INT32,INT32,UINT32,INT32"
"""The RTDE guide's types of OUTPUT_FIELDS and the counter echo (output_int_register_24), in that order."""


@contextmanager
def scripted_controller(version: tuple[int, int, int, int], before_each_reply: bytes = b"") -> Iterator[int]:
    """A one-connection RTDE server on 127.0.0.1 answering the set-up in protocol 2, each reply built here from the
    RTDE guide's layout (RTDE_Python_Client_Library@647788c rtde/serialize.py:37 header >HB, :47 version >IIII,
    :57 >B success, :176-177 recipe id then the comma-separated types) and preceded by ``before_each_reply``;
    yields its port. Every request is answered in order; the connection stays open until the test ends."""
    listener = socket.create_server(("127.0.0.1", 0))
    done = threading.Event()

    def answer(kind: int) -> bytes:
        payload = {ord("V"): b"\x01", ord("v"): struct.pack(">IIII", *version), ord("O"): b"\x01" + OUTPUT_TYPES,
                   ord("I"): b"\x01" + b",".join([b"DOUBLE"] * 7 + [b"INT32"]), ord("S"): b"\x01"}[kind]
        return before_each_reply + struct.pack(">HB", 3 + len(payload), kind) + payload

    def serve() -> None:
        try:
            connection, _ = listener.accept()
        except OSError:
            return
        with connection:
            connection.settimeout(0.2)
            buffer = b""
            while not done.is_set():
                try:
                    chunk = connection.recv(4096)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not chunk:
                    return
                buffer += chunk
                while len(buffer) >= 3 and len(buffer) >= struct.unpack_from(">H", buffer)[0]:
                    size, kind = struct.unpack_from(">HB", buffer)
                    buffer = buffer[size:]
                    if kind != ord("U"):
                        connection.sendall(answer(kind))

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1]
    finally:
        done.set()
        listener.close()
        thread.join(timeout=10.0)


def test_a_package_not_understood_during_set_up_is_skipped() -> None:
    unknown = struct.pack(">HB", 3 + 2, ord("X")) + b"\x00\x00"
    skips = PackageSkips(LOG)
    inputs = (*(f"input_double_register_{24 + i}" for i in range(7)), "input_int_register_24")
    with scripted_controller((3, 15, 7, 106331), before_each_reply=unknown) as port:
        conn = connect("127.0.0.1", port, outputs=(*OUTPUT_FIELDS, "output_int_register_24"), inputs=inputs,
                       frequency_hz=125.0, timeout_s=10.0, log=LOG, skips=skips)
        conn.close()
    assert (conn.version, conn.controller.major) == (2, 3)
    assert skips.count == 5  # one before each of the five replies (V v O I S)


@pytest.mark.parametrize(("version", "rate_hz", "maximum"), [((3, 15, 7, 106331), 126.0, "125"),
                                                             ((3, 15, 7, 106331), 500.0, "125"),
                                                             ((5, 11, 1, 108318), 500.5, "500")])
def test_a_rate_above_the_controllers_maximum_is_refused_naming_both(
        version: tuple[int, int, int, int], rate_hz: float, maximum: str) -> None:
    # The maxima: Universal_Robots_Client_Library@c5d1e26c include/ur_client_library/rtde/rtde_client.h:345-346
    # (CB3 125 Hz, e-Series 500 Hz), chosen by the controller's major version (src/rtde/rtde_client.cpp:306-323).
    inputs = (*(f"input_double_register_{24 + i}" for i in range(7)), "input_int_register_24")
    with scripted_controller(version) as port, pytest.raises(DriverError) as info:
        connect("127.0.0.1", port, outputs=(*OUTPUT_FIELDS, "output_int_register_24"), inputs=inputs,
                frequency_hz=rate_hz, timeout_s=10.0, log=LOG)
    assert f"rtde_rate_hz {rate_hz:g} Hz" in str(info.value) and f"maximum {maximum} Hz" in str(info.value)


def test_a_cb3_asked_for_500_hz_fails_the_start_at_once() -> None:
    with running_emulator() as emu, pytest.raises(DriverError, match=r"rtde_rate_hz 500 Hz .* maximum 125 Hz"):
        Arm(emu, rtde_rate_hz=500.0)


def _ticks_until_it_slows(arm: Arm, joint: int) -> int:
    """Ticks without a command until the arm's speed on ``joint`` drops."""
    start = arm.readings[-1].qd[joint]
    for n in range(1, 2000):
        arm.tick()
        if arm.readings[-1].qd[joint] < start - 1e-12:
            return n
    raise AssertionError("the arm never slowed down")


def test_the_program_takes_its_step_from_the_controller_on_polyscope_x() -> None:
    # PolyScope X (controller major version 10) runs at 2 ms: the watchdog time must stay program_watchdog_s in
    # seconds, which only get_steptime() (as external_control.urscript:5 takes it, Universal_Robots_Client_Library
    # @c5d1e26c) knows; the driver cannot tell the step from a version it has not seen.
    with running_emulator(series="e-series", controller_version=ControllerVersion(10, 11, 0, 0)) as emu:
        arm = Arm(emu, rtde_rate_hz=500.0, use_dashboard=False)
        try:
            arm.until_commanding()
            arm.command((0.2, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=100)
            held = _ticks_until_it_slows(arm, 0)
            assert abs(held * 0.002 - arm.rtde.program_watchdog_s) <= 0.004, held  # 0.1 s at 2 ms a tick
        finally:
            arm.close()


def test_the_watchdog_stops_the_arm_at_the_ros_drivers_stopj_deceleration(arm: Arm) -> None:
    # 4 rad/s^2 on the leading axis: Universal_Robots_Client_Library@c5d1e26c resources/external_control.urscript:13
    # (STOPJ_ACCELERATION, used by every stopj of the ROS driver's program), harder than the 2.16 rad/s^2 before.
    arm.until_commanding()
    arm.command((0.0, 0.0, 0.0, 0.0, 0.0, 1.0), ticks=60)
    _ticks_until_it_slows(arm, 5)
    arm.tick(40)
    speeds = [r.qd[5] for r in arm.readings[-42:]]
    assert speeds[-1] == 0.0
    assert max(-np.diff(speeds)) == pytest.approx(4.0 * DT_S)


def test_the_controller_side_rtde_watchdog_on_the_counter_stops_the_program_as_a_backstop(emulator: UREmulator) -> None:
    arm = Arm(emulator, controller_watchdog_s=0.5)
    try:
        arm.until_commanding()
        arm.command((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=5)
        (watchdog,) = emulator.controller.watchdogs  # rtde_set_watchdog, armed by the first command
        assert (watchdog.name, watchdog.min_frequency_hz, watchdog.action) == ("input_int_register_24", 2.0, "stop")
        arm.tick(round(0.5 / DT_S) - 2)
        assert emulator.controller.runtime_state is RuntimeState.PLAYING  # the program's own watchdog stopped it
        arm.tick(4)
        assert emulator.controller.runtime_state is RuntimeState.STOPPED
        fault = wait_for(lambda: arm.backend.fault(), "the fault")
        assert "program STOPPED" in fault and "input_int_register_24 not updated" in fault, fault
    finally:
        arm.close()


def test_a_controller_with_protocol_1_only_is_spoken_to_in_protocol_1() -> None:
    with running_emulator(max_protocol=1) as emu:
        arm = Arm(emu)
        try:
            assert arm.backend.protocol_version == 1  # version 2 refused: the client fell back
            arm.until_commanding()
            arm.command((0.1, 0.1, 0.0, 0.0, 0.0, 0.0), ticks=20)
            assert arm.readings[-1].qd[:2] == pytest.approx((0.1, 0.1))
        finally:
            arm.close()


def test_an_e_series_controller_at_500_hz() -> None:
    with running_emulator(series="e-series") as emu:
        arm = Arm(emu, rtde_rate_hz=500.0)
        try:
            arm.until_commanding()
            program = emu.controller.program
            assert program is not None and program.interpreter.globals["STEP_S"] == pytest.approx(0.002)
            arm.command((0.0, 0.0, 0.0, 0.4, 0.0, 0.0), ticks=100)
            assert arm.readings[-1].qd[3] == pytest.approx(0.4)
            steps = np.diff([r.stamp_ns for r in arm.readings[-50:]])
            assert np.all(steps > 0)
        finally:
            arm.close()


def test_an_e_series_in_local_mode_is_said_on_the_status_and_commanded_once_in_remote() -> None:
    with running_emulator(series="e-series", remote_control=False) as emu:
        arm = Arm(emu, rtde_rate_hz=500.0)
        try:
            fault = arm.backend.fault()
            assert fault is not None and "Local mode" in fault and "Remote Control" in fault, fault
            wait_for(lambda: (arm.tick(), emu.scripts_ignored >= 1)[1], "the program sent and ignored")
            assert not arm.backend.commanding and emu.controller.program is None
            assert "Local mode" in (arm.backend.fault() or "")
            emu.controller.set_remote_control(True)  # on the pendant
            arm.until_commanding()  # the program, sent again, now runs
            assert arm.backend.fault() is None
            arm.command((0.0, 0.1, 0.0, 0.0, 0.0, 0.0), ticks=20)
            assert arm.readings[-1].qd[1] == pytest.approx(0.1)
        finally:
            arm.close()


def test_auto_power_on_in_local_mode_waits_saying_why(caplog: pytest.LogCaptureFixture) -> None:
    with powered_off_emulator(series="e-series", remote_control=False) as emu:
        arm = Arm(emu, rtde_rate_hz=500.0, auto_power_on=True)  # no DeviceError: "power on" is not tried
        try:
            assert emu.controller.robot_mode is RobotMode.POWER_OFF
            fault = arm.backend.fault()
            assert fault is not None and "Local mode" in fault
            assert "Local mode" in caplog.text
        finally:
            arm.close()


def test_a_cb3_has_no_local_mode_and_its_safety_query_falls_back(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger=LOG.name)
    with running_emulator() as emu:
        arm = Arm(emu)
        try:
            assert "safety status NORMAL" in caplog.text and "Local mode" not in caplog.text
            arm.until_commanding()
        finally:
            arm.close()


def test_program_running_on_the_pendant_is_not_sent(emulator: UREmulator) -> None:
    emulator.controller.load_program(compile_script(_program()))
    arm = Arm(emulator, program="running")
    try:
        arm.tick(5)
        assert not arm.backend.commanding  # loaded, not playing
        assert emulator.controller.play()
        arm.until_commanding()
        arm.command((0.0, 0.0, 0.3, 0.0, 0.0, 0.0), ticks=20)
        assert arm.readings[-1].qd[2] == pytest.approx(0.3)
        assert emulator.scripts_refused == []
    finally:
        arm.close()


def test_a_pendant_program_that_does_not_echo_the_counter_is_a_fault(emulator: UREmulator) -> None:
    arm = Arm(emulator, program="running")
    try:
        assert emulator.controller.play()  # some other program plays: nothing reads the registers
        arm.until_commanding()
        deadline = time.monotonic() + WAIT_S
        while arm.backend.commanding:
            assert time.monotonic() < deadline, "the missing echo was not noticed"
            arm.command((0.1, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=1)
            time.sleep(0.01)
        fault = arm.backend.fault()
        assert fault is not None and "does not echo the command counter" in fault
        assert arm.readings[-1].qd == (0.0,) * 6  # never moved
    finally:
        arm.close()


def test_input_fields_in_use_are_a_clear_error(emulator: UREmulator) -> None:
    other = socket.create_connection(("127.0.0.1", emulator.rtde_port), timeout=10.0)
    try:
        other.sendall(encode(SetupInputs(("input_double_register_27",)), 1))
        reader: PacketReader = PacketReader()
        frames: list[tuple[int, bytes]] = []
        while not frames:
            frames = reader.feed(other.recv(4096))
        assert isinstance(decode_payload(*frames[0], Sender.CONTROLLER, 1), SetupInputsReply)
        with pytest.raises(DriverError, match=r"input_double_register_27 \(IN_USE\)"):
            Arm(emulator)
    finally:
        other.close()


def test_output_fields_not_found_are_a_clear_error(emulator: UREmulator) -> None:
    with pytest.raises(DriverError, match=r"no_such_field \(NOT_FOUND\)"):
        connect("127.0.0.1", emulator.rtde_port, outputs=(*OUTPUT_FIELDS, "no_such_field"),
                inputs=("input_int_register_24",), frequency_hz=125.0, timeout_s=10.0, log=LOG)


def test_no_controller_is_a_clear_error() -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(DriverError, match="cannot connect"):
        connect("127.0.0.1", port, outputs=OUTPUT_FIELDS, inputs=("input_int_register_24",), frequency_hz=125.0,
                timeout_s=2.0, log=LOG)


# -- start-up: the Dashboard, power-up, retries -------------------------------------------------------------------


@contextmanager
def powered_off_emulator(**settings: Any) -> Iterator[UREmulator]:
    """An emulator without its clock, the arm powered off, as a controller after boot."""
    config = EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, q0=Q0, unlock_delay_s=0.0, **settings)
    emu = UREmulator(config, FirstOrderJointModel(Q0, tau_s=0.0)).start(clock=False)
    try:
        yield emu
    finally:
        emu.close()


def test_auto_power_on_brings_a_powered_off_arm_to_running_and_then_commands(
        caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger=LOG.name)
    with powered_off_emulator() as emu:
        arm = Arm(emu, auto_power_on=True)
        try:
            assert emu.controller.robot_mode is RobotMode.RUNNING  # before the constructor returned
            assert "robot mode POWER_OFF, safety status NORMAL, program STOPPED" in caplog.text
            assert "powering the arm on" in caplog.text and "releasing the brakes" in caplog.text
            arm.until_commanding()
            q_start = arm.readings[-1].q[0]
            arm.command((0.2, 0.0, 0.0, 0.0, 0.0, 0.0), ticks=30)
            assert arm.readings[-1].qd[0] == pytest.approx(0.2) and arm.readings[-1].q[0] > q_start
        finally:
            arm.close()


def test_without_auto_power_on_a_powered_off_arm_is_left_off_until_the_pendant_powers_it(
        caplog: pytest.LogCaptureFixture) -> None:
    with powered_off_emulator() as emu:
        arm = Arm(emu)
        try:
            assert "POWER_OFF: power it on and release its brakes on the pendant" in caplog.text
            arm.tick(50)
            assert emu.controller.robot_mode is RobotMode.POWER_OFF
            assert not arm.backend.commanding and arm.backend.sent_packages == 0 and emu.controller.program is None
            emu.controller.power_on()  # on the pendant
            emu.controller.brake_release()
            arm.until_commanding()
            arm.command((0.0, 0.3, 0.0, 0.0, 0.0, 0.0), ticks=30)
            assert arm.readings[-1].qd[1] == pytest.approx(0.3)
        finally:
            arm.close()


def test_a_protective_stop_at_start_is_never_unlocked(caplog: pytest.LogCaptureFixture) -> None:
    with running_emulator() as emu:
        emu.protective_stop()
        arm = Arm(emu, auto_power_on=True)
        try:
            assert "safety status PROTECTIVE_STOP: clear it on the pendant" in caplog.text
            arm.tick(20)
            assert emu.controller.safety_mode.name == "PROTECTIVE_STOP" and not arm.backend.commanding
        finally:
            arm.close()


def _free_ports(n: int) -> list[int]:
    probes = [socket.socket() for _ in range(n)]
    try:
        for probe in probes:
            probe.bind(("127.0.0.1", 0))
        return [probe.getsockname()[1] for probe in probes]
    finally:
        for probe in probes:
            probe.close()


def test_the_start_is_retried_until_the_controller_answers(caplog: pytest.LogCaptureFixture) -> None:
    rtde, dashboard, secondary = _free_ports(3)
    config = EmulatorConfig(rtde_port=rtde, dashboard_port=dashboard, secondary_port=secondary, q0=Q0)
    emu = UREmulator(config, FirstOrderJointModel(Q0, tau_s=0.0))
    failed: list[BaseException] = []

    def boot() -> None:  # the controller comes up a second after the driver
        time.sleep(1.0)
        try:
            emu.start(clock=False)
            emu.controller.power_on()
            emu.controller.brake_release()
        except BaseException as error:
            failed.append(error)

    booting = threading.Thread(target=boot, daemon=True)
    booting.start()
    arm: Arm | None = None
    try:
        arm = Arm(emu, reconnect_period_s=0.2, startup_timeout_s=60.0)
        assert not failed, failed
        assert "not reachable (attempt 1)" in caplog.text
        arm.until_commanding()
        arm.command((0.0, 0.0, 0.0, 0.0, 0.0, 0.2), ticks=30)
        assert arm.readings[-1].qd[5] == pytest.approx(0.2)
    finally:
        if arm is not None:
            arm.close()
        booting.join(timeout=30.0)
        emu.close()


@pytest.mark.parametrize(("use_dashboard", "what"), [(True, "the UR Dashboard"), (False, "the UR controller's RTDE")])
def test_a_controller_unreachable_until_the_startup_timeout_is_a_device_error(
        use_dashboard: bool, what: str, caplog: pytest.LogCaptureFixture) -> None:
    rtde, dashboard = _free_ports(2)
    config = UR10Config(name="ur10", backend="rtde", backend_settings={
        "rtde_port": rtde, "dashboard_port": dashboard, "use_dashboard": use_dashboard, "reconnect_period_s": 0.1,
        "startup_timeout_s": 0.5})
    with pytest.raises(DeviceError, match=f"{what} at 127.0.0.1:\\d+ not reachable within startup_timeout_s "
                                          "0.5 s") as info:
        RTDEArmBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
    assert "cannot connect" in str(info.value)
    assert "(attempt 1)" in caplog.text and "(attempt 2)" in caplog.text


# -- the clock mapping -------------------------------------------------------------------------------------------


def test_clock_mapping_takes_the_least_delay_as_offset_and_reports_the_spread() -> None:
    mapping = ClockMapping(window=4)
    delays_ns = [3_000_000, 1_000_000, 2_000_000, 5_000_000, 4_000_000, 6_000_000, 7_000_000]
    base_ns = 1_700_000_000_000_000_000
    sent_ns = [round(i * DT_S * 1e9) for i in range(len(delays_ns))]
    stamps = [mapping.stamp(t, base_ns + t + d) for t, d in zip(sent_ns, delays_ns, strict=True)]
    # After the 1 ms package has left the 4-package window (index 5), the least delay is 4 ms.
    assert mapping.offset_ns == base_ns + 4_000_000 and mapping.jitter_ns == 3_000_000
    assert stamps[1] == base_ns + round(DT_S * 1e9) + 1_000_000
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    mapping.reset()
    assert mapping.offset_ns is None
