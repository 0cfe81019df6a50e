"""One emulated Puma motor driver: decoded frames in, reply frames out; no I/O and no clock (time is passed in).

:meth:`PumaDevice.handle_frame` takes a frame off the bus (``arbitration_id, data, now_s``) and returns the
frames the driver puts back on it; :meth:`PumaDevice.commanded_motor_rpm` is what its speed loop drives the
motor toward at ``now_s``, and :meth:`PumaDevice.set_measured` feeds back what the motor did (the emulator's
control tick does both). Every message is one of :mod:`protocols.puma.messages`.

Protocol facts used (``protocols.puma`` docstrings, from Clearpath's ``puma_motor_driver``; PROTOCOLS.md):

- a value id with no data is a request: the reply is the same id with the value (every value frame is
  answered: status, the set-points, gains, references, encoder lines); a value frame with data is a write;
- ``SpeedEnable`` / ``VoltageEnable`` (no data) enter speed / voltage mode (STATUS_CONTROL_MODE reports it);
- the power flag is 1 after power-up (and after a system reset) until the host writes it;
- the duty cycle is the voltage command as sent (8.8, -1..1) and its status is 8.8 of ``duty * 128`` (the
  host divides by 128);
- system frames (halt, resume, reset, heartbeat, enumerate) carry device 0 (every device) or the device's
  number.

Decisions (no fact available locally; docs/RIDGEBACK_EMULATOR.md lists them):

- a write of the power flag with a non-zero value clears it (the host writes 1); 0 is ignored;
- a write of a status value other than the power flag, and any frame for another device, is ignored;
- the set-point watchdog: in speed or voltage mode, if no set-point (``SpeedSet`` / ``VoltageSet``) has
  arrived for ``setpoint_timeout_s`` (default 0.2 s: five periods of the real host's 25 Hz cycle) the
  set-point becomes 0 (its read-back says so) and :attr:`DeviceCounters.watchdog_trips` counts it;
- halt: the motor stops and set-points are ignored until resume; reset: the power-up state (configuration
  lost, power flag 1), the injected faults stay; heartbeat: counted, no reply; enumerate: the device answers
  with its ACK frame (API class ACK, index 0: ``0x02022000 | device``, no data);
- voltage mode drives the motor at ``duty * free_speed_rpm``; speed disable / voltage disable leave the
  motor unpowered (commanded 0); current and output voltage are plausible, not a motor model;
- injected faults: *silent* (nothing is answered, nothing is taken in), a *fault code* (the ``Fault`` bits,
  reported by STATUS_FAULT; the motor stops while it is set), cleared by :meth:`clear_faults`; a *power reset*
  (:meth:`power_reset`: the power-up state, as a brown-out would leave it);
- the streaming firmware (the emulator's ``feedback: streamed``): :meth:`feedback_frames` (speed, position,
  current) and :meth:`status_frames` (fault) are what the driver sends unrequested, on the status ids, as
  Clearpath's driver reads them (``ridgeback_hardware.cpp:87-98``; ``puma_motor_driver`` ``driver.cpp:64-107``
  takes any status frame with data, requested or not); the emulator's tick decides when;
- the position counter is an int32 of 1/65536 revolution (``driver.h:354-357``): past +32768 revolutions it wraps
  to -32768, as an integer counter does (the codec would clip it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from emulators.ridgeback.errors import RidgebackEmulatorError
from emulators.ridgeback.wiring import ENCODER_LINES
from protocols.puma import ids
from protocols.puma import messages as m
from protocols.puma.errors import PumaProtocolError

DEFAULT_SETPOINT_TIMEOUT_S = 0.2
"""The set-point watchdog (an emulator decision: five periods of the real host's 25 Hz cycle)."""
DEFAULT_BUS_VOLTAGE_V = 48.0
"""Bus voltage reported (an assumption: a 48 V battery; 8.8 holds up to 127.99)."""
DEFAULT_TEMPERATURE_C = 30.0
DEFAULT_FREE_SPEED_RPM = 5000.0
"""Motor speed at full duty in voltage mode (an assumption: above the ~4800 RPM of 1.1 m/s at the wheel)."""
IDLE_CURRENT_A = 0.3
CURRENT_PER_RPM_ERROR_A = 0.01
MAX_CURRENT_A = 20.0
POSITION_SPAN_REVS = 65536.0
"""The span of the 16.16 position counter [revolutions]."""
ACK_API = ids.build_id(ids.DeviceType.MOTOR, ids.Manufacturer.LUMINARY_MICRO, ids.ApiClass.ACK, 0)
"""The ACK frame's id without device number (0x02022000): the emulator's answer to an enumerate."""

Frame = tuple[int, bytes]


@dataclass
class DeviceCounters:
    """What one device has seen and done (for tests and logs)."""

    frames: int = 0
    """Frames addressed to this device (or broadcast) that it took in."""
    replies: int = 0
    ignored: int = 0
    """Frames for it it did not act on: silent, halted set-points, status writes, protocol errors."""
    protocol_errors: int = 0
    setpoints: int = 0
    watchdog_trips: int = 0
    heartbeats: int = 0


class PumaDevice:
    """The state of one Puma driver with device number ``device`` (1..63); see the module docstring."""

    def __init__(self, device: int, *, setpoint_timeout_s: float = DEFAULT_SETPOINT_TIMEOUT_S,
                 bus_voltage_v: float = DEFAULT_BUS_VOLTAGE_V, temperature_c: float = DEFAULT_TEMPERATURE_C,
                 free_speed_rpm: float = DEFAULT_FREE_SPEED_RPM) -> None:
        if isinstance(device, bool) or not isinstance(device, int) or not 1 <= device <= ids.DEVICE_NUMBER_MASK:
            raise RidgebackEmulatorError(f"a Puma device number is an integer in 1..63, got {device!r}")
        for name, value in (("setpoint_timeout_s", setpoint_timeout_s), ("free_speed_rpm", free_speed_rpm)):
            if not (math.isfinite(value) and value > 0.0):
                raise RidgebackEmulatorError(f"{name} must be finite and > 0, got {value!r}")
        self.device = device
        self.setpoint_timeout_s = float(setpoint_timeout_s)
        self.bus_voltage_v = float(bus_voltage_v)
        self.temperature_c = float(temperature_c)
        self.free_speed_rpm = float(free_speed_rpm)
        self.counters = DeviceCounters()
        self.silent = False
        self.fault_code = 0
        self.measured_rpm = 0.0
        self.measured_revs = 0.0
        self._power_up()

    def _power_up(self) -> None:
        self.mode = ids.ControlMode.VOLTAGE
        self.enabled = False
        self.power_flag = 1
        self.halted = False
        self.speed_setpoint_rpm = 0.0
        self.duty_setpoint = 0.0
        self.gains = [0.0, 0.0, 0.0]
        self.speed_reference = int(ids.ReferenceSource.NONE)
        self.position_reference = int(ids.ReferenceSource.NONE)
        self.encoder_lines = 0
        self._last_setpoint_s: float | None = None

    # -- faults ----------------------------------------------------------------------------------------------

    def set_silent(self, silent: bool = True) -> None:
        """Silent: the device answers nothing and ignores every frame (a dead or unplugged driver)."""
        self.silent = bool(silent)

    def set_fault(self, code: int) -> None:
        """Report ``code`` (``ids.Fault`` bits, 1..255) in STATUS_FAULT; the motor stops while it is set."""
        if isinstance(code, bool) or not isinstance(code, int) or not 1 <= code <= 0xFF:
            raise RidgebackEmulatorError(f"a fault code is an integer in 1..255 (ids.Fault bits), got {code!r}")
        self.fault_code = code

    def clear_faults(self) -> None:
        """Not silent, no fault code."""
        self.silent = False
        self.fault_code = 0

    # -- the motor -------------------------------------------------------------------------------------------

    def _watchdog(self, now_s: float) -> None:
        if (self.enabled and self._last_setpoint_s is not None
                and now_s - self._last_setpoint_s > self.setpoint_timeout_s):
            if self.speed_setpoint_rpm != 0.0 or self.duty_setpoint != 0.0:
                self.counters.watchdog_trips += 1
            self.speed_setpoint_rpm = 0.0
            self.duty_setpoint = 0.0
            self._last_setpoint_s = None

    def commanded_motor_rpm(self, now_s: float) -> float:
        """The motor speed [RPM] the driver drives toward at ``now_s`` (0 if stopped for any reason)."""
        self._watchdog(now_s)
        if not self.enabled or self.halted or self.fault_code:
            return 0.0
        if self.mode == ids.ControlMode.SPEED:
            return self.speed_setpoint_rpm
        if self.mode == ids.ControlMode.VOLTAGE:
            return self.duty_setpoint * self.free_speed_rpm
        return 0.0

    def set_measured(self, motor_rpm: float, motor_revs: float) -> None:
        """What the motor did: its speed [RPM] and position [revolutions] (reported by the status; the position
        wrapped into the 16.16 counter's [-32768, 32768))."""
        self.measured_rpm = float(motor_rpm)
        self.measured_revs = (float(motor_revs) + POSITION_SPAN_REVS / 2) % POSITION_SPAN_REVS - POSITION_SPAN_REVS / 2

    def power_reset(self) -> None:
        """The driver restarts (a brown-out): the power-up state, power flag set, configuration lost; injected faults
        stay."""
        self._power_up()

    def feedback_frames(self) -> list[Frame]:
        """What a streaming firmware sends unrequested each stream period: speed, position, current (none if silent)."""
        if self.silent:
            return []
        return [self._value(t).to_frame() for t in (m.StatusSpeed, m.StatusPosition, m.StatusCurrent)]

    def status_frames(self) -> list[Frame]:
        """What a streaming firmware sends unrequested each status period: the fault status (none if silent)."""
        return [] if self.silent else [self._value(m.StatusFault).to_frame()]

    @property
    def duty_cycle(self) -> float:
        """The output duty cycle, -1..1: the command in voltage mode, else the speed's share of free speed."""
        if not self.enabled or self.halted or self.fault_code:
            return 0.0
        if self.mode == ids.ControlMode.VOLTAGE:
            return self.duty_setpoint
        return max(-1.0, min(1.0, self.measured_rpm / self.free_speed_rpm))

    @property
    def current_a(self) -> float:
        if not self.enabled or self.halted or self.fault_code:
            return 0.0
        error = abs(self.speed_setpoint_rpm - self.measured_rpm) if self.mode == ids.ControlMode.SPEED else 0.0
        return min(MAX_CURRENT_A, IDLE_CURRENT_A + CURRENT_PER_RPM_ERROR_A * error)

    # -- the bus ---------------------------------------------------------------------------------------------

    def is_addressed(self, arbitration_id: int) -> bool:
        """Whether a frame on ``arbitration_id`` is for this device (its number, or a broadcast system frame)."""
        if not 0 <= arbitration_id <= ids.ID_MASK:
            return False
        fields = ids.parse_id(arbitration_id)
        if fields.device_type == ids.DeviceType.BROADCAST and fields.manufacturer == ids.Manufacturer.BROADCAST:
            return fields.device_number in (0, self.device)
        return fields.device_number == self.device

    def handle_frame(self, arbitration_id: int, data: bytes, now_s: float) -> list[Frame]:
        """A frame off the bus at ``now_s`` [s]: the frames this device replies with (none if not for it)."""
        if not self.is_addressed(arbitration_id):
            return []
        if self.silent:
            self.counters.ignored += 1
            return []
        try:
            message = m.decode(arbitration_id, data)
        except PumaProtocolError:
            self.counters.protocol_errors += 1
            self.counters.ignored += 1
            return []
        return self.handle(message, now_s)

    def handle(self, message: m.PumaMessage, now_s: float) -> list[Frame]:
        """A decoded message for this device at ``now_s`` [s]: the reply frames."""
        if self.silent:
            self.counters.ignored += 1
            return []
        self.counters.frames += 1
        self._watchdog(now_s)
        if isinstance(message, m.Request):
            reply = self._value(message.message_type)
            self.counters.replies += 1
            return [reply.to_frame()]
        replies = self._command(message, now_s)
        self.counters.replies += len(replies)
        return replies

    def _command(self, message: m.PumaMessage, now_s: float) -> list[Frame]:
        match message:
            case m.SpeedEnable():
                self.mode, self.enabled = ids.ControlMode.SPEED, True
                self.speed_setpoint_rpm, self._last_setpoint_s = 0.0, now_s
            case m.VoltageEnable():
                self.mode, self.enabled = ids.ControlMode.VOLTAGE, True
                self.duty_setpoint, self._last_setpoint_s = 0.0, now_s
            case m.SpeedDisable():
                if self.mode == ids.ControlMode.SPEED:
                    self.enabled, self.speed_setpoint_rpm = False, 0.0
            case m.VoltageDisable():
                if self.mode == ids.ControlMode.VOLTAGE:
                    self.enabled, self.duty_setpoint = False, 0.0
            case m.SpeedSet(value=value):
                return self._setpoint(now_s, speed=value)
            case m.VoltageSet(value=value):
                return self._setpoint(now_s, duty=value)
            case m.SpeedP(value=value):
                self.gains[0] = value
            case m.SpeedI(value=value):
                self.gains[1] = value
            case m.SpeedD(value=value):
                self.gains[2] = value
            case m.SpeedReference(value=value):
                self.speed_reference = value
            case m.PositionReference(value=value):
                self.position_reference = value
            case m.EncoderLines(value=value):
                self.encoder_lines = value
            case m.StatusPower(value=value):
                if value:
                    self.power_flag = 0
                else:
                    self.counters.ignored += 1
            case m.SystemHalt():
                self.halted = True
            case m.SystemResume():
                self.halted = False
            case m.SystemReset():
                self._power_up()
            case m.Heartbeat():
                self.counters.heartbeats += 1
            case m.Enumerate():
                return [(ACK_API | self.device, b"")]
            case _:  # a status value written by the host: nothing to do
                self.counters.ignored += 1
        return []

    def _setpoint(self, now_s: float, *, speed: float | None = None, duty: float | None = None) -> list[Frame]:
        if self.halted:
            self.counters.ignored += 1
            return []
        if speed is not None:
            self.speed_setpoint_rpm = speed
        if duty is not None:
            self.duty_setpoint = max(-1.0, min(1.0, duty))
        self._last_setpoint_s = now_s
        self.counters.setpoints += 1
        return []

    def _value(self, message_type: type[m._Frame]) -> m._Frame:
        d = self.device
        values: dict[type[m._Frame], float | int] = {
            m.SpeedSet: self.speed_setpoint_rpm,
            m.VoltageSet: self.duty_setpoint,
            m.SpeedP: self.gains[0],
            m.SpeedI: self.gains[1],
            m.SpeedD: self.gains[2],
            m.SpeedReference: self.speed_reference,
            m.PositionReference: self.position_reference,
            m.EncoderLines: self.encoder_lines,
            m.StatusDutyCycle: self.duty_cycle * 128.0,
            m.StatusBusVoltage: self.bus_voltage_v,
            m.StatusCurrent: self.current_a,
            m.StatusTemperature: self.temperature_c,
            m.StatusPosition: self.measured_revs,
            m.StatusSpeed: self.measured_rpm,
            m.StatusFault: self.fault_code,
            m.StatusPower: self.power_flag,
            m.StatusControlMode: int(self.mode),
            m.StatusOutputVoltage: self.duty_cycle * self.bus_voltage_v,
            m.StatusAnalogInput: 0.0,
        }
        return message_type(d, values[message_type])  # type: ignore[call-arg]

    @property
    def encoder_counts(self) -> float:
        """The motor position in encoder counts (the configured lines, else the Ridgeback's 1024)."""
        return self.measured_revs * (self.encoder_lines or ENCODER_LINES)
