"""Ridgeback backend ``can``: the base's four Puma motor drivers on a CAN bus, through python-can.

The bus is ``can.Bus(interface=can_interface, channel=can_channel, bitrate=can_bitrate, **can_options)``
(``socketcan``/``can0`` on the robot; ``slcan`` over ``socket://`` or ``socketcand`` against an emulated bus).
The protocol is :mod:`protocols.puma`; docs/RIDGEBACK_CAN.md lists the facts and their sources.

Threads: a *receive* thread reads the bus, decodes the replies of the four drivers (front-left 5, front-right
4, rear-left 2, rear-right 3) and acts on them at once (a fault status, an error frame); a *cycle* thread
runs at ``status_rate_hz``: it sends the configuration steps of drivers being configured, requests every
configured driver's speed, position, fault and power status (the real node requests only the power flag and
the set-point; the speed, position and fault are what odometry and fault detection need), detects silent
drivers and re-opens a lost bus. The status requests come from that thread, not from :meth:`send`, so that
readings and fault detection go on while nothing is commanded (during a fault, before the first command).

Start-up (in the constructor, bounded by ``startup_timeout_s``): the bus is opened, again every
``reconnect_period_s`` while python-can cannot open it; then every driver is configured by
:func:`protocols.puma.sequence.configuration_steps`, one step per cycle: the step's frame, then its
request; the step is done when the reply equals the expected frame byte for byte (the power flag read back
0, the control mode SPEED, every other value read back as written) and the next step is sent the next cycle.
A driver that has not verified its last step by ``startup_timeout_s`` fails the start with a
:class:`DeviceError` naming the wheel, its device number and the step it was at. The backend commands once
all four are configured and each has reported a fault status of zero.

Commands: :meth:`send` turns the base twist into the four wheel speeds (``mm_description.mecanum``, the description's
wheel radius and lever), each into its motor's RPM (:mod:`drivers.ridgeback.wiring`: the gear ratio times the motor
direction, FL -1, FR +1, RL -1, RR +1, as Clearpath's driver does) and sends four ``SpeedSet`` frames (FL, FR, RL,
RR), only while :attr:`executing`. The Puma drivers hold the last set-point: the backend sets all four to zero before
it starts commanding, and if :meth:`send` has not been called for :data:`COMMAND_HOLD_S` while commanding, the cycle
thread sets all four to zero.

Readings: when all four drivers have reported a speed since the last reading, the forward kinematics of
the four wheel speeds is announced as a :class:`BaseReading`, stamped with the stack clock (wall time,
``time.time_ns``) at the arrival of the cycle's last speed reply. Odometry (x, y, yaw in the frame of the
pose at start) is integrated from the wheel positions each time all four have reported a new one: the wheel
angle increments through the forward kinematics give the body displacement, integrated on SE(2)
(:func:`~mm_description.mecanum.integrate_twist`); it is :attr:`CanBaseBackend.odometry` and is logged every
:data:`ODOMETRY_LOG_S` (the BaseReading carries the twist only). It restarts from the current wheel
positions after a re-configuration (a restarted driver counts from zero again).

Faults: a driver's fault status non-zero (its bits named by :class:`protocols.puma.ids.Fault`), a driver that
has not answered a request sent ``wheel_timeout_s`` ago, a driver's power flag set (it restarted and lost its
configuration), an error frame (named by its Linux CAN error class: bus off 0x40, ...; a bare "controller
restarted" 0x100 is logged only) and an exception from python-can (the bus is down: it is shut down and
re-opened every ``reconnect_period_s``). On a fault the backend sends a zero set-point to every driver still
answering, then no more set-points; :attr:`executing` is False and :meth:`fault` says which wheel (FL/FR/RL/RR
and its device number) and why, in the protocol's words. With ``resume_after_fault`` it re-configures the four
drivers once all four answer, none reports a fault and the bus is not off, then commands again; without it, it
stays stopped (still reading) until restarted.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import Final

import can
import numpy as np
from numpy.typing import NDArray

from drivers.ridgeback.backend import BaseBackend, BaseReading
from drivers.ridgeback.config import RidgebackConfig
from drivers.ridgeback.wiring import DEVICE_NUMBER, motor_revs_to_wheel, motor_rpm_to_wheel, wheel_to_motor_rpm
from htmpc_stack.node import Node
from mm_description.errors import DeviceError
from mm_description.geometry import WHEEL_LEVER_M, WHEEL_RADIUS_M
from mm_description.mecanum import WHEEL_ORDER, Wheel, integrate_twist, twist_from_wheel_speeds, wheel_speeds_from_twist
from protocols.puma import ids
from protocols.puma.errors import PumaProtocolError
from protocols.puma.messages import (
    PumaMessage,
    Request,
    SpeedSet,
    StatusControlMode,
    StatusFault,
    StatusPosition,
    StatusPower,
    StatusSpeed,
    decode,
)
from protocols.puma.sequence import configuration_steps

COMMAND_HOLD_S: Final = 0.5
"""While commanding, no :meth:`~CanBaseBackend.send` for this long [s] sets the four drivers to zero."""
ODOMETRY_LOG_S: Final = 10.0
"""The integrated odometry is logged at most this often [s]."""
RECEIVE_TIMEOUT_S: Final = 0.05
"""The receive thread's ``bus.recv`` timeout [s]: how soon it notices :meth:`~CanBaseBackend.close`."""
UNDECODABLE_LOGGED: Final = 5
"""The first undecodable frames are logged one by one; the rest are only counted."""

