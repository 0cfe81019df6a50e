"""The Ridgeback ``can`` backend against a scripted Puma responder on the emulated CAN bus.

The responder (:class:`ScriptedPumaResponder`, in this file: not an emulator, only the answers the
backend needs) listens on an :class:`~emulators.can_bus.VirtualCanBus` and answers every request of the four
drivers from protocols.puma messages, recording what it receives. The backend reaches the bus through
python-can's real ``slcan`` interface over :class:`~emulators.can_bus.SlcanBusServer` (and ``socketcand``
over :class:`~emulators.can_bus.SocketcandBusServer` where an error frame is needed). Waits poll with a
generous timeout; no test asserts a duration.
"""

from __future__ import annotations

import logging
import math
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from types import SimpleNamespace
from typing import Any

import clearpath_reference as clearpath
import numpy as np
import pytest
from helpers import wait_until

from drivers.ridgeback.backend import BASE_BACKENDS, BaseReading
from drivers.ridgeback.can_backend import CanBaseBackend, State, fault_bit_names
from drivers.ridgeback.can_settings import CanSettings
from drivers.ridgeback.config import RidgebackConfig
from emulators.can_bus import SlcanBusServer, SocketcandBusServer, VirtualCanBus
from htmpc_stack.profile import ProfileError, load_profile, node_config
from mm_description.geometry import WHEEL_RADIUS_M
from mm_description.mecanum import WHEEL_ORDER
from protocols.puma import ids
from protocols.puma.messages import (
    EncoderLines,
    PositionReference,
    Request,
    SpeedD,
    SpeedEnable,
    SpeedI,
    SpeedP,
    SpeedReference,
    SpeedSet,
    StatusControlMode,
    StatusFault,
    StatusPosition,
    StatusPower,
    StatusSpeed,
    decode,
)
from protocols.puma.sequence import configuration_steps
from stackbase.errors import ConfigError, DeviceError

WAIT_S = 30.0
WHEEL_TIMEOUT_S = 1.0  # generous: a loaded machine may delay a reply by a cycle or two
LOG = logging.getLogger("test_drivers_ridgeback_can")
DEVICES = tuple(clearpath.DEVICE[w] for w in clearpath.WHEELS)  # FL 5, FR 4, RL 2, RR 3


class ScriptedPumaResponder:
    """Four Puma drivers as far as the backend needs: they store what is written, answer every request with
    it (or with the scripted status), clear the power flag when it is written and enter speed mode on
    SpeedEnable. ``silent`` devices answer nothing; everything received is recorded per device."""

    def __init__(self, bus: VirtualCanBus) -> None:
        self.bus = bus
        self.lock = threading.Lock()
        self.received: dict[int, list[tuple[int, bytes]]] = {d: [] for d in DEVICES}
        self.values: dict[int, dict[int, bytes]] = {d: {} for d in DEVICES}
        self.power = dict.fromkeys(DEVICES, 1)
        self.mode = dict.fromkeys(DEVICES, int(ids.ControlMode.VOLTAGE))
        self.fault_bits = dict.fromkeys(DEVICES, 0)
        self.speed_rpm: dict[int, float | None] = dict.fromkeys(DEVICES, None)  # None: report the set-point
        self.position_revs = dict.fromkeys(DEVICES, 0.0)
        self.position_steps: tuple[dict[int, float], int] | None = None
        """(increments [revs] by device, count): added at each of the next ``count`` cycles' FL position request."""
        self.setpoints: list[SpeedSet] = []
        self.setpoint_times: list[float] = []
        self.silent: set[int] = set()
        self._stop = threading.Event()
        self._streamer: threading.Thread | None = None
        bus.add_listener(self._on_frame)

    def stream(self, rate_hz: float) -> None:
        """From now on each device also sends its speed, position and fault status unrequested at ``rate_hz``
        (as the firmware Clearpath's driver relies on)."""
        def run() -> None:
            while not self._stop.wait(1.0 / rate_hz):
                with self.lock:
                    frames = [self._answer(d, Request.of(v, d)) for d in DEVICES if d not in self.silent
                              for v in (StatusSpeed, StatusPosition, StatusFault)]
                for frame in frames:
                    self.bus.send(*frame)

        self._streamer = threading.Thread(target=run, daemon=True)
        self._streamer.start()

    def close(self) -> None:
        self._stop.set()
        if self._streamer is not None:
            self._streamer.join(timeout=2.0)
        self.bus.remove_listener(self._on_frame)

    def _on_frame(self, arbitration_id: int, data: bytes, is_extended: bool) -> None:
        device = arbitration_id & ids.DEVICE_NUMBER_MASK
        if not is_extended or device not in self.received:
            return
        message = decode(arbitration_id, data)
        with self.lock:
            self.received[device].append((arbitration_id, bytes(data)))
            if device in self.silent:
                return
            reply = self._handle(device, message)
        if reply is not None:
            self.bus.send(*reply)

    def _handle(self, device: int, message: Any) -> tuple[int, bytes] | None:
        if isinstance(message, Request):
            return self._answer(device, message)
        if isinstance(message, SpeedEnable):
            self.mode[device] = int(ids.ControlMode.SPEED)
        elif isinstance(message, StatusPower):
            self.power[device] = 0
        elif isinstance(message, SpeedSet):
            self.setpoints.append(message)
            self.setpoint_times.append(time.monotonic())
            self.values[device][message.API] = message.to_frame()[1]
        else:
            self.values[device][message.API] = message.to_frame()[1]
        return None

    def _answer(self, device: int, request: Request) -> tuple[int, bytes]:
        api = request.api
        if api == StatusPower.API:
            return StatusPower(device, self.power[device]).to_frame()
        if api == StatusControlMode.API:
            return StatusControlMode(device, self.mode[device]).to_frame()
        if api == StatusFault.API:
            return StatusFault(device, self.fault_bits[device]).to_frame()
        if api == StatusPosition.API:
            if device == DEVICES[0] and self.position_steps is not None:
                increments, count = self.position_steps
                for d, step in increments.items():
                    self.position_revs[d] += step
                self.position_steps = (increments, count - 1) if count > 1 else None
            return StatusPosition(device, self.wrapped(device)).to_frame()
        if api == StatusSpeed.API:
            speed = self.speed_rpm[device]
            if speed is None:
                stored = self.values[device].get(SpeedSet.API)
                return request.arbitration_id, stored if stored is not None else SpeedSet(device, 0.0).to_frame()[1]
            return StatusSpeed(device, speed).to_frame()
        stored = self.values[device].get(api)
        data = stored if stored is not None else bytes(4)
        return request.arbitration_id, data

    # -- for the tests --------------------------------------------------------------------------------------

    def frames(self, device: int) -> list[tuple[int, bytes]]:
        with self.lock:
            return list(self.received[device])

    def count(self, device: int, api: int) -> int:
        with self.lock:
            return sum(1 for i, d in self.received[device] if i == api | device and not d)

    def requests_per_s(self, window_s: float) -> dict[str, float]:
        """The requests each second of the four drivers over ``window_s`` from now, by value (StatusSpeed, ...)."""
        names = {StatusSpeed.API: "StatusSpeed", StatusPosition.API: "StatusPosition", StatusFault.API: "StatusFault",
                 StatusPower.API: "StatusPower"}
        before = {api: sum(self.count(d, api) for d in DEVICES) for api in names}
        setpoints = len(self.setpoints_since(0))
        time.sleep(window_s)  # a rate: the window is the measurement
        rates = {name: (sum(self.count(d, api) for d in DEVICES) - before[api]) / window_s
                 for api, name in names.items()}
        rates["SpeedSet"] = (len(self.setpoints_since(0)) - setpoints) / window_s
        return rates

    def setpoints_since(self, index: int) -> list[SpeedSet]:
        with self.lock:
            return list(self.setpoints[index:])

    def wrapped(self, device: int) -> float:
        """The position as a driver reports it (16.16: wrapped into [-32768, 32768) revolutions)."""
        return (self.position_revs[device] + 32768.0) % 65536.0 - 32768.0

    def reboot(self, device: int) -> None:
        with self.lock:
            self.power[device] = 1
            self.mode[device] = int(ids.ControlMode.VOLTAGE)
            self.values[device].clear()


