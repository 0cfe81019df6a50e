"""The Ridgeback emulator (emulators.ridgeback): one Puma driver request by request and byte by byte, the
set-point through the wheel model, the watchdog, the injected faults, and the emulator over TCP with
python-can's own slcan client and its ``can.logger`` tool, and the standalone process."""

from __future__ import annotations

import math
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import can
import clearpath_reference as clearpath
import numpy as np
import pytest
from helpers import wait_until

from emulators.ridgeback.config import RidgebackEmulatorConfig
from emulators.ridgeback.emulator import RidgebackEmulator, wheel_of
from emulators.ridgeback.errors import RidgebackEmulatorError
from emulators.ridgeback.puma_device import ACK_API, PumaDevice
from emulators.ridgeback.wheel_source import FirstOrderWheelModel
from mm_description.mecanum import Wheel
from protocols.puma import ids
from protocols.puma import messages as m
from protocols.puma.sequence import configuration_steps, periodic_requests
from stackbase.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
FL = clearpath.DEVICE["FL"]  # 5
FR = clearpath.DEVICE["FR"]  # 4
DEVICES = tuple(clearpath.DEVICE[w] for w in clearpath.WHEELS)


def ask(device: PumaDevice, message_type: type, now_s: float = 0.0) -> bytes:
    """The data of the device's one reply to a request for ``message_type`` (its id checked)."""
    request_id, request_data = m.Request.of(message_type, device.device).to_frame()
    assert request_data == b""
    replies = device.handle_frame(request_id, b"", now_s)
    assert len(replies) == 1 and replies[0][0] == request_id
    return replies[0][1]


def send(device: PumaDevice, message: m.PumaMessage, now_s: float = 0.0) -> list[tuple[int, bytes]]:
    return device.handle_frame(*message.to_frame(), now_s)


def fixed16(value: float) -> bytes:
    return struct.pack("<i", int(value * 65536))


def fixed8(value: float) -> bytes:
    return struct.pack("<h", int(value * 256))


# -- one device --------------------------------------------------------------------------------------------


def test_a_powered_up_device_answers_every_status_request_byte_for_byte() -> None:
    device = PumaDevice(FL, bus_voltage_v=48.0, temperature_c=31.5)
    device.set_measured(1234.5, -7.25)
    assert ask(device, m.StatusSpeed) == fixed16(1234.5)
    assert ask(device, m.StatusPosition) == fixed16(-7.25)
    assert ask(device, m.StatusBusVoltage) == fixed8(48.0) == bytes([0x00, 0x30])
    assert ask(device, m.StatusTemperature) == fixed8(31.5)
    assert ask(device, m.StatusCurrent) == fixed8(0.0)  # not enabled: no current
    assert ask(device, m.StatusFault) == b"\x00"
    assert ask(device, m.StatusPower) == b"\x01"  # set after power-up
    assert ask(device, m.StatusControlMode) == bytes([ids.ControlMode.VOLTAGE])
    assert ask(device, m.StatusOutputVoltage) == fixed8(0.0)
    assert ask(device, m.StatusDutyCycle) == fixed8(0.0)
    assert ask(device, m.StatusAnalogInput) == fixed8(0.0)
    # the reply decodes as the value frame on the same id
    reply = m.decode(*device.handle_frame(m.Request.of(m.StatusSpeed, FL).arbitration_id, b"", 0.0)[0])
    assert reply == m.StatusSpeed(FL, 1234.5)
    assert device.counters.replies == 12


