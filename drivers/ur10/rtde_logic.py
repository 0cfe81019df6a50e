"""The decisions of the UR10's ``rtde`` backend, on a set-up RTDE session: bytes and time in, actions out.

No socket, no thread, no clock of its own (tested on a fake clock): the backend's I/O thread
(:mod:`drivers.ur10.rtde_backend`) hands it what arrived with the time, and does what :class:`RTDEActions` says.

* :meth:`RTDELogic.received`: the controller's bytes; each data package becomes an :class:`ArmReading` (stamped
  with the controller's timestamp mapped to the stack clock, :class:`ClockMapping`) and is checked: the robot
  ready (running, safety normal, the program playing) and, while commanding, the program's echo of the command
  counter moving within ``echo_timeout_s``. A text message of level error or exception is a fault, in the robot's
  words. A package not understood is skipped (:class:`~drivers.ur10.rtde_session.PackageSkips`); a stream that
  has lost its framing drops the connection.
* Commanding (:class:`~drivers.device_link.FaultLatch`): once the robot is ready and the program plays (sent
  first with ``program: send``, again if it does not play :data:`SCRIPT_RETRY_S` after), :meth:`RTDELogic.command`
  packs each velocity with the counter incremented; a fault stops it, and it resumes only with
  ``resume_after_fault``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from drivers.device_link import FaultLatch
from drivers.ur10.backend import ArmReading
from drivers.ur10.limits import UR10_LIMITS
from drivers.ur10.rtde_session import PackageSkips, log_level
from drivers.ur10.rtde_settings import RTDESettings
from drivers.ur10.states import (
    ROBOT_MODE_NAMES,
    ROBOT_MODE_RUNNING,
    RUNTIME_NAMES,
    RUNTIME_PLAYING,
    SAFETY_MODES_OK,
    safety_mode_name,
)
from drivers.ur10.urscript import speedj_program
from htmpc_stack.runtime.clock_mapping import ClockMapping
from protocols import rtde
from protocols.rtde.protocol import Packet, Value

OUTPUT_FIELDS = ("timestamp", "actual_q", "actual_qd", "robot_mode", "safety_mode", "runtime_state")
"""What the backend reads every controller period (the counter echo is added to these)."""

SPEEDJ_ACCEL_RAD_S2 = max(UR10_LIMITS.max_acceleration)
"""speedj's acceleration (leading axis): the commands are already limited per joint by the driver."""
STOP_ACCEL_RAD_S2 = 4.0
"""stopj's deceleration when the counter stalls (leading axis) [rad/s^2]: the ROS driver's, STOPJ_ACCELERATION in
Universal_Robots_Client_Library@c5d1e26c resources/external_control.urscript:13, used by every stop of its
program (:193, 253, 269). Harder than the UR10's smallest joint acceleration bound (2.16): a watchdog stop is
not a planned motion."""

CLOCK_WINDOW_S = 2.0
"""Packages over which the clock offset is the least delay [s]."""
CLOCK_REPORT_S = 10.0
"""How often the clock mapping's offset and jitter are logged [s]."""
SCRIPT_RETRY_S = 2.0
"""With ``program: send``: the program is sent again if it does not play this long after it was sent [s]."""
COUNTER_MASK = 0x7FFFFFFF
"""The command counter wraps within a positive int32 (the input int register)."""


@dataclass(frozen=True)
class RecipeFields:
    """The recipes' field names for first register ``register``: six speeds, the acceleration, the counter (input
    registers) and the program's echo of it (output int register)."""

    speeds: tuple[str, ...]
    accel: str
    counter: str
    echo: str

    @classmethod
    def at(cls, register: int) -> RecipeFields:
        return cls(tuple(f"input_double_register_{register + i}" for i in range(6)),
                   f"input_double_register_{register + 6}", f"input_int_register_{register}",
                   f"output_int_register_{register}")

    @property
    def outputs(self) -> tuple[str, ...]:
        return (*OUTPUT_FIELDS, self.echo)

    @property
    def inputs(self) -> tuple[str, ...]:
        return (*self.speeds, self.accel, self.counter)


@dataclass
class RTDEActions:
    """What the I/O thread does, in this order: ``write`` the input packages on the RTDE socket, send ``program``
    on the secondary interface, announce the ``readings``; ``drop``: the connection is lost (why)."""

    write: list[bytes] = field(default_factory=list)
    program: str | None = None
    readings: list[ArmReading] = field(default_factory=list)
    drop: str | None = None


@dataclass(frozen=True)
class _Session:
    version: int
    outputs: rtde.Recipe
    inputs: rtde.Recipe
    reader: rtde.PacketReader