class Base:
    """The backend under test with its announced readings."""

    def __init__(self, backend: CanBaseBackend) -> None:
        self.backend = backend
        self.readings: list[BaseReading] = []
        backend.on_reading(self.readings.append)

    def until_executing(self) -> None:
        wait_until(lambda: self.backend.executing, f"commanding (fault: {self.backend.fault()})", timeout_s=WAIT_S)

    def until_faulted(self) -> str:
        wait_until(lambda: self.backend.fault() is not None and not self.backend.executing, "the fault",
                   timeout_s=WAIT_S)
        fault = self.backend.fault()
        assert fault is not None
        return fault


def until_commanding(base: Base, pumas: ScriptedPumaResponder) -> None:
    """Commanding, and the four zero set-points the backend sends before it commands have arrived."""
    base.until_executing()
    wait_until(lambda: len(pumas.setpoints_since(0)) >= 4, "the zero set-points at start", timeout_s=WAIT_S)
    assert all(s.value == 0.0 for s in pumas.setpoints_since(0)[:4])


def can_config(**settings: Any) -> RidgebackConfig:
    """The driver's settings with ``settings`` as the ``can`` backend's section."""
    return RidgebackConfig(name="ridgeback", backend="can", backend_settings=settings)


def slcan_config(server: SlcanBusServer, **settings: Any) -> RidgebackConfig:
    settings.setdefault("startup_timeout_s", WAIT_S)
    settings.setdefault("wheel_timeout_s", WHEEL_TIMEOUT_S)
    return can_config(interface="slcan", channel=server.channel, options={"sleep_after_open": 0.0}, **settings)


@contextmanager
def slcan_base(**settings: Any) -> Iterator[tuple[Base, ScriptedPumaResponder, SlcanBusServer]]:
    """A bus served as SLCAN, the responder on it and the backend over python-can's slcan interface."""
    server = SlcanBusServer()
    pumas = ScriptedPumaResponder(server.bus)
    backend: CanBaseBackend | None = None
    try:
        backend = CanBaseBackend(SimpleNamespace(log=LOG), slcan_config(server, **settings))  # type: ignore[arg-type]
        yield Base(backend), pumas, server
    finally:
        if backend is not None:
            backend.close()
        pumas.close()
        server.close()