def test_configuration_writes_read_back_as_the_real_host_verifies_them() -> None:
    device = PumaDevice(FR)
    for command, check in configuration_steps(FR):
        assert send(device, command) == []  # writes and enables are not answered
        reply = m.decode(*device.handle(check, 0.0)[0])
        if isinstance(command, m.StatusPower):
            assert reply == m.StatusPower(FR, 0)  # written 1: the flag is cleared
        elif isinstance(command, m.SpeedEnable):
            assert reply == m.StatusControlMode(FR, ids.ControlMode.SPEED)
        else:  # the same bytes back (gains truncated toward zero, as the host compares them)
            assert reply.to_frame() == command.to_frame()
    assert ask(device, m.SpeedP) == fixed16(0.1) and ask(device, m.SpeedI) == fixed16(0.01)
    assert ask(device, m.SpeedReference) == bytes([ids.ReferenceSource.QUADRATURE_ENCODER])
    assert ask(device, m.PositionReference) == bytes([ids.ReferenceSource.ENCODER])
    assert ask(device, m.EncoderLines) == (1024).to_bytes(2, "little")
    # the periodic requests: power flag and the set-point
    assert [device.handle(r, 0.0)[0][1] for r in periodic_requests(FR)] == [b"\x00", fixed16(0.0)]
    send(device, m.SpeedSet(FR, -321.5))
    assert ask(device, m.SpeedSet) == fixed16(-321.5)
    assert device.commanded_motor_rpm(0.01) == -321.5


def test_modes_power_flag_and_system_frames() -> None:
    device = PumaDevice(FL)
    send(device, m.StatusPower(FL, 0))
    assert ask(device, m.StatusPower) == b"\x01"  # a 0 write does not clear it
    send(device, m.VoltageEnable(FL))
    send(device, m.VoltageSet(FL, 0.5))
    assert ask(device, m.StatusControlMode) == bytes([ids.ControlMode.VOLTAGE])
    assert ask(device, m.VoltageSet) == fixed8(0.5)
    assert ask(device, m.StatusDutyCycle) == fixed8(0.5 * 128)  # the host divides by 128
    assert ask(device, m.StatusOutputVoltage) == fixed8(24.0)
    assert device.commanded_motor_rpm(0.0) == 0.5 * device.free_speed_rpm
    send(device, m.VoltageDisable(FL))
    assert device.commanded_motor_rpm(0.0) == 0.0
    send(device, m.SpeedEnable(FL))
    send(device, m.SpeedSet(FL, 100.0))
    device.set_measured(40.0, 0.0)
    assert ask(device, m.StatusCurrent) == fixed8(0.3 + 0.01 * 60.0)  # plausible: grows with the speed error
    # halt (broadcast): stopped, set-points ignored until resume
    assert send(device, m.SystemHalt(0)) == []
    assert device.commanded_motor_rpm(0.0) == 0.0
    send(device, m.SpeedSet(FL, 200.0))
    send(device, m.SystemResume(FL))
    assert device.commanded_motor_rpm(0.0) == 100.0
    # heartbeat: counted, no reply; enumerate: the ACK frame; another device's frames: ignored
    assert send(device, m.Heartbeat()) == [] and device.counters.heartbeats == 1
    assert send(device, m.Enumerate()) == [(ACK_API | FL, b"")] == [(0x02022005, b"")]
    assert device.handle_frame(*m.SpeedSet(FR, 999.0).to_frame(), 0.0) == []
    assert device.handle_frame(m.Request.of(m.StatusSpeed, FR).arbitration_id, b"", 0.0) == []
    assert ask(device, m.SpeedSet) == fixed16(100.0)
    # a bad frame (wrong length) is counted, not answered
    assert device.handle_frame(ids.SPEED_SET | FL, b"\x01\x02", 0.0) == [] and device.counters.protocol_errors == 1
    # reset: the power-up state
    send(device, m.SystemReset())
    assert ask(device, m.StatusPower) == b"\x01" and device.commanded_motor_rpm(0.0) == 0.0
    assert ask(device, m.StatusControlMode) == bytes([ids.ControlMode.VOLTAGE])
    assert ask(device, m.SpeedP) == fixed16(0.0)


def test_the_setpoint_watchdog_stops_the_motor_on_fake_time() -> None:
    device = PumaDevice(FL, setpoint_timeout_s=0.2)
    send(device, m.SpeedEnable(FL), now_s=10.0)
    for k in range(10):  # a set-point every 0.1 s: the motor runs
        send(device, m.SpeedSet(FL, 500.0), now_s=10.0 + 0.1 * k)
        assert device.commanded_motor_rpm(10.05 + 0.1 * k) == 500.0
    assert device.commanded_motor_rpm(10.9 + 0.2) == 500.0  # exactly the timeout: still running
    assert device.commanded_motor_rpm(10.9 + 0.201) == 0.0
    assert device.counters.watchdog_trips == 1
    assert ask(device, m.SpeedSet, now_s=11.2) == fixed16(0.0)  # the read-back says so
    send(device, m.SpeedSet(FL, 250.0), now_s=12.0)  # a new set-point runs it again
    assert device.commanded_motor_rpm(12.1) == 250.0


