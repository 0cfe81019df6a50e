"""The Ridgeback base emulator: four Puma drivers on one emulated CAN bus, served over TCP, and the control tick.

``RidgebackEmulator(config, wheels).start()`` puts four :class:`PumaDevice` (FL 5, FR 4, RL 2, RR 3,
:data:`~emulators.ridgeback.wiring.DEVICE_NUMBER`) on one :class:`VirtualCanBus`, serves that bus on 127.0.0.1 as SLCAN
(:class:`SlcanBusServer`, python-can ``interface="slcan", channel="socket://127.0.0.1:PORT"``) and/or
socketcand (:class:`SocketcandBusServer`), and runs the control tick at ``rate_hz``. Each frame a client
sends reaches every device (on the client's thread); the replies go back on the bus to every client.

The control tick (:meth:`RidgebackEmulator.step`): each device's commanded motor RPM becomes the wheel's
speed command [rad/s] through the emulator's own statement of the wiring (:mod:`emulators.ridgeback.wiring`,
from Clearpath's sources: the gearbox 34.97, the left motors mounted mirrored), the wheel source advances one
tick, and each device's status speed and position are set from the measured wheel the same way. Time is the
emulator's tick time (``tick_count / rate_hz``): the set-point watchdog counts control ticks, so a test that
calls ``step`` is deterministic. ``start(clock=False)`` runs no tick thread (tests, the node).

With ``feedback: streamed`` (the default) each driver also sends its speed, position and current every
``rate_hz / stream_rate_hz`` ticks and its fault status every ``rate_hz / status_stream_rate_hz`` ticks,
unrequested (:meth:`PumaDevice.feedback_frames`, :meth:`PumaDevice.status_frames`); with ``polled`` it only answers.

Faults by method call, as the UR emulator: :meth:`silence`, :meth:`fault`, :meth:`power_reset`, :meth:`bus_off`,
:meth:`drop_frames`, :meth:`clear`.
"""

from __future__ import annotations

import logging
import threading

import numpy as np

from emulators.can_bus import SlcanBusServer, SocketcandBusServer, VirtualCanBus
from emulators.ridgeback.config import RidgebackEmulatorConfig
from emulators.ridgeback.errors import RidgebackEmulatorError
from emulators.ridgeback.puma_device import PumaDevice
from emulators.ridgeback.wheel_source import FirstOrderWheelModel, WheelSample, WheelSource
from emulators.ridgeback.wiring import DEVICE_NUMBER, motor_revs, motor_rpm, wheel_rad_s
from emulators.service import EmulatorService
from mm_description.mecanum import Wheel

log = logging.getLogger(__name__)


def wheel_of(name: str | int | Wheel) -> Wheel:
    """A wheel from its name (``FL``, ``fr``...), its index in the wheel order or the Wheel itself."""
    if isinstance(name, Wheel):
        return name
    if isinstance(name, str):
        try:
            return Wheel[name.strip().upper()]
        except KeyError:
            raise RidgebackEmulatorError(f"a wheel is one of FL, FR, RL, RR, got {name!r}") from None
    if isinstance(name, int) and not isinstance(name, bool) and 0 <= name < len(Wheel):
        return Wheel(name)
    raise RidgebackEmulatorError(f"a wheel is one of FL, FR, RL, RR, got {name!r}")