def collapse(pairs: list[tuple[tuple[int, bytes], tuple[int, bytes]]]) -> list[tuple[Any, int]]:
    """Runs of equal consecutive items as (item, run length)."""
    runs: list[tuple[Any, int]] = []
    for item in pairs:
        if runs and runs[-1][0] == item:
            runs[-1] = (item, runs[-1][1] + 1)
        else:
            runs.append((item, 1))
    return runs


def configuration_pairs(frames: list[tuple[int, bytes]]) -> list[tuple[tuple[int, bytes], tuple[int, bytes]]]:
    """The (write, request) pairs the backend sent a device before its first status request."""
    status = {StatusSpeed.API, StatusPosition.API, StatusFault.API}
    end = next((i for i, (a, d) in enumerate(frames) if a & ~ids.DEVICE_NUMBER_MASK in status and not d),
               len(frames))
    head = frames[:end]
    assert len(head) % 2 == 0, head
    return [(head[i], head[i + 1]) for i in range(0, len(head), 2)]


def expected_runs(device: int, gains: tuple[float, float, float] = (0.1, 0.01, 0.0),
                  counts: int = 1024) -> list[tuple[tuple[int, bytes], tuple[int, bytes]]]:
    steps = [(sent.to_frame(), request.to_frame()) for sent, request in configuration_steps(device, gains, counts)]
    return [steps[0], steps[1], steps[2], steps[3], steps[4], steps[6], steps[7], steps[8]]  # 5 and 6 are equal


def assert_configured_in_order(frames: list[tuple[int, bytes]], device: int, **kw: Any) -> None:
    runs = collapse(configuration_pairs(frames))
    assert [item for item, _ in runs] == expected_runs(device, **kw)
    assert runs[4][1] >= 2  # closed loop, then the control mode: SpeedEnable and the mode request twice


# -- settings ------------------------------------------------------------------------------------------------------


def test_can_settings_defaults_validation_and_registry() -> None:
    c = CanSettings.of(can_config())
    assert (c.interface, c.channel, c.bitrate, c.status_rate_hz, c.wheel_timeout_s) == (
        "socketcan", "can0", 1_000_000, 25.0, 0.2)
    assert (c.speed_gains, c.encoder_counts, c.startup_timeout_s, c.resume_after_fault, c.reconnect_period_s) == (
        (0.1, 0.01, 0.0), 1024, 30.0, False, 1.0)
    assert dict(c.options) == {}
    # the r100 values: gear 34.97 (ridgeback_hardware.cpp:50), radius 0.0759, k 0.5945 (control.yaml:17-18)
    assert (c.feedback, c.on_power_reset, c.gear_ratio, c.wheel_radius_m, c.wheel_lever_m) == (
        "auto", "reconfigure", clearpath.GEAR_RATIO, clearpath.WHEEL_RADIUS_M, pytest.approx(clearpath.K_M, abs=1e-12))
    assert CanSettings.of(can_config(interface="slcan_tcp")).interface == "slcan_tcp"
    assert BASE_BACKENDS.load("can") is CanBaseBackend and BASE_BACKENDS.settings_class("can") is CanSettings
    from_yaml: Any = [1, 2, 3]  # a YAML list
    assert CanSettings.of(can_config(speed_gains=from_yaml)).speed_gains == (1.0, 2.0, 3.0)
    with pytest.raises(ConfigError, match=r"^can\.interface 'pcan-usb'.*(socketcand.*virtual|slcan.*socketcan)"):
        can_config(interface="pcan-usb")
    for bad in ({"interface": ""}, {"channel": ""}, {"bitrate": 0}, {"bitrate": 1e6},
                {"status_rate_hz": 0.0}, {"status_rate_hz": 500.0}, {"wheel_timeout_s": 0.01},
                {"speed_gains": (0.1, 0.01)}, {"speed_gains": (0.1, -0.01, 0.0)}, {"speed_gains": (0.1, 0.0, 1e6)},
                {"speed_gains": (0.1, math.nan, 0.0)}, {"encoder_counts": 0}, {"encoder_counts": 1024.0},
                {"startup_timeout_s": 0.0}, {"resume_after_fault": "false"}, {"reconnect_period_s": 0.0},
                {"options": {"bitrate": 500000}}, {"options": ["host"]}, {"feedback": "sometimes"},
                {"on_power_reset": "ignore"}, {"gear_ratio": 0.0}, {"gear_ratio": math.inf}, {"wheel_lever_m": -0.59},
                {"wheel_radius_m": 0.0}, {"can_interface": "slcan"}):
        with pytest.raises(ConfigError, match=rf"^can\.{next(iter(bad))}"):
            can_config(**bad)


def test_the_flat_can_settings_of_before_are_refused_with_the_new_form() -> None:
    """Backends own their settings: a profile's ``can_channel: can1`` (or ``wheel_timeout_s``) at the driver's level
    is refused with the section it belongs in; the ``sim`` backend has no ``can`` section."""
    with pytest.raises(ConfigError, match=r'^can_channel "can1": .*\{backend: can, can: \{channel: "can1"\}\}'):
        RidgebackConfig.profile_settings({"backend": "can", "can_channel": "can1"})
    with pytest.raises(ConfigError, match=r"^wheel_timeout_s 0.5: .*\{backend: can, can: \{wheel_timeout_s: 0.5"):
        RidgebackConfig.profile_settings({"backend": "can", "wheel_timeout_s": 0.5})
    with pytest.raises(ConfigError, match=r"^can \(a section\): the settings of the 'can' backend, but backend"):
        RidgebackConfig.profile_settings({"backend": "sim", "can": {"channel": "can1"}})
    keywords = RidgebackConfig.profile_settings({"backend": "can", "rate_hz": 40.0, "can": {"channel": "can1"}})
    assert CanSettings.of(RidgebackConfig(name="ridgeback", **keywords)).channel == "can1"