def test_a_silent_device_answers_nothing_and_ignores_everything() -> None:
    device = PumaDevice(FL)
    send(device, m.SpeedEnable(FL))
    send(device, m.SpeedSet(FL, 300.0))
    device.set_silent()
    assert device.handle_frame(m.Request.of(m.StatusSpeed, FL).arbitration_id, b"", 0.0) == []
    assert send(device, m.SpeedSet(FL, 900.0), now_s=0.1) == []
    assert device.commanded_motor_rpm(0.15) == 300.0
    assert device.commanded_motor_rpm(0.5) == 0.0  # no set-point taken in: the watchdog stops it
    device.clear_faults()
    assert ask(device, m.SpeedSet) == fixed16(0.0)


def test_a_fault_code_is_reported_and_stops_the_motor_until_cleared() -> None:
    device = PumaDevice(FL)
    send(device, m.SpeedEnable(FL))
    send(device, m.SpeedSet(FL, 300.0))
    device.set_fault(ids.Fault.CURRENT | ids.Fault.TEMPERATURE)
    assert ask(device, m.StatusFault) == b"\x03"
    assert device.commanded_motor_rpm(0.0) == 0.0
    device.clear_faults()
    assert ask(device, m.StatusFault) == b"\x00" and device.commanded_motor_rpm(0.0) == 300.0
    for bad in (0, 256, True):
        with pytest.raises(RidgebackEmulatorError):
            device.set_fault(bad)  # type: ignore[arg-type]


# -- the emulator, tick by tick ----------------------------------------------------------------------------


def speed_mode(emulator: RidgebackEmulator, wheel: Wheel, wheel_rad_s: float) -> None:
    device = clearpath.DEVICE[wheel.name]
    emulator.handle(*m.SpeedEnable(device).to_frame())
    emulator.handle(*m.SpeedSet(device, clearpath.setpoint_rpm(wheel.name, wheel_rad_s)).to_frame())


def test_a_setpoint_moves_the_wheel_through_the_first_order_model_with_direction_and_gear() -> None:
    config = RidgebackEmulatorConfig(slcan_port=None, rate_hz=100.0, setpoint_timeout_s=10.0)
    emulator = RidgebackEmulator(config, FirstOrderWheelModel(tau_s=0.05))
    speed_mode(emulator, Wheel.FL, 2.0)
    speed_mode(emulator, Wheel.FR, 2.0)  # Clearpath: the left motor mirrored, a negative RPM set-point
    assert emulator.device(Wheel.FL).speed_setpoint_rpm < 0 < emulator.device(Wheel.FR).speed_setpoint_rpm
    emulator.step(5)  # 0.05 s = one time constant
    assert emulator.last_sample.speeds[Wheel.FL] == pytest.approx(2.0 * (1 - math.exp(-1)), rel=1e-6)  # 16.16 set-point
    emulator.step(95)
    sample = emulator.last_sample
    assert sample.speeds[Wheel.FL] == pytest.approx(2.0, rel=1e-6) == sample.speeds[Wheel.FR]
    assert sample.speeds[Wheel.RL] == 0.0 == sample.speeds[Wheel.RR]
    fl = emulator.device(Wheel.FL)
    reply = m.decode(*emulator.handle(*m.Request.of(m.StatusSpeed, FL).to_frame())[0])
    assert isinstance(reply, m.StatusSpeed)
    assert clearpath.status_speed_rad_s("FL", reply.value) == pytest.approx(2.0, abs=1e-4)  # 16.16 resolution
    position = m.decode(*emulator.handle(*m.Request.of(m.StatusPosition, FL).to_frame())[0])
    assert position.value == pytest.approx(fl.measured_revs, abs=2**-16)
    assert fl.measured_revs < 0  # the mirrored motor turned backwards
    assert clearpath.status_position_rad("FL", fl.measured_revs) == pytest.approx(sample.positions[Wheel.FL], rel=1e-4)