STEP_NAMES: Final = ("power flag", "position reference", "speed reference", "encoder lines", "closed loop",
                     "control mode", "speed P gain", "speed I gain", "speed D gain")
"""The configuration steps of :func:`protocols.puma.sequence.configuration_steps`, for messages."""

CAN_ERR_BUSOFF: Final = 0x40
CAN_ERR_RESTARTED: Final = 0x100
CAN_ERROR_CLASSES: Final = {0x1: "TX timeout", 0x2: "lost arbitration", 0x4: "controller problem",
                            0x8: "protocol violation", 0x10: "transceiver status", 0x20: "no ACK on transmission",
                            CAN_ERR_BUSOFF: "bus off", 0x80: "bus error", CAN_ERR_RESTARTED: "controller restarted"}
"""Error classes of an error frame's id (Linux ``include/uapi/linux/can/error.h``, CAN_ERR_*)."""
FAULT_NAMES: Final = {f.value: f.name for f in ids.Fault}

_EXPECTED_STEP_REPLY: Final = {0: StatusPower, 4: StatusControlMode, 5: StatusControlMode}
"""Steps whose reply is not the written value: the power flag reads back 0, the mode reads back SPEED."""


class State(Enum):
    """What the backend does now."""

    CONFIGURING = "configuring"
    COMMANDING = "commanding"
    FAULTED = "faulted"


@dataclass
class WheelStatus:
    """What one wheel's driver last said, and where its configuration stands."""

    wheel: Wheel
    device: int
    steps: list[tuple[PumaMessage, Request]]
    step: int = 0
    """The configuration step being verified; ``len(steps)`` once configured."""
    last_reply_s: float = -math.inf
    """Monotonic time of the driver's last frame [s]."""
    awaiting_s: float | None = None
    """Monotonic time of the oldest request sent since the driver's last frame [s]; None: none pending."""
    speed_rpm: float | None = None
    speed_fresh: bool = False
    position_revs: float | None = None
    position_fresh: bool = False
    fault_bits: int = 0
    fault_s: float = -math.inf
    """Monotonic time of the last fault status [s]."""
    last_reply: dict[int, bytes] = field(default_factory=dict)
    """The last data of each reply id, for the start-up error message."""

    @property
    def name(self) -> str:
        return f"{self.wheel.name} (device {self.device})"

    @property
    def configured(self) -> bool:
        return self.step >= len(self.steps)

    def expected_reply(self) -> tuple[int, bytes]:
        """The frame that verifies the current step."""
        sent, request = self.steps[self.step]
        reply_type = _EXPECTED_STEP_REPLY.get(self.step)
        if reply_type is StatusPower:
            return StatusPower(self.device, 0).to_frame()
        if reply_type is StatusControlMode:
            return StatusControlMode(self.device, ids.ControlMode.SPEED).to_frame()
        return request.arbitration_id, sent.to_frame()[1]