PROFILE_HEAD = """\
robot: mm1
router: tcp/127.0.0.1:7447
groups: [[ridgeback]]
processes:
  ridgeback:
    module: drivers.ridgeback
    settings:
      backend: can
"""


@pytest.mark.parametrize(("lines", "line", "message"), [
    ("      can:\n        channel: can1\n        wheel_timeout_s: 0.01\n", 11, "can.wheel_timeout_s 0.01"),
    ("      can_channel: can1\n", 9, 'can_channel "can1": a setting of the \'can\' backend, now \'channel\''),
])
def test_a_bad_can_setting_in_a_profile_is_named_at_its_line(tmp_path: Any, lines: str, line: int,
                                                             message: str) -> None:
    path = tmp_path / "profile.yaml"
    path.write_text(PROFILE_HEAD + lines)
    with pytest.raises(ProfileError) as error:
        node_config(load_profile(path), "ridgeback", RidgebackConfig)
    assert f"{path}:{line}" in str(error.value) and message in str(error.value)


def test_fault_bits_are_named_from_the_protocol() -> None:
    assert fault_bit_names(int(ids.Fault.CURRENT | ids.Fault.BUS_VOLTAGE)) == "CURRENT, BUS_VOLTAGE"
    assert fault_bit_names(0x80) == "0x80"


# -- start-up -------------------------------------------------------------------------------------------------------


def test_start_up_configures_each_driver_in_order_byte_exact_over_slcan() -> None:
    with slcan_base(speed_gains=(0.25, 0.015, 0.001), encoder_counts=2048) as (base, pumas, _):
        base.until_executing()
        for device in DEVICES:
            wait_until(lambda d=device: pumas.count(d, StatusFault.API), "a status request",
                       timeout_s=WAIT_S)  # type: ignore[misc]
            assert_configured_in_order(pumas.frames(device), device, gains=(0.25, 0.015, 0.001), counts=2048)
        # then each cycle: speed, position, fault and power requests of every driver
        wait_until(lambda: all(pumas.count(d, api) >= 3 for d in DEVICES
                               for api in (StatusSpeed.API, StatusPosition.API, StatusFault.API)), "status requests",
                   timeout_s=WAIT_S)
        assert base.backend.state is State.COMMANDING and base.backend.fault() is None


def test_no_driver_answering_fails_the_start_naming_every_wheel() -> None:
    server = SlcanBusServer()
    try:
        config = slcan_config(server, startup_timeout_s=0.5)
        with pytest.raises(DeviceError) as error:
            CanBaseBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
        text = str(error.value)
        for wheel, device in (("FL", 5), ("FR", 4), ("RL", 2), ("RR", 3)):
            assert f"{wheel} (device {device}) did not answer (at step 1 (power flag))" in text
    finally:
        server.close()


def test_one_silent_driver_at_start_is_named() -> None:
    server = SlcanBusServer()
    pumas = ScriptedPumaResponder(server.bus)
    pumas.silent.add(clearpath.DEVICE["RR"])
    try:
        config = slcan_config(server, startup_timeout_s=1.0)
        with pytest.raises(DeviceError, match=r"RR \(device 3\) did not answer") as error:
            CanBaseBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
        assert "FL" not in str(error.value)
    finally:
        pumas.close()
        server.close()


def test_an_unreachable_bus_is_retried_then_fails_the_start() -> None:
    server = SlcanBusServer()
    channel = server.channel
    server.close()  # nothing listens there any more
    config = can_config(interface="slcan", channel=channel, options={"sleep_after_open": 0.0}, startup_timeout_s=0.3,
                        reconnect_period_s=0.1)
    with pytest.raises(DeviceError, match="cannot be opened within startup_timeout_s"):
        CanBaseBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]


# -- commands and readings -----------------------------------------------------------------------------------------


GOLDEN_TWISTS = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.3, -0.2, 0.4)]
"""vx = 1 m/s, vy = 1 m/s, wz = 1 rad/s, and a mixed twist."""