@pytest.mark.parametrize("twist", [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.3, -0.2, 0.4)])
def test_clearpaths_golden_set_points_turn_the_wheels_and_read_back_as_the_twist(
        twist: tuple[float, float, float]) -> None:
    """Golden frames computed from Clearpath's formulas (tests/clearpath_reference.py): the SpeedSet frames
    Clearpath's Ridgeback driver sends for the twist turn each emulated wheel at Clearpath's joint velocity
    (positive = rolling forward, the URDF's wheel axis), and the status speed and position replies, read with
    Clearpath's conversion (driver.cpp:616-626, odometry.cpp:99-101), give back the commanded twist."""
    emulator = RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=None, setpoint_timeout_s=10.0),
                                 FirstOrderWheelModel(tau_s=0.0))
    omega = clearpath.wheel_speeds(*twist)
    for wheel in clearpath.WHEELS:
        device = clearpath.DEVICE[wheel]
        emulator.handle(0x02020400 | device)  # SpeedEnable, no data
        emulator.handle(0x02020480 | device, clearpath.fixed16_16(clearpath.setpoint_rpm(wheel, omega[wheel])))
    emulator.step(100)  # 1 s
    for wheel in clearpath.WHEELS:
        assert emulator.last_sample.speeds[Wheel[wheel]] == pytest.approx(omega[wheel], abs=1e-4)
    speeds, angles = {}, {}
    for wheel in clearpath.WHEELS:
        device = clearpath.DEVICE[wheel]
        [(speed_id, speed)] = emulator.handle(0x02021540 | device)  # StatusSpeed request
        [(position_id, position)] = emulator.handle(0x02021500 | device)  # StatusPosition request
        assert (speed_id, position_id) == (0x02021540 | device, 0x02021500 | device)
        speeds[wheel] = clearpath.status_speed_rad_s(wheel, clearpath.decode_fixed16_16(speed))
        angles[wheel] = clearpath.status_position_rad(wheel, clearpath.decode_fixed16_16(position))
    assert np.allclose(clearpath.body_twist(speeds), twist, atol=1e-4)
    assert np.allclose(clearpath.body_twist(angles), twist, atol=2e-3)  # the pose after 1 s of the twist


def streamed_frames(emulator: RidgebackEmulator, ticks: int) -> list[tuple[int, bytes]]:
    """What the emulator puts on the bus unrequested over ``ticks`` control ticks (seen as one more node)."""
    seen: list[tuple[int, bytes]] = []
    node = emulator.bus.attach(lambda frame: seen.append((frame.arbitration_id, frame.data)))
    try:
        emulator.step(ticks)
    finally:
        emulator.bus.detach(node)
    return seen


def test_the_streaming_firmware_sends_speed_position_and_current_unrequested() -> None:
    """The firmware Clearpath's driver relies on (ridgeback_hardware.cpp:87-98 reads speed, position and current it
    never requests): each driver sends them at stream_rate_hz and its fault status at status_stream_rate_hz."""
    config = RidgebackEmulatorConfig(slcan_port=None, rate_hz=100.0, setpoint_timeout_s=10.0, feedback="streamed",
                                     stream_rate_hz=50.0, status_stream_rate_hz=10.0)
    emulator = RidgebackEmulator(config, FirstOrderWheelModel(tau_s=0.0))
    speed_mode(emulator, Wheel.FR, 2.0)
    seen = streamed_frames(emulator, 100)  # 1 s
    for device in DEVICES:
        counts = {api: sum(1 for i, _ in seen if i == api | device) for api in
                  (m.StatusSpeed.API, m.StatusPosition.API, m.StatusCurrent.API, m.StatusFault.API)}
        assert counts == {m.StatusSpeed.API: 50, m.StatusPosition.API: 50, m.StatusCurrent.API: 50,
                          m.StatusFault.API: 10}, (device, counts)
    fr_speeds = [clearpath.status_speed_rad_s("FR", clearpath.decode_fixed16_16(d)) for i, d in seen
                 if i == m.StatusSpeed.API | FR]
    assert fr_speeds[-1] == pytest.approx(2.0, abs=1e-4)
    polled = RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=None, feedback="polled"),
                               FirstOrderWheelModel(tau_s=0.0))
    assert streamed_frames(polled, 100) == []  # a polled firmware answers requests only
    assert RidgebackEmulatorConfig().feedback == "streamed"
    with pytest.raises(ConfigError):
        RidgebackEmulatorConfig(feedback="sometimes")
    with pytest.raises(ConfigError):
        RidgebackEmulatorConfig(stream_rate_hz=0.0)