def fault_bit_names(bits: int) -> str:
    """The names of a fault status's bits (protocols.puma.ids.Fault), unknown bits in hex."""
    names = [name for value, name in FAULT_NAMES.items() if bits & value]
    unknown = bits & ~sum(FAULT_NAMES)
    if unknown:
        names.append(f"0x{unknown:02X}")
    return ", ".join(names)


def error_frame_words(error_id: int) -> str:
    """An error frame's id in the Linux CAN error classes' names."""
    names = [name for value, name in CAN_ERROR_CLASSES.items() if error_id & value]
    return f"0x{error_id:X} ({', '.join(names) if names else 'unknown class'})"


class CanBaseBackend(BaseBackend):
    """The Ridgeback's four Puma drivers over python-can; see the module docstring."""

    announces_readings = True

    def __init__(self, node: Node, config: RidgebackConfig) -> None:
        self._log: logging.Logger = node.log
        self._config = config
        self._period_s = 1.0 / config.status_rate_hz
        self._lock = threading.Lock()  # the state, the wheels and the bus reference
        self._send_lock = threading.Lock()  # one frame at a time on the bus
        self._stop = threading.Event()
        self._wheels = [WheelStatus(w, DEVICE_NUMBER[w],
                                    configuration_steps(DEVICE_NUMBER[w], config.speed_gains,
                                                        config.encoder_counts)) for w in WHEEL_ORDER]
        self._by_device = {w.device: w for w in self._wheels}
        self._state = State.CONFIGURING
        self._starting = True
        self._may_resume = True
        self._fault: str | None = None
        self._fault_since_s = -math.inf
        self._bus_off = False
        self._last_send_s = -math.inf
        self._held = False
        self._pose = np.zeros(3)
        self._odometry_positions: list[float] | None = None
        self._last_odometry_log_s = time.monotonic()
        self._next_open_s = -math.inf
        self._last_cycle_s: float | None = None
        self.stalls = 0
        """Cycles that came more than ``wheel_timeout_s`` after the previous one (the process stalled)."""
        self.undecodable_frames = 0
        """Frames with a driver's id that protocols.puma cannot decode."""
        self.ignored_frames = 0
        """Frames that are not from the four drivers (other devices, standard ids, requests)."""
        self.sent_commands = 0
        """SpeedSet commands sent by :meth:`send` (four frames each)."""
        self._bus: can.BusABC | None = None
        deadline = time.monotonic() + config.startup_timeout_s
        self._bus = self._open_until(deadline)
        self._receiver = threading.Thread(target=self._receive_loop, name="ridgeback-can-receive", daemon=True)
        self._cycler = threading.Thread(target=self._cycle_loop, name="ridgeback-can-cycle", daemon=True)
        self._receiver.start()
        self._cycler.start()
        try:
            self._wait_configured(deadline)
        except BaseException:
            self.close()
            raise
        with self._lock:
            self._starting = False
        self._log.info("the four Puma drivers are configured (gains P %g, I %g, D %g, %d encoder lines)",
                       *config.speed_gains, config.encoder_counts)

    # -- the driver's interface ------------------------------------------------------------------------------

    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        """Set the four drivers' speeds for the base twist (vx, vy, wz); nothing while not executing."""
        wheel_speeds = wheel_speeds_from_twist(velocity, radius=WHEEL_RADIUS_M, lever=WHEEL_LEVER_M)
        frames = [SpeedSet(DEVICE_NUMBER[w], wheel_to_motor_rpm(w, float(s)))
                  for w, s in zip(WHEEL_ORDER, wheel_speeds, strict=True)]
        with self._lock:
            if self._state is not State.COMMANDING:
                return
            self._last_send_s = time.monotonic()
            self._held = False
        if any(f.saturated for f in frames):
            self._log.warning("a set-point beyond the 16.16 range is sent clipped: %s", frames)
        if self._send_frames([f.to_frame() for f in frames]):
            self.sent_commands += 1

    def read(self) -> BaseReading | None:
        return None  # readings are announced as they arrive

    def fault(self) -> str | None:
        """The current fault (the first cause, then what is wrong now if that differs); None while not faulted."""
        with self._lock:
            if self._fault is None:
                return None
            now = self._problems(time.monotonic())
        extra = [p for p in now if p not in self._fault]
        return "; ".join([self._fault, *(f"now: {p}" for p in extra)])

    @property
    def executing(self) -> bool:
        """Sends reach the drivers only while commanding (see :class:`VelocityBackend`)."""
        with self._lock:
            return self._state is State.COMMANDING

    @property
    def state(self) -> State:
        with self._lock:
            return self._state

    @property
    def odometry(self) -> tuple[float, float, float]:
        """The pose (x [m], y [m], yaw [rad]) integrated from the wheel positions, from the pose at start."""
        with self._lock:
            x, y, yaw = (float(v) for v in self._pose)
        return x, y, yaw

    def close(self) -> None:
        self._stop.set()
        for thread in (getattr(self, "_cycler", None), getattr(self, "_receiver", None)):
            if thread is not None and thread.is_alive() and thread is not threading.current_thread():
                thread.join(timeout=2.0)
        with self._lock:
            bus, self._bus = self._bus, None
            if self._state is State.COMMANDING:
                self._state = State.FAULTED
        if bus is not None:
            bus.shutdown()

    # -- start-up --------------------------------------------------------------------------------------------

    def _open(self) -> can.BusABC:
        c = self._config
        return can.Bus(interface=c.can_interface, channel=c.can_channel, bitrate=c.can_bitrate, **c.can_options)

    def _open_until(self, deadline: float) -> can.BusABC:
        """Open the bus, again every ``reconnect_period_s`` while it cannot be opened, until ``deadline``."""
        c = self._config
        count = 0
        while True:
            count += 1
            try:
                return self._open()
            except (can.CanError, OSError) as error:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    raise DeviceError(f"the CAN bus {c.can_interface} {c.can_channel} cannot be opened within "
                                      f"startup_timeout_s {c.startup_timeout_s:g} s ({count} attempts): "
                                      f"{error}") from None
                self._log.warning("start-up: cannot open the CAN bus %s %s (attempt %d): %s; trying again in "
                                  "%.1f s", c.can_interface, c.can_channel, count, error,
                                  min(c.reconnect_period_s, left))
                time.sleep(min(c.reconnect_period_s, left))

    def _wait_configured(self, deadline: float) -> None:
        while True:
            with self._lock:
                if all(w.configured for w in self._wheels):
                    return
            if time.monotonic() > deadline:
                break
            time.sleep(min(0.01, self._period_s))
        with self._lock:
            missing = [self._start_problem(w) for w in self._wheels if not w.configured]
        raise DeviceError(f"the Puma drivers did not answer their configuration within startup_timeout_s "
                          f"{self._config.startup_timeout_s:g} s on {self._config.can_interface} "
                          f"{self._config.can_channel}: {'; '.join(missing)}")

    def _start_problem(self, w: WheelStatus) -> str:
        step = f"step {w.step + 1} ({STEP_NAMES[w.step]})"
        if w.last_reply_s == -math.inf:
            return f"{w.name} did not answer (at {step})"
        reply_id, _ = w.expected_reply()
        got = w.last_reply.get(reply_id)
        return f"{w.name} did not verify {step}" + (f": read back {got.hex()}" if got is not None else "")

    # -- the cycle thread ------------------------------------------------------------------------------------

    def _cycle_loop(self) -> None:
        next_s = time.monotonic()
        while not self._stop.is_set():
            try:
                self._cycle(time.monotonic())
            except Exception:  # the thread lives on
                self._log.exception("Ridgeback CAN cycle failed")
            next_s += self._period_s
            delay = next_s - time.monotonic()
            if delay < -self._period_s:  # late by more than a cycle (a loaded machine): no burst to catch up
                next_s = time.monotonic()
                delay = 0.0
            self._stop.wait(max(0.0, delay))

    def _cycle(self, now: float) -> None:
        with self._lock:
            bus = self._bus
        if bus is None:
            self._reopen(now)
            return
        frames: list[tuple[int, bytes]] = []
        fault: str | None = None
        start = False
        with self._lock:
            # A cycle more than wheel_timeout_s after the previous one: this process did not run (frozen, a
            # stall); the replies to the last requests may wait unread in the socket. The silence is judged
            # from now, not from the requests sent before the stall.
            stall_s = now - self._last_cycle_s if self._last_cycle_s is not None else 0.0
            stalled = stall_s > self._config.wheel_timeout_s
            self._last_cycle_s = now
            if stalled:
                self.stalls += 1
                for w in self._wheels:
                    if w.awaiting_s is not None:
                        w.awaiting_s = now
            state = self._state
            if state is State.FAULTED and self._may_resume and not self._problems(now) \
                    and all(w.fault_s > self._fault_since_s for w in self._wheels):
                self._log.warning("the four Puma drivers answer without a fault: configuring them again")
                self._reset_configuration()
                state = self._state
            if state is State.CONFIGURING or self._starting:  # a fault at start-up: the start still completes
                for w in self._wheels:
                    if not w.configured:
                        sent, request = w.steps[w.step]
                        frames += [sent.to_frame(), request.to_frame()]
                start = state is State.CONFIGURING and all(w.configured for w in self._wheels) and all(
                    w.fault_s > self._fault_since_s and w.fault_bits == 0 for w in self._wheels)
            for w in self._wheels:
                if w.configured or state is State.FAULTED:  # a faulted driver is asked, to see it recover
                    frames += [Request.of(m, w.device).to_frame()
                               for m in (StatusSpeed, StatusPosition, StatusFault, StatusPower)]
            if state is not State.FAULTED and not self._starting and not stalled:
                # silent: no answer to a request sent wheel_timeout_s ago (a late cycle is not the driver's silence)
                timeout = self._config.wheel_timeout_s
                silent = [self._silent(w, now) for w in self._wheels
                          if w.awaiting_s is not None and now - w.awaiting_s > timeout]
                if silent:
                    fault = "; ".join(silent)
            for w in self._wheels:
                if w.awaiting_s is None:
                    w.awaiting_s = now  # every driver is sent a request or a configuration step each cycle
            hold = state is State.COMMANDING and not self._held and now - self._last_send_s > COMMAND_HOLD_S
            if hold:
                self._held = True
        if stalled:
            self._log.warning("the CAN cycle came %.2f s after the previous one (this process stalled): the "
                              "drivers' silence is judged from now", stall_s)
        if fault is not None:
            self._set_fault(fault)
            return
        if start and self._send_frames([SpeedSet(w.device, 0.0).to_frame() for w in self._wheels]):
            with self._lock:  # zero set-points first: a driver may hold one from before the configuration
                if self._state is State.CONFIGURING:
                    self._start_commanding()
        if hold:
            self._log.warning("no command for %.1f s: the four drivers are set to zero", COMMAND_HOLD_S)
            frames = [SpeedSet(w.device, 0.0).to_frame() for w in self._wheels] + frames
        self._send_frames(frames)

    def _silent(self, w: WheelStatus, now: float) -> str:
        if w.last_reply_s == -math.inf:
            return f"{w.name} does not answer"
        return (f"{w.name} silent for {now - w.last_reply_s:.2f} s (wheel_timeout_s {self._config.wheel_timeout_s:g}: "
                "no answer to the requests)")

    def _reset_configuration(self) -> None:
        """Configure every driver again (under the lock)."""
        self._state = State.CONFIGURING
        for w in self._wheels:
            w.step = 0
            w.speed_fresh = w.position_fresh = False
        self._odometry_positions = None

    def _start_commanding(self) -> None:
        """All four configured and without a fault: command (under the lock)."""
        was = self._fault
        self._state = State.COMMANDING
        self._fault = None
        self._last_send_s = time.monotonic()
        self._held = True  # the set-points are zero until the first command
        self._log.warning("commanding the Ridgeback%s", f" again after: {was}" if was else "")

    def _reopen(self, now: float) -> None:
        if now < self._next_open_s:
            return
        self._next_open_s = now + self._config.reconnect_period_s
        try:
            bus = self._open()
        except (can.CanError, OSError) as error:
            self._log.debug("re-opening the CAN bus failed: %s", error)
            return
        with self._lock:
            self._bus = bus
            self._bus_off = False
        self._log.warning("re-opened the CAN bus %s %s; commanding %s", self._config.can_interface,
                          self._config.can_channel, "once the four drivers answer without a fault"
                          if self._may_resume else "not resumed (resume_after_fault: false)")

    # -- the receive thread ----------------------------------------------------------------------------------

    def _receive_loop(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                bus = self._bus
            if bus is None:
                self._stop.wait(self._period_s)
                continue
            try:
                msg = bus.recv(timeout=RECEIVE_TIMEOUT_S)
            except (can.CanError, OSError, ValueError) as error:  # the bus is down (a closed socket: ValueError)
                if not self._stop.is_set():
                    self._lost(bus, f"receive failed: {error}")
                continue
            if msg is None:
                continue
            try:
                self._on_message(msg, time.monotonic(), time.time_ns())
            except Exception:  # the thread lives on
                self._log.exception("Ridgeback CAN frame handling failed")

    def _on_message(self, msg: can.Message, now: float, now_ns: int) -> None:
        if msg.is_error_frame:
            self._on_error_frame(msg.arbitration_id)
            return
        if not msg.is_extended_id or msg.is_remote_frame:
            self.ignored_frames += 1
            return
        fields = ids.parse_id(msg.arbitration_id)
        w = self._by_device.get(fields.device_number)
        if w is None or fields.device_type != ids.DeviceType.MOTOR \
                or fields.manufacturer != ids.Manufacturer.LUMINARY_MICRO:
            self.ignored_frames += 1
            return
        data = bytes(msg.data)
        try:
            message = decode(msg.arbitration_id, data)
        except PumaProtocolError as error:
            self.undecodable_frames += 1
            if self.undecodable_frames <= UNDECODABLE_LOGGED:
                self._log.warning("undecodable frame from %s: %s", w.name, error)
            return
        if isinstance(message, Request) or not data:
            self.ignored_frames += 1  # a request or command on a driver's id is not a driver's reply
            return
        fault: str | None = None
        reading: BaseReading | None = None
        with self._lock:
            self._bus_off = False  # a frame arrived: the bus carries traffic
            w.last_reply_s = now
            w.awaiting_s = None
            w.last_reply[msg.arbitration_id] = data
            if (self._state is State.CONFIGURING or self._starting) and not w.configured \
                    and (msg.arbitration_id, data) == w.expected_reply():
                w.step += 1
                if w.configured:
                    self._log.info("%s configured", w.name)
            if isinstance(message, StatusFault):
                w.fault_bits, w.fault_s = int(message.value), now
                if message.value and self._state is not State.FAULTED:
                    fault = f"{w.name} fault status 0x{int(message.value):02X}: {fault_bit_names(int(message.value))}"
            elif isinstance(message, StatusPower):
                if message.value and w.configured and self._state is not State.FAULTED:
                    fault = f"{w.name} power flag set: the driver restarted and lost its configuration"
            elif isinstance(message, StatusSpeed):
                w.speed_rpm, w.speed_fresh = float(message.value), True
                if all(x.speed_fresh for x in self._wheels):
                    reading = self._reading(now_ns)
            elif isinstance(message, StatusPosition):
                w.position_revs, w.position_fresh = float(message.value), True
                if all(x.position_fresh for x in self._wheels):
                    self._integrate_odometry(now)
        if fault is not None:
            self._set_fault(fault)
        if reading is not None:
            self.announce(reading)

    def _on_error_frame(self, error_id: int) -> None:
        words = error_frame_words(error_id)
        if error_id & ~CAN_ERR_RESTARTED == 0:
            self._log.warning("CAN error frame %s", words)
            with self._lock:
                self._bus_off = False
            return
        with self._lock:
            if error_id & CAN_ERR_BUSOFF:
                self._bus_off = True
        self._set_fault(f"CAN error frame {words}")

    def _reading(self, now_ns: int) -> BaseReading:
        """The twist of the four fresh wheel speeds (under the lock)."""
        speeds = [motor_rpm_to_wheel(w.wheel, w.speed_rpm or 0.0) for w in self._wheels]
        for w in self._wheels:
            w.speed_fresh = False
        vx, vy, wz = twist_from_wheel_speeds(speeds, radius=WHEEL_RADIUS_M, lever=WHEEL_LEVER_M)
        return BaseReading(stamp_ns=now_ns, vx=float(vx), vy=float(vy), wz=float(wz))

    def _integrate_odometry(self, now: float) -> None:
        """Add the body displacement of the four new wheel positions (under the lock)."""
        angles = [motor_revs_to_wheel(w.wheel, w.position_revs or 0.0) for w in self._wheels]
        for w in self._wheels:
            w.position_fresh = False
        if self._odometry_positions is not None:
            increments = np.subtract(angles, self._odometry_positions)
            displacement = twist_from_wheel_speeds(increments, radius=WHEEL_RADIUS_M, lever=WHEEL_LEVER_M)
            self._pose = integrate_twist(self._pose, displacement, 1.0)
        self._odometry_positions = angles
        if now - self._last_odometry_log_s >= ODOMETRY_LOG_S:
            self._last_odometry_log_s = now
            self._log.info("wheel odometry: x %.3f m, y %.3f m, yaw %.3f rad", *self._pose)

    # -- faults ----------------------------------------------------------------------------------------------

    def _problems(self, now: float) -> list[str]:
        """What keeps the drivers from being commanded now (under the lock); the power flag aside, which
        the configuration clears."""
        problems = [] if self._bus is not None else ["the CAN bus is not open"]
        if self._bus_off:
            problems.append("the CAN bus is off")
        for w in self._wheels:
            if now - w.last_reply_s > self._config.wheel_timeout_s:
                problems.append(self._silent(w, now))
            elif w.fault_bits:
                problems.append(f"{w.name} fault status 0x{w.fault_bits:02X}: {fault_bit_names(w.fault_bits)}")
        return problems

    def _set_fault(self, why: str) -> None:
        """Stop: a zero set-point to every driver still answering, then none; ``executing`` False."""
        now = time.monotonic()
        with self._lock:
            if self._state is State.FAULTED:
                return
            was = self._state
            self._state = State.FAULTED
            self._fault = why
            self._fault_since_s = now
            self._may_resume = self._config.resume_after_fault
            answering = [w for w in self._wheels if now - w.last_reply_s <= self._config.wheel_timeout_s]
            bus = self._bus
        self._log.error("Ridgeback stopped (%s): %s%s", was.value, why,
                        "" if self._may_resume else "; stays stopped until restarted (resume_after_fault: false)")
        if bus is not None and answering:
            self._send_frames([SpeedSet(w.device, 0.0).to_frame() for w in answering])

    def _lost(self, bus: can.BusABC, why: str) -> None:
        with self._lock:
            if self._bus is bus:
                self._bus = None
            self._next_open_s = time.monotonic() + self._config.reconnect_period_s
        try:
            bus.shutdown()
        except Exception as error:  # already broken
            self._log.debug("CAN bus shutdown: %s", error)
        self._set_fault(f"CAN bus {self._config.can_interface} {self._config.can_channel} lost ({why})")

    def _send_frames(self, frames: list[tuple[int, bytes]]) -> bool:
        """Put ``frames`` on the bus in order; False (and the bus lost) if python-can fails."""
        with self._lock:
            bus = self._bus
        if bus is None or not frames:
            return False
        try:
            with self._send_lock:
                for arbitration_id, data in frames:
                    bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=True))
        except (can.CanError, OSError, ValueError) as error:
            if not self._stop.is_set():
                self._lost(bus, f"send failed: {error}")
            return False
        return True