@pytest.mark.parametrize("twist", GOLDEN_TWISTS)
def test_a_twist_sends_clearpaths_golden_speed_set_points_over_slcan(twist: tuple[float, float, float]) -> None:
    """Golden frames: the four SpeedSet frames Clearpath's Ridgeback driver sends for the twist, computed here from
    its formulas (tests/clearpath_reference.py: mecanum_drive_controller.cpp:266-269, ridgeback_hardware.cpp:53-55
    and :70, driver.cpp:109-112, :142-150, :199-203), byte for byte."""
    with slcan_base() as (base, pumas, _):
        until_commanding(base, pumas)
        before = len(pumas.setpoints_since(0))
        base.backend.send(np.array(twist))
        sent = wait_until(lambda: pumas.setpoints_since(before)[:4] if len(pumas.setpoints_since(before)) >= 4
                          else None, "the four set-points", timeout_s=WAIT_S)
        omega = clearpath.wheel_speeds(*twist)
        expected = {clearpath.DEVICE[w]: clearpath.fixed16_16(clearpath.setpoint_rpm(w, omega[w]))
                    for w in clearpath.WHEELS}
        assert {s.device: s.to_frame()[1] for s in sent} == expected
        assert [s.to_frame()[0] for s in sent] == [0x02020480 | clearpath.DEVICE[w] for w in clearpath.WHEELS]
        for s in sent:  # the compiled driver rounds its gear ratio to a float: 27 of 2**16 RPM at 1 m/s
            wheel = next(w for w in clearpath.WHEELS if clearpath.DEVICE[w] == s.device)
            raw = int.from_bytes(s.to_frame()[1], "little", signed=True)
            assert abs(raw - clearpath.setpoint_raw_as_compiled(wheel, omega[wheel])) <= 64
    if twist == (1.0, 0.0, 0.0):  # the numbers: FL (device 5) -4399.72 RPM, FR (device 4) +4399.72
        values = {clearpath.DEVICE[w]: clearpath.decode_fixed16_16(expected[clearpath.DEVICE[w]])
                  for w in clearpath.WHEELS}
        assert values[5] == pytest.approx(-4399.72, abs=0.005) and values[4] == pytest.approx(4399.72, abs=0.005)
        assert values[2] == pytest.approx(-4399.72, abs=0.005) and values[3] == pytest.approx(4399.72, abs=0.005)


@pytest.mark.parametrize(("settings", "k", "gear"), [({"wheel_lever_m": 0.59}, 0.59, clearpath.GEAR_RATIO),
                                                    ({"gear_ratio": 24.0}, clearpath.K_M, 24.0)])
def test_the_lever_and_the_gear_ratio_are_settings(settings: dict[str, float], k: float, gear: float) -> None:
    """k 0.59 (the ROS 2 r100 control.yaml:24) and another gear ratio give Clearpath's frames for those values."""
    with slcan_base(**settings) as (base, pumas, _):
        until_commanding(base, pumas)
        before = len(pumas.setpoints_since(0))
        base.backend.send(np.array([0.2, -0.1, 0.5]))
        sent = wait_until(lambda: pumas.setpoints_since(before)[:4] if len(pumas.setpoints_since(before)) >= 4
                          else None, "the four set-points", timeout_s=WAIT_S)
        omega = clearpath.wheel_speeds(0.2, -0.1, 0.5, k=k)
        assert {s.device: s.to_frame()[1] for s in sent} == {
            clearpath.DEVICE[w]: clearpath.fixed16_16(clearpath.setpoint_rpm(w, omega[w], gear))
            for w in clearpath.WHEELS}


def test_against_polling_firmware_everything_is_requested_at_25_hz_and_set_points_go_at_most_once_a_cycle() -> None:
    with slcan_base() as (base, pumas, _):
        until_commanding(base, pumas)
        stop = threading.Event()
        commander = threading.Thread(target=lambda: [base.backend.send(np.array([0.2, 0.0, 0.0]))
                                                     for _ in iter(lambda: stop.wait(0.02), True)], daemon=True)
        commander.start()  # the driver's 50 Hz tick
        try:
            rates = pumas.requests_per_s(3.0)
        finally:
            stop.set()
            commander.join()
    LOG.warning("requests/s against a polling firmware: %s", rates)
    for name in ("StatusSpeed", "StatusPosition", "StatusFault", "StatusPower"):
        assert 4 * 25 * 0.6 <= rates[name] <= 4 * 25 * 1.1, rates  # each wheel's, each 25 Hz cycle
    assert rates["SpeedSet"] <= 4 * 25 * 1.1, rates  # four set-points at most once a 25 Hz cycle, not 50 Hz


def test_against_streaming_firmware_only_the_power_flag_is_requested_as_clearpaths_driver_does() -> None:
    with slcan_base() as (base, pumas, _):
        pumas.stream(50.0)
        until_commanding(base, pumas)
        wait_until(lambda: all(all(base.backend.logic.streamed(w).values()) for w in WHEEL_ORDER), "auto to settle",
                   timeout_s=WAIT_S)
        rates = pumas.requests_per_s(2.0)
        readings = len(base.readings)
        wait_until(lambda: len(base.readings) > readings + 10, "readings of the streamed speeds", timeout_s=WAIT_S)
    LOG.warning("requests/s against a streaming firmware: %s", rates)
    assert rates["StatusSpeed"] == rates["StatusPosition"] == rates["StatusFault"] == 0.0, rates
    assert 4 * 25 * 0.6 <= rates["StatusPower"] <= 4 * 25 * 1.1, rates  # ridgeback_hardware.cpp:129-135


@pytest.mark.parametrize("mode", ["streamed", "polled"])
def test_the_feedback_setting_forces_either_way(mode: str) -> None:
    with slcan_base(feedback=mode) as (base, pumas, _):
        pumas.stream(50.0)
        until_commanding(base, pumas)
        rates = pumas.requests_per_s(1.0)
    if mode == "streamed":
        assert rates["StatusSpeed"] == rates["StatusPosition"] == rates["StatusFault"] == 0.0, rates
    else:
        assert min(rates["StatusSpeed"], rates["StatusPosition"], rates["StatusFault"]) >= 4 * 25 * 0.6, rates
    assert rates["StatusPower"] >= 4 * 25 * 0.6, rates