def test_a_power_reset_loses_the_configuration_and_sets_the_power_flag() -> None:
    emulator = RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=None), FirstOrderWheelModel(tau_s=0.0))
    speed_mode(emulator, Wheel.RL, 1.0)
    emulator.handle(*m.StatusPower(clearpath.DEVICE["RL"], 1).to_frame())  # the host clears the flag
    assert emulator.apply_control("power-reset RL") == "ok: power-reset RL"
    device = emulator.device(Wheel.RL)
    assert device.power_flag == 1 and device.mode == ids.ControlMode.VOLTAGE and not device.enabled
    emulator.step()
    assert emulator.last_sample.speeds[Wheel.RL] == 0.0


def test_the_position_wraps_as_the_16_16_counter() -> None:
    """The firmware's position is an int32 of 1/65536 revolution: past +32768 revolutions it reads -32768 + ..."""
    emulator = RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=None, setpoint_timeout_s=100.0),
                                 FirstOrderWheelModel(tau_s=0.0))
    speed_mode(emulator, Wheel.FR, 90.0)  # 90 rad/s: 30 052 motor RPM, 501 revolutions a second
    emulator.step(8000)  # 80 s: 40 073 revolutions
    [(_, data)] = emulator.handle(*m.Request.of(m.StatusPosition, FR).to_frame())
    revs = clearpath.decode_fixed16_16(data)
    turned = 90.0 * 80.0 * clearpath.GEAR_RATIO / (2 * math.pi)
    assert revs == pytest.approx(turned - 65536.0, abs=0.5)


def test_the_emulator_watchdog_counts_control_ticks() -> None:
    config = RidgebackEmulatorConfig(slcan_port=None, rate_hz=100.0, setpoint_timeout_s=0.2)
    emulator = RidgebackEmulator(config, FirstOrderWheelModel(tau_s=0.0))
    speed_mode(emulator, Wheel.RL, 1.0)
    emulator.step(20)
    assert emulator.last_sample.speeds[Wheel.RL] == pytest.approx(1.0)
    emulator.step(2)
    assert emulator.last_sample.speeds[Wheel.RL] == 0.0
    assert emulator.device("rl").counters.watchdog_trips == 1


def test_emulator_faults_by_method_and_by_control_line() -> None:
    emulator = RidgebackEmulator(RidgebackEmulatorConfig(slcan_port=None), FirstOrderWheelModel(tau_s=0.0))
    speed_mode(emulator, Wheel.RR, 1.0)
    emulator.fault("RR", int(ids.Fault.BUS_VOLTAGE))
    emulator.step()
    assert emulator.last_sample.speeds[Wheel.RR] == 0.0
    assert emulator.handle(*m.Request.of(m.StatusFault, 3).to_frame()) == [(ids.STATUS_FAULT | 3, b"\x04")]
    assert emulator.apply_control("clear") == "ok: clear"
    emulator.step()
    assert emulator.last_sample.speeds[Wheel.RR] == pytest.approx(1.0)
    assert emulator.apply_control("silence FL") == "ok: silence FL" and emulator.device(Wheel.FL).silent
    assert emulator.handle(*m.Request.of(m.StatusSpeed, FL).to_frame()) == []
    assert emulator.apply_control("fault fr 0x10") == "ok: fault fr 0x10" and emulator.device(Wheel.FR).fault_code == 16
    assert emulator.apply_control("bus-off").startswith("ok") and emulator.bus.bus_off
    assert emulator.apply_control("answer FL").startswith("ok") and not emulator.device(Wheel.FL).silent
    for bad in ("fault XX 1", "fault FL 0", "explode", "drop 2"):
        assert emulator.apply_control(bad).startswith("error:")
    emulator.clear()
    assert not emulator.bus.bus_off and emulator.device(Wheel.FR).fault_code == 0
    assert wheel_of(2) is Wheel.RL
    with pytest.raises(RidgebackEmulatorError):
        wheel_of("left")