class RTDELogic:
    """See the module docstring; times ``now_s`` [s, monotonic], ``arrival_ns`` [ns, stack clock]."""

    def __init__(self, settings: RTDESettings, log: logging.Logger, now_s: float) -> None:
        self._s = settings
        self._log = log
        self._where = f"UR controller at {settings.host}:{settings.rtde_port}"
        self.fields = RecipeFields.at(settings.register)
        self.clock = ClockMapping(max(1, round(CLOCK_WINDOW_S * settings.rtde_rate_hz)))
        self.skips = PackageSkips(log)
        self.latch = FaultLatch(settings.resume_after_fault)
        self.counter = 0
        self.echo: int | None = None
        """The counter the program last acted on (its watchdog echo); None before the first package."""
        self._last_echo: int | None = None
        self._echo_ok_s = 0.0  # when the program's echo last moved or matched the counter [s]
        self._fault_words: list[str] = []  # error texts the robot sent since the fault
        self._fault_state: str | None = None  # why the robot is not ready now, while faulted
        self._script_sent_s: float | None = None
        self._last_clock_report_s = now_s
        self._session: _Session | None = None

    # -- the session -----------------------------------------------------------------------------------------

    def connected(self, version: int, outputs: rtde.Recipe, inputs: rtde.Recipe, reader: rtde.PacketReader) -> bytes:
        """A new session (its reader holds what followed the set-up): returns the input package to write first,
        zero speeds and the current counter, so the registers never hold a stale command for a new program."""
        self._session = _Session(version, outputs, inputs, reader)
        self.clock.reset()  # the controller may have rebooted: its clock starts again
        return self._package(dict.fromkeys(self.fields.speeds, 0.0))

    def disconnected(self) -> None:
        self._session = None

    @property
    def protocol_version(self) -> int | None:
        return self._session.version if self._session is not None else None

    def command(self, velocity: NDArray[np.float64]) -> bytes | None:
        """The input package for joint speeds ``velocity`` [rad/s] with the next counter; None while not commanding."""
        if self._session is None or not self.latch.commanding:
            return None
        self.counter = (self.counter + 1) & COUNTER_MASK
        return self._package({name: float(v) for name, v in zip(self.fields.speeds, velocity, strict=True)})

    def _package(self, speeds: dict[str, Value]) -> bytes:
        assert self._session is not None
        values: dict[str, Value] = {**speeds, self.fields.accel: SPEEDJ_ACCEL_RAD_S2, self.fields.counter: self.counter}
        return rtde.encode(self._session.inputs.pack(values), self._session.version)

    # -- what arrived ----------------------------------------------------------------------------------------

    def received(self, chunk: bytes, now_s: float, arrival_ns: int) -> RTDEActions:
        """Bytes from the RTDE socket; a size field out of range (the framing lost) drops the connection."""
        if self._session is None:
            return RTDEActions()
        try:
            frames = self._session.reader.feed(chunk)
        except rtde.RTDEProtocolError as error:
            return RTDEActions(drop=f"protocol error: {error}")
        return self.frames(frames, now_s, arrival_ns)

    def frames(self, frames: list[tuple[int, bytes]], now_s: float, arrival_ns: int) -> RTDEActions:
        """Whole packages (type, payload): each handled, or skipped if it cannot be read."""
        actions = RTDEActions()
        for kind, payload in frames:
            session = self._session
            if session is None:
                break
            try:
                self._handle(rtde.decode_payload(kind, payload, rtde.Sender.CONTROLLER, session.version), session,
                             now_s, arrival_ns, actions)
            except rtde.RTDEProtocolError as error:
                self.skips.skip(self._where, kind, error, now_s)
        return actions

    def _handle(self, packet: Packet, session: _Session, now_s: float, arrival_ns: int, actions: RTDEActions) -> None:
        if isinstance(packet, rtde.DataPackage):
            self._on_data(session.outputs.unpack(packet), now_s, arrival_ns, actions)
        elif isinstance(packet, rtde.TextMessage):
            self._on_text(packet)

    def _on_text(self, message: rtde.TextMessage) -> None:
        self._log.log(log_level(message.level), "UR controller says (%s): %s", message.source or "RTDE",
                      message.message)
        if message.level > rtde.MessageLevel.ERROR:
            return
        self._fault_words = [*self._fault_words[-3:], message.message]
        self.trip(message.message)

    def _on_data(self, values: dict[str, Value], now_s: float, arrival_ns: int, actions: RTDEActions) -> None:
        stamp_ns = self.clock.stamp(round(scalar(values["timestamp"]) * 1e9), arrival_ns)
        robot_mode, safety_mode = int(scalar(values["robot_mode"])), int(scalar(values["safety_mode"]))
        problem = not_ready(robot_mode, safety_mode, int(scalar(values["runtime_state"])))
        echo_problem = self._echo_problem(int(scalar(values[self.fields.echo])), now_s)  # the echo always followed
        problem = problem if problem is not None else echo_problem
        ready = not_ready(robot_mode, safety_mode, RUNTIME_PLAYING) is None  # the program aside
        self._fault_state = problem
        latch = self.latch
        if latch.commanding and problem is not None:
            self.trip(problem)
        elif not latch.commanding and latch.may_start and ready:
            sent_s = self._script_sent_s
            if self._s.program == "send" and (
                    sent_s is None or (problem is not None and now_s - sent_s > SCRIPT_RETRY_S)):
                self._send_program(now_s, actions)
            elif problem is None:
                self._start_commanding(now_s)
        self._report_clock(now_s)
        actions.readings.append(ArmReading(stamp_ns=stamp_ns, q=_vector(values["actual_q"]),
                                           qd=_vector(values["actual_qd"])))

    def _echo_problem(self, echo: int, now_s: float) -> str | None:
        """The program's echo of the counter: it must move (following a period late) or match it."""
        self.echo = echo
        if echo == self.counter or echo != self._last_echo:
            self._echo_ok_s = now_s
        self._last_echo = echo
        if self.latch.commanding and now_s - self._echo_ok_s > self._s.echo_timeout_s:
            return (f"the program does not echo the command counter on {self.fields.echo} "
                    f"(echo {echo}, sent {self.counter}): htmpc_speedj is not running")
        return None

    # -- commanding and faults -------------------------------------------------------------------------------

    def _start_commanding(self, now_s: float) -> None:
        was = self.latch.resume()
        self._echo_ok_s = now_s
        self._fault_words = []
        self._fault_state = None
        self._log.warning("commanding the UR10%s", f" again after: {was}" if was else "")

    def _send_program(self, now_s: float, actions: RTDEActions) -> None:
        s = self._s
        self._script_sent_s = now_s
        if self._session is not None:
            actions.write.append(self._package(dict.fromkeys(self.fields.speeds, 0.0)))
        actions.program = speedj_program(speed_register=s.register, counter_register=s.register,
                                         watchdog_s=s.program_watchdog_s, stop_accel_rad_s2=STOP_ACCEL_RAD_S2,
                                         backstop_s=s.controller_watchdog_s)

    def trip(self, why: str) -> None:
        """A fault: commanding stops (the first cause kept, see :class:`FaultLatch`)."""
        if self.latch.trip(why):
            self._script_sent_s = None
            self._log.error("UR10 stopped commanding: %s", why)

    def fault(self) -> str | None:
        """The current fault, in the robot's words where it gave any; None while commanding or about to."""
        cause = self.latch.cause
        if cause is None:
            return None
        parts = [cause]
        if self._fault_state is not None and self._fault_state not in cause:
            parts.append(f"robot state: {self._fault_state}")
        parts += [f"robot: {w}" for w in self._fault_words if w not in cause]
        return "; ".join(parts)

    def _report_clock(self, now_s: float) -> None:
        if now_s - self._last_clock_report_s < CLOCK_REPORT_S:
            return
        self._last_clock_report_s = now_s
        offset, jitter = self.clock.offset_ns, self.clock.jitter_ns
        if offset is not None and jitter is not None:
            self._log.info("controller clock: offset %.3f ms, jitter %.3f ms over %.0f s",
                           offset / 1e6, jitter / 1e6, CLOCK_WINDOW_S)


def not_ready(robot_mode: int, safety_mode: int, runtime: int) -> str | None:
    """Why the robot cannot execute commands now, in its own state names; None if it can."""
    if safety_mode not in SAFETY_MODES_OK:
        return f"safety mode {safety_mode_name(safety_mode)}"
    if robot_mode != ROBOT_MODE_RUNNING:
        return f"robot mode {ROBOT_MODE_NAMES.get(robot_mode, robot_mode)}"
    if runtime != RUNTIME_PLAYING:
        return f"program {RUNTIME_NAMES.get(runtime, runtime)}"
    return None


def scalar(value: Value) -> float:
    """A scalar field's value; a vector is a protocol error."""
    if isinstance(value, tuple):
        raise rtde.RTDEProtocolError(f"expected a scalar field, got {value!r}")
    return float(value)


def _vector(value: Value) -> tuple[float, ...]:
    if not isinstance(value, tuple):
        raise rtde.RTDEProtocolError(f"expected a vector field, got {value!r}")
    return tuple(float(v) for v in value)