def test_odometry_follows_the_16_16_wrap() -> None:
    """The status position is an int32 of 1/65536 revolution: +32768 revolutions wrap to -32768 (driver.h:354-357).
    Crossing it forward must not read as 65536 revolutions backwards."""
    with slcan_base() as (base, pumas, _):
        with pumas.lock:  # each motor 0.5 revolutions short of the wrap, each in its own direction
            pumas.position_revs.update({clearpath.DEVICE[w]: clearpath.DIRECTION[w] * (32768 - 0.5)
                                        for w in clearpath.WHEELS})
        base.until_executing()
        wait_until(lambda: base.readings, "a reading", timeout_s=WAIT_S)
        with pumas.lock:  # then one revolution forward over 20 cycles: across the wrap
            pumas.position_steps = ({clearpath.DEVICE[w]: clearpath.DIRECTION[w] / 20 for w in clearpath.WHEELS}, 20)
        wait_until(lambda: pumas.position_steps is None, "the wheels' turn", timeout_s=WAIT_S)
        with pumas.lock:
            assert all(abs(v) > 32000 and v * clearpath.DIRECTION[w] < 0  # wrapped: the sign flipped
                       for w, v in ((w, pumas.wrapped(clearpath.DEVICE[w])) for w in clearpath.WHEELS))
        one_revolution_m = 2.0 * math.pi * WHEEL_RADIUS_M / clearpath.GEAR_RATIO

        def turned() -> bool:  # the four wheels' positions arrive in separate frames: until the last, a yaw shows
            x, y, yaw = base.backend.odometry
            return x == pytest.approx(one_revolution_m, rel=1e-3) and abs(y) < 1e-4 and abs(yaw) < 1e-6

        try:
            wait_until(turned, "the odometry of one revolution forward", timeout_s=WAIT_S)
        except AssertionError:
            raise AssertionError(f"odometry {base.backend.odometry}, one revolution is {one_revolution_m} m") from None


def test_a_restarted_driver_reconfigures_all_four_and_commanding_carries_on_as_clearpaths_driver() -> None:
    """ridgeback_hardware.cpp:136-154: a power flag set on one driver reconfigures every driver, no fault."""
    with slcan_base() as (base, pumas, _):
        until_commanding(base, pumas)
        marks = {d: len(pumas.frames(d)) for d in DEVICES}
        pumas.reboot(2)
        wait_until(lambda: base.backend.counters.power_resets >= 1, "the restart seen", timeout_s=WAIT_S)
        for d in DEVICES:  # every driver configured again (its gains written and read back again)
            wait_until(lambda d=d: SpeedP(d, 0.1).to_frame() in pumas.frames(d)[marks[d]:], f"device {d} again",
                       timeout_s=WAIT_S)  # type: ignore[misc]
        base.until_executing()
        assert base.backend.fault() is None and base.backend.state is State.COMMANDING
        with pumas.lock:
            assert pumas.power[2] == 0 and pumas.mode[2] == ids.ControlMode.SPEED
        before = len(pumas.setpoints_since(0))
        base.backend.send(np.array([0.2, 0.0, 0.0]))
        wait_until(lambda: any(s.value != 0.0 for s in pumas.setpoints_since(before)), "commanding again",
                   timeout_s=WAIT_S)


def test_the_speed_replies_read_back_as_clearpaths_conversion_gives_them() -> None:
    """Status speeds [motor RPM] per device; the expected twist is Clearpath's reading of them (driver.cpp:622-626,
    odometry.cpp:99-101), not the project's conversion."""
    rpm = {5: -812.25, 4: 790.5, 2: -801.0, 3: 777.75}  # exact in 16.16; the left motors turn the other way
    with slcan_base() as (base, pumas, _):
        base.until_executing()
        with pumas.lock:
            pumas.speed_rpm.update(rpm)
        expected = clearpath.body_twist({w: clearpath.status_speed_rad_s(w, rpm[clearpath.DEVICE[w]])
                                         for w in clearpath.WHEELS})
        before = time.time_ns()

        def latest() -> BaseReading | None:  # a cycle may mix old and new speeds: the next ones are all new
            r = base.readings[-1] if base.readings else None
            return r if r is not None and r.stamp_ns > before and abs(r.vx - expected[0]) < 1e-6 else None

        reading = wait_until(latest, "a reading of the new speeds", timeout_s=WAIT_S)
        assert np.allclose([reading.vx, reading.vy, reading.wz], expected, atol=1e-9, rtol=0.0)
        assert reading.vx > 0.0 and reading.stamp_ns <= time.time_ns()