def test_emulator_settings_are_checked() -> None:
    for bad in ({"slcan_port": 70000}, {"rate_hz": 0.5}, {"setpoint_timeout_s": 0.0}, {"host": "0.0.0.0"},
                {"setpoint_timeout_s": 0.01, "rate_hz": 100.0}, {"can_channel": "can 0"}):
        with pytest.raises((ConfigError, RidgebackEmulatorError)):
            RidgebackEmulatorConfig(**bad)  # type: ignore[arg-type]


# -- over TCP with python-can --------------------------------------------------------------------------------


def recv_reply(bus: can.BusABC, arbitration_id: int, timeout_s: float = 10.0) -> bytes:
    """The data of the next frame on ``arbitration_id`` (others skipped)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        message = bus.recv(timeout=0.5)
        if message is not None and message.arbitration_id == arbitration_id and not message.is_error_frame:
            return bytes(message.data)
    raise AssertionError(f"no frame on 0x{arbitration_id:08X} within {timeout_s} s")


def transact(bus: can.BusABC, message: m.PumaMessage) -> None:
    arbitration_id, data = message.to_frame()
    bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))


def ask_over(bus: can.BusABC, request: m.Request) -> m.PumaMessage:
    transact(bus, request)
    return m.decode(request.arbitration_id, recv_reply(bus, request.arbitration_id))


@pytest.mark.realtime
def test_python_can_slcan_client_configures_a_driver_and_reads_it_back() -> None:
    config = RidgebackEmulatorConfig(slcan_port=0, socketcand_port=0, setpoint_timeout_s=5.0, feedback="polled")
    with RidgebackEmulator(config).start(clock=True) as emulator:
        bus = can.Bus(interface="slcan", channel=emulator.slcan_channel, bitrate=1000000)
        try:
            wait_until(lambda: emulator.slcan is not None and emulator.slcan.open_channel_count == 1,
                       "the client's SLCAN channel open", timeout_s=20.0)
            for command, check in configuration_steps(FL):
                transact(bus, command)
                reply = ask_over(bus, check)
                expected = 0 if isinstance(command, m.StatusPower) else (
                    ids.ControlMode.SPEED if isinstance(command, m.SpeedEnable) else None)
                if expected is None:
                    assert reply.to_frame() == command.to_frame()
                else:
                    assert reply.to_frame()[1] == bytes([expected])
            transact(bus, m.SpeedSet(FL, clearpath.setpoint_rpm("FL", 3.0)))
            speed = m.Request.of(m.StatusSpeed, FL)

            def turning() -> bool:
                reply = ask_over(bus, speed)
                assert isinstance(reply, m.StatusSpeed)
                return clearpath.status_speed_rad_s("FL", reply.value) == pytest.approx(3.0, abs=1e-3)

            wait_until(turning, "the FL wheel at 3 rad/s in the status speed", timeout_s=20.0)
            assert ask_over(bus, m.Request.of(m.StatusPower, FL)) == m.StatusPower(FL, 0)
            assert emulator.frames_received >= 2 * len(configuration_steps(FL)) + 2

            # bus off: nothing comes back, the emulator counts the replies it could not send
            emulator.bus_off(True)
            transact(bus, m.Request.of(m.StatusSpeed, FL))
            assert bus.recv(timeout=0.5) is None
            emulator.bus_off(False)
            wait_until(lambda: ask_over(bus, m.Request.of(m.StatusFault, FL)) == m.StatusFault(FL, 0),
                       "answers again after bus-off", timeout_s=20.0)
            # a silent FL: the other drivers still answer
            emulator.silence(Wheel.FL)
            transact(bus, m.Request.of(m.StatusSpeed, FL))
            assert ask_over(bus, m.Request.of(m.StatusPower, FR)) == m.StatusPower(FR, 1)
            assert emulator.device(Wheel.FL).counters.ignored >= 1
        finally:
            bus.shutdown()


@pytest.mark.realtime
def test_can_logger_records_the_set_points_and_the_status_replies(tmp_path: Path) -> None:
    log_file = tmp_path / "bus.log"
    config = RidgebackEmulatorConfig(slcan_port=0, setpoint_timeout_s=5.0)
    with RidgebackEmulator(config).start(clock=True) as emulator:
        logger = subprocess.Popen([sys.executable, "-m", "can.logger", "-i", "slcan", "-c", emulator.slcan_channel,
                                   "-b", "1000000", "-f", str(log_file)],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        bus = None
        try:
            wait_until(lambda: emulator.slcan is not None and emulator.slcan.open_channel_count == 1,
                       "can.logger's channel open", timeout_s=30.0)
            bus = can.Bus(interface="slcan", channel=emulator.slcan_channel, bitrate=1000000)
            wait_until(lambda: emulator.slcan is not None and emulator.slcan.open_channel_count == 2,
                       "the test client's channel open", timeout_s=20.0)
            transact(bus, m.SpeedEnable(RR := clearpath.DEVICE["RR"]))
            transact(bus, m.SpeedSet(RR, 1500.0))
            assert ask_over(bus, m.Request.of(m.SpeedSet, RR)) == m.SpeedSet(RR, 1500.0)
            assert isinstance(ask_over(bus, m.Request.of(m.StatusBusVoltage, RR)), m.StatusBusVoltage)
            time.sleep(0.5)  # let the logger write what it has received
        finally:
            if bus is not None:
                bus.shutdown()
            logger.send_signal(signal.SIGINT)
            try:
                output, _ = logger.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                logger.kill()
                output, _ = logger.communicate()
    frames = [(msg.arbitration_id, bytes(msg.data), msg.is_extended_id) for msg in can.LogReader(str(log_file))]
    assert frames, output.decode(errors="replace")
    assert (ids.SPEED_ENABLE | RR, b"", True) in frames
    assert (ids.SPEED_SET | RR, fixed16(1500.0), True) in frames  # the set-point and its read-back reply
    assert frames.count((ids.SPEED_SET | RR, fixed16(1500.0), True)) == 2
    assert (ids.SPEED_SET | RR, b"", True) in frames  # the request
    assert (ids.STATUS_BUS_VOLTAGE | RR, fixed8(48.0), True) in frames  # the reply


@pytest.mark.realtime
def test_the_standalone_emulator_prints_its_ports_and_takes_controls_on_stdin() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "emulators.ridgeback", "--slcan-port", "0", "--socketcand-port",
                             "0", "--fault", "FL=0x02", "--exit-on-eof"], cwd=REPO, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None and proc.stdin is not None
        slcan = proc.stdout.readline().split()
        socketcand = proc.stdout.readline().split()
        assert slcan[0] == "slcan" and slcan[1].startswith("socket://127.0.0.1:")
        assert socketcand[:2] == ["socketcand", "127.0.0.1"] and int(socketcand[2]) > 0
        assert proc.stdout.readline().strip() == "ready"
        bus = can.Bus(interface="slcan", channel=slcan[1], bitrate=1000000)
        try:
            assert ask_over(bus, m.Request.of(m.StatusFault, FL)) == m.StatusFault(FL, ids.Fault.TEMPERATURE)
            proc.stdin.write("clear\n")
            proc.stdin.flush()
            assert proc.stdout.readline().strip() == "ok: clear"
            assert ask_over(bus, m.Request.of(m.StatusFault, FL)) == m.StatusFault(FL, 0)
        finally:
            bus.shutdown()
        proc.stdin.close()  # --exit-on-eof
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_wheel_model_checks_its_inputs() -> None:
    model = FirstOrderWheelModel(tau_s=0.0)
    assert model.advance(0.1, np.array([1.0, 2.0, 3.0, 4.0])).positions == pytest.approx((0.1, 0.2, 0.3, 0.4))
    with pytest.raises(RidgebackEmulatorError):
        model.advance(0.1, np.array([1.0, 2.0, 3.0]))
    with pytest.raises(RidgebackEmulatorError):
        FirstOrderWheelModel(tau_s=-1.0)