class RidgebackEmulator(EmulatorService):
    """Four emulated Puma drivers on one CAN bus (see the module docstring)."""

    thread_name = "ridgeback-emulator"
    error_type = RidgebackEmulatorError

    def __init__(self, config: RidgebackEmulatorConfig | None = None, wheels: WheelSource | None = None) -> None:
        super().__init__()
        self.config = config or RidgebackEmulatorConfig()
        c = self.config
        self.wheels = wheels if wheels is not None else FirstOrderWheelModel(c.tau_s)
        self.dt_s = 1.0 / c.rate_hz
        self.tick_s = self.dt_s
        self.bus = VirtualCanBus()
        self.devices: dict[Wheel, PumaDevice] = {
            wheel: PumaDevice(number, setpoint_timeout_s=c.setpoint_timeout_s, bus_voltage_v=c.bus_voltage_v,
                              temperature_c=c.temperature_c, free_speed_rpm=c.free_speed_rpm)
            for wheel, number in DEVICE_NUMBER.items()}
        self.tick_count = 0
        self.frames_received = 0
        """Data frames the clients put on the bus (every one reaches every device)."""
        self.replies_sent = 0
        self.replies_lost = 0
        """Replies the bus did not deliver (bus off, drop rate)."""
        self.streamed_frames = 0
        """Frames a streaming firmware sent unrequested."""
        self._stream_every = max(1, round(c.rate_hz / c.stream_rate_hz))
        self._status_every = max(1, round(c.rate_hz / c.status_stream_rate_hz))
        self.last_sample: WheelSample = self.wheels.sample()
        self.last_command = np.zeros(len(Wheel))
        """The wheel speed commands [rad/s] of the last tick (FL, FR, RL, RR)."""
        self._lock = threading.Lock()
        self.slcan: SlcanBusServer | None = None
        self.socketcand: SocketcandBusServer | None = None

    # -- life cycle (start, close, ``with`` and the tick thread: :class:`~emulators.service.EmulatorService`) ----

    def _open(self) -> None:
        """Serve the bus on the configured ports (the tick thread: ``start(clock=True)``)."""
        c = self.config
        self.bus.add_listener(self._on_frame)
        self._on_close(lambda: self.bus.remove_listener(self._on_frame))
        if c.slcan_port is not None:
            self.slcan = SlcanBusServer(c.host, c.slcan_port, bus=self.bus)
            self._on_close(self.slcan.close)
        if c.socketcand_port is not None:
            self.socketcand = SocketcandBusServer(c.host, c.socketcand_port, bus=self.bus, can_channel=c.can_channel)
            self._on_close(self.socketcand.close)

    def _started(self) -> None:
        log.info("Ridgeback emulator: SLCAN %s, socketcand %s, %.0f Hz, set-point watchdog %.3f s",
                 self.slcan.port if self.slcan else "off", self.socketcand.port if self.socketcand else "off",
                 self.config.rate_hz, self.config.setpoint_timeout_s)

    @property
    def slcan_port(self) -> int:
        return self._port_of(self.slcan, "no SLCAN server (not started, or slcan_port None)")

    @property
    def slcan_channel(self) -> str:
        """python-can's channel for the SLCAN server: ``socket://127.0.0.1:PORT``."""
        return f"socket://127.0.0.1:{self.slcan_port}"

    @property
    def socketcand_port(self) -> int:
        return self._port_of(self.socketcand, "no socketcand server (not started, or socketcand_port None)")

    @property
    def time_s(self) -> float:
        """Emulator time [s]: control ticks x period."""
        return self.tick_count * self.dt_s

    def device(self, wheel: str | int | Wheel) -> PumaDevice:
        return self.devices[wheel_of(wheel)]

    # -- the bus ---------------------------------------------------------------------------------------------

    def _on_frame(self, arbitration_id: int, data: bytes, is_extended: bool) -> None:
        if not is_extended:
            return
        with self._lock:
            self.frames_received += 1
            now = self.time_s
            replies = [frame for device in self.devices.values()
                       for frame in device.handle_frame(arbitration_id, data, now)]
        for reply_id, reply_data in replies:
            if self.bus.send(reply_id, reply_data):
                self.replies_sent += 1
            else:
                self.replies_lost += 1

    def handle(self, arbitration_id: int, data: bytes = b"") -> list[tuple[int, bytes]]:
        """A frame as if a client had sent it, in-process: the replies (also put on the bus)."""
        replies: list[tuple[int, bytes]] = []
        with self._lock:
            self.frames_received += 1
            for device in self.devices.values():
                replies += device.handle_frame(arbitration_id, data, self.time_s)
        for reply in replies:
            if self.bus.send(*reply):
                self.replies_sent += 1
            else:
                self.replies_lost += 1
        return replies

    # -- the control tick ------------------------------------------------------------------------------------

    def step(self, ticks: int = 1) -> WheelSample:
        """Advance ``ticks`` control periods; the wheels after the last one. A streaming firmware's frames go on
        the bus at the end of their tick (every ``rate_hz / stream_rate_hz`` ticks, ``/ status_stream_rate_hz``)."""
        for _ in range(ticks):
            streamed: list[tuple[int, bytes]] = []
            with self._lock:
                self.tick_count += 1
                now = self.time_s
                command = np.array([wheel_rad_s(wheel, self.devices[wheel].commanded_motor_rpm(now))
                                    for wheel in Wheel])
                self.last_command = command
                sample = self.wheels.advance(self.dt_s, command)
                for wheel in Wheel:
                    self.devices[wheel].set_measured(motor_rpm(wheel, sample.speeds[wheel]),
                                                     motor_revs(wheel, sample.positions[wheel]))
                self.last_sample = sample
                if self.config.feedback == "streamed":
                    if self.tick_count % self._stream_every == 0:
                        streamed += [f for d in self.devices.values() for f in d.feedback_frames()]
                    if self.tick_count % self._status_every == 0:
                        streamed += [f for d in self.devices.values() for f in d.status_frames()]
            for frame in streamed:
                if self.bus.send(*frame):
                    self.streamed_frames += 1
                else:
                    self.replies_lost += 1
        return self.last_sample

    # -- faults ----------------------------------------------------------------------------------------------

    def silence(self, wheel: str | int | Wheel, silent: bool = True) -> None:
        """The wheel's driver answers nothing and ignores everything (its motor then stops by its watchdog)."""
        with self._lock:
            self.device(wheel).set_silent(silent)
        log.warning("fault: %s driver %s", wheel_of(wheel).name, "silent" if silent else "answering")

    def fault(self, wheel: str | int | Wheel, code: int) -> None:
        """The wheel's driver reports fault ``code`` (``ids.Fault`` bits) and its motor stops."""
        with self._lock:
            self.device(wheel).set_fault(code)
        log.warning("fault: %s driver fault code 0x%02X", wheel_of(wheel).name, code)

    def power_reset(self, wheel: str | int | Wheel) -> None:
        """The wheel's driver restarts (a brown-out): power flag set, configuration lost, motor stopped."""
        with self._lock:
            self.device(wheel).power_reset()
        log.warning("fault: %s driver power reset", wheel_of(wheel).name)

    def bus_off(self, off: bool = True) -> None:
        """Take the whole bus off (nothing is delivered either way) or back on."""
        self.bus.set_bus_off(off)
        log.warning("fault: CAN bus %s", "off" if off else "on")

    def drop_frames(self, rate: float) -> None:
        """Lose each frame on the bus with probability ``rate`` (seeded)."""
        self.bus.drop_rate = rate

    def clear(self) -> None:
        """Every device answering and fault-free, the bus on, no frame loss."""
        with self._lock:
            for device in self.devices.values():
                device.clear_faults()
        self.bus.set_bus_off(False)
        self.bus.drop_rate = 0.0
        log.info("faults cleared")

    def apply_control(self, line: str) -> str:
        """A fault command in words (the standalone emulator's stdin, ``htmpc-stack inject``): ``silence FL``,
        ``answer FL``, ``fault FL 4``, ``power-reset FL``, ``bus-off``, ``bus-on``, ``drop 0.1``, ``clear``; returns
        what was done."""
        words = line.split()
        try:
            match [w.lower() for w in words]:
                case ["silence", wheel]:
                    self.silence(wheel)
                case ["answer", wheel]:
                    self.silence(wheel, False)
                case ["fault", wheel, code]:
                    self.fault(wheel, int(code, 0))
                case ["power-reset", wheel]:
                    self.power_reset(wheel)
                case ["bus-off"]:
                    self.bus_off(True)
                case ["bus-on"]:
                    self.bus_off(False)
                case ["drop", rate]:
                    self.drop_frames(float(rate))
                case ["clear"]:
                    self.clear()
                case _:
                    raise RidgebackEmulatorError(
                        f"unknown control {line.strip()!r}: silence W | answer W | fault W CODE | power-reset W | "
                        "bus-off | bus-on | drop RATE | clear (W: FL FR RL RR)")
        except ValueError as error:
            return f"error: {error}"
        return "ok: " + " ".join(words)