def test_odometry_integrates_the_wheel_positions() -> None:
    with slcan_base() as (base, pumas, _):
        base.until_executing()
        wait_until(lambda: base.readings, "a reading", timeout_s=WAIT_S)
        with pumas.lock:  # one wheel revolution forward over 40 cycles: Clearpath's joint position + 2 pi
            # (driver.cpp:616-620: rad = revs * 2 pi / (gear * direction), so revs = gear * direction)
            pumas.position_steps = ({clearpath.DEVICE[w]: clearpath.GEAR_RATIO * clearpath.DIRECTION[w] / 40
                                     for w in clearpath.WHEELS}, 40)
        wait_until(lambda: pumas.position_steps is None, "the wheels' turn", timeout_s=WAIT_S)
        wait_until(lambda: base.backend.odometry[0] > 2.0 * math.pi * WHEEL_RADIUS_M * 0.9999, "the odometry",
                   timeout_s=WAIT_S)
        x, y, yaw = base.backend.odometry
        assert x == pytest.approx(2.0 * math.pi * WHEEL_RADIUS_M, abs=1e-4)
        # the responder moves all four at FL's request but their replies arrive over a few ms: matched in time by
        # interpolation, the wheels look a little apart mid-step (a small sideways drift), never at the end
        assert abs(y) < 1e-3 and abs(yaw) < 1e-6


def test_frames_of_other_devices_and_undecodable_frames_are_counted_not_fatal() -> None:
    with slcan_base() as (base, _, server):
        base.until_executing()
        server.send(StatusSpeed(7, 1.0).arbitration_id, StatusSpeed(7, 1.0).to_frame()[1])  # another device
        server.send(0x123, b"\x01", is_extended=False)  # a standard id
        server.send(StatusSpeed.API | 5, b"\x01\x02\x03")  # a driver's id, a wrong length
        wait_until(lambda: base.backend.counters.undecodable_frames >= 1 and base.backend.counters.ignored_frames >= 2,
                   "the counts", timeout_s=WAIT_S)
        assert base.backend.executing and base.backend.fault() is None


# -- faults ----------------------------------------------------------------------------------------------------------


def test_a_fault_status_stops_all_four_and_names_the_wheel() -> None:
    with slcan_base() as (base, pumas, _):
        until_commanding(base, pumas)
        base.backend.send(np.array([0.3, 0.0, 0.0]))
        wait_until(lambda: len(pumas.setpoints_since(4)) >= 4, "the set-points", timeout_s=WAIT_S)
        before = len(pumas.setpoints_since(0))
        with pumas.lock:
            pumas.fault_bits[2] = int(ids.Fault.CURRENT | ids.Fault.TEMPERATURE)
        fault = base.until_faulted()
        assert "RL (device 2) fault status 0x03: CURRENT, TEMPERATURE" in fault
        zeros = wait_until(lambda: pumas.setpoints_since(before) if len(pumas.setpoints_since(before)) >= 4 else None,
                           "the zero set-points", timeout_s=WAIT_S)
        assert sorted(s.device for s in zeros) == sorted(DEVICES) and all(s.value == 0.0 for s in zeros)
        base.backend.send(np.array([0.3, 0.0, 0.0]))  # dropped while faulted
        status = pumas.count(5, StatusFault.API)
        wait_until(lambda: pumas.count(5, StatusFault.API) > status + 5, "more status cycles", timeout_s=WAIT_S)
        assert all(s.value == 0.0 for s in pumas.setpoints_since(before)) and not base.backend.executing


def test_a_silent_driver_stops_the_others_and_is_named() -> None:
    with slcan_base(wheel_timeout_s=0.5) as (base, pumas, _):
        until_commanding(base, pumas)
        before = len(pumas.setpoints_since(0))
        with pumas.lock:
            pumas.silent.add(4)
        fault = base.until_faulted()
        assert "FR (device 4) silent for" in fault and "wheel_timeout_s 0.5: no answer" in fault
        zeros = wait_until(lambda: pumas.setpoints_since(before) if len(pumas.setpoints_since(before)) >= 3 else None,
                           "the zero set-points", timeout_s=WAIT_S)
        assert {s.device for s in zeros} == {5, 2, 3} and all(s.value == 0.0 for s in zeros)


def stall_after_the_next_requests(backend: CanBaseBackend, stall_s: float) -> threading.Event:
    """The whole process stalls (as under SIGSTOP) for ``stall_s`` right after the cycle thread's next requests
    went out: the cycle thread keeps the interpreter, no other thread runs, the replies wait unread."""
    send = backend._send_frames
    armed, done = threading.Event(), threading.Event()
    armed.set()

    def stalling(frames: list[tuple[int, bytes]]) -> bool:
        sent = send(frames)
        if armed.is_set() and threading.current_thread().name == "ridgeback-can-cycle" \
                and any(not data for _, data in frames):
            armed.clear()
            interval = sys.getswitchinterval()
            sys.setswitchinterval(10.0)
            try:
                end = time.monotonic() + stall_s
                while time.monotonic() < end:
                    pass
            finally:
                sys.setswitchinterval(interval)
            done.set()
        return sent

    backend._send_frames = stalling  # type: ignore[method-assign]
    return done


def test_a_stalled_process_is_not_taken_for_silent_drivers() -> None:
    """The requests went out, then the process stalled (a SIGSTOP, a long pause): the first cycle after it
    must not call the drivers silent (it did: the driver stopped the base after SIGSTOP/SIGCONT in
    tests/test_drivers_ridgeback_can_process.py, about one run in three)."""
    with slcan_base(wheel_timeout_s=0.2) as (base, pumas, _):
        until_commanding(base, pumas)
        stalled = stall_after_the_next_requests(base.backend, 1.0)
        wait_until(stalled.is_set, "the stall", timeout_s=WAIT_S)
        before = pumas.count(5, StatusSpeed.API)
        wait_until(lambda: pumas.count(5, StatusSpeed.API) > before + 10, "cycles after the stall", timeout_s=WAIT_S)
        assert base.backend.fault() is None and base.backend.executing
        assert base.backend.counters.stalls == 1


def test_a_driver_silent_across_a_stall_is_still_found() -> None:
    with slcan_base(wheel_timeout_s=0.2) as (base, pumas, _):
        until_commanding(base, pumas)
        with pumas.lock:
            pumas.silent.add(3)
        stall_after_the_next_requests(base.backend, 1.0)
        fault = base.until_faulted()
        assert fault.startswith("RR (device 3) silent for"), fault


def test_bus_off_error_frame_over_socketcand_stops_the_base() -> None:
    bus = VirtualCanBus()
    server = SocketcandBusServer(bus=bus)
    pumas = ScriptedPumaResponder(bus)
    backend: CanBaseBackend | None = None
    try:
        config = can_config(interface="socketcand", channel="can0", options={"host": "127.0.0.1", "port": server.port},
                            startup_timeout_s=WAIT_S, resume_after_fault=True, wheel_timeout_s=WHEEL_TIMEOUT_S)
        backend = CanBaseBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
        base = Base(backend)
        base.until_executing()
        server.set_bus_off(True)
        fault = base.until_faulted()
        assert "CAN error frame 0x40 (bus off)" in fault
        server.set_bus_off(False)  # restarted: the drivers answer again, the backend configures and resumes
        base.until_executing()
        assert backend.fault() is None
    finally:
        if backend is not None:
            backend.close()
        pumas.close()
        server.close()


def test_resume_after_fault_reconfigures_and_commands_again() -> None:
    with slcan_base(resume_after_fault=True) as (base, pumas, _):
        base.until_executing()
        with pumas.lock:
            pumas.fault_bits[5] = int(ids.Fault.GATE_DRIVE)
        assert "FL (device 5) fault status 0x08: GATE_DRIVE" in base.until_faulted()
        configured_once = len(pumas.frames(5))
        with pumas.lock:
            pumas.fault_bits[5] = 0
        base.until_executing()
        again = pumas.frames(5)[configured_once:]
        power_write = StatusPower(5, 1).to_frame()
        assert power_write in again  # the configuration was sent again
        first = again.index(power_write)
        assert again[first:first + 2] == [power_write, Request.of(StatusPower, 5).to_frame()]
        before = len(pumas.setpoints_since(0))
        base.backend.send(np.array([0.2, 0.0, 0.0]))
        wait_until(lambda: len(pumas.setpoints_since(before)) >= 4, "set-points after the recovery", timeout_s=WAIT_S)


def test_without_resume_after_fault_the_base_stays_stopped() -> None:
    with slcan_base(resume_after_fault=False) as (base, pumas, _):
        base.until_executing()
        with pumas.lock:
            pumas.fault_bits[3] = int(ids.Fault.BUS_VOLTAGE)
        assert "RR (device 3) fault status 0x04: BUS_VOLTAGE" in base.until_faulted()
        with pumas.lock:
            pumas.fault_bits[3] = 0
        status = pumas.count(3, StatusFault.API)
        wait_until(lambda: pumas.count(3, StatusFault.API) > status + 10, "more status cycles", timeout_s=WAIT_S)
        assert not base.backend.executing and base.backend.fault() is not None
        assert StatusPower(3, 1).to_frame() not in pumas.frames(3)[-40:]  # not configured again


def test_with_on_power_reset_fault_a_restarted_driver_is_a_fault_then_reconfigured() -> None:
    with slcan_base(resume_after_fault=True, on_power_reset="fault") as (base, pumas, _):
        base.until_executing()
        pumas.reboot(2)
        assert "RL (device 2) power flag set" in base.until_faulted()
        base.until_executing()
        with pumas.lock:
            assert pumas.power[2] == 0 and pumas.mode[2] == ids.ControlMode.SPEED
            assert pumas.values[2][SpeedP.API] == SpeedP(2, 0.1).to_frame()[1]
            assert {SpeedI.API, SpeedD.API, EncoderLines.API, SpeedReference.API, PositionReference.API} <= set(
                pumas.values[2])


def test_a_lost_bus_stops_the_base_and_is_reopened() -> None:
    server = SlcanBusServer()
    port = server.port
    pumas = ScriptedPumaResponder(server.bus)
    backend: CanBaseBackend | None = None
    again: SlcanBusServer | None = None
    try:
        config = slcan_config(server, resume_after_fault=True, reconnect_period_s=0.1)
        backend = CanBaseBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
        base = Base(backend)
        base.until_executing()
        pumas.close()
        server.close()  # the adapter is gone: python-can's recv or send fails
        fault = base.until_faulted()
        assert "CAN bus slcan socket://127.0.0.1:" in fault and "lost" in fault
        again = SlcanBusServer(port=port)
        pumas = ScriptedPumaResponder(again.bus)
        base.until_executing()
        assert backend.fault() is None
    finally:
        if backend is not None:
            backend.close()
        pumas.close()
        server.close()
        if again is not None:
            again.close()
