"""The one URScript program the emulator runs: the HTMPC driver's ``htmpc_speedj`` (register-driven speedj).

A real controller compiles and runs any URScript; the emulator recognises the project's program by its
marker line (:data:`PROGRAM_MARKER`), takes its parameters from its assignments (``SPEED_REG = 24``, ...) and
runs its register semantics in the control tick (:class:`SpeedjProgram`); anything else is refused
(:func:`parse_program` raises :class:`ScriptRefused`), as a real controller fails a program it cannot run.

The semantics, as ``drivers/ur10/urscript/htmpc_speedj.script`` states them: when the input int register
``COUNTER_REG`` changes, the program takes the joint speeds from input double registers ``SPEED_REG`` ..
``SPEED_REG + 5`` and the acceleration from ``SPEED_REG + 6``, echoes the counter on output int register
``COUNTER_REG`` and ``speedj``s toward the speeds (the leading axis accelerating at most at that
acceleration); when the counter has not changed for ``WATCHDOG_S`` it ``stopj``s with ``STOP_ACCEL``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from emulators.ur.errors import EmulatorError
from emulators.ur.joint_source import N_JOINTS
from protocols.rtde.protocol import Value

PROGRAM_MARKER = "# HTMPC_PROGRAM htmpc_speedj v1"
"""The line that identifies the program (the driver's program file carries it)."""

FIRST_REGISTER, LAST_REGISTER = 0, 47
MAX_PROGRAM_BYTES = 64 * 1024

_ASSIGNMENT = r"^\s*{name}\s*=\s*([-+0-9.eE]+)\s*$"


class ScriptRefused(EmulatorError):
    """A URScript text the emulator cannot run; the message says why (sent to RTDE clients as an error)."""


@dataclass(frozen=True)
class SpeedjParameters:
    """The program's filled fields: registers, watchdog time [s], stop deceleration [rad/s^2], step [s]."""

    speed_register: int
    counter_register: int
    watchdog_s: float
    stop_accel_rad_s2: float
    step_s: float

    def __post_init__(self) -> None:
        if not FIRST_REGISTER <= self.speed_register <= LAST_REGISTER - 6:
            raise ScriptRefused(f"SPEED_REG {self.speed_register}: registers {self.speed_register}.."
                                f"{self.speed_register + 6} do not exist")
        if not FIRST_REGISTER <= self.counter_register <= LAST_REGISTER:
            raise ScriptRefused(f"COUNTER_REG {self.counter_register} does not exist")
        for name in ("watchdog_s", "stop_accel_rad_s2", "step_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0.0:
                raise ScriptRefused(f"{name} {value} must be a positive number")


def parse_program(text: str) -> SpeedjParameters:
    """The parameters of the project's program in ``text``; :class:`ScriptRefused` for anything else."""
    lines = [line.rstrip() for line in text.strip().splitlines()]
    if not lines or not re.match(r"^def\s+\w+\(\):$", lines[0]) or lines[-1] != "end":
        raise ScriptRefused("not a URScript program (def name(): ... end)")
    if PROGRAM_MARKER not in (line.strip() for line in lines):
        raise ScriptRefused(f"program {lines[0][4:].split('(')[0]!r} is not the htmpc_speedj program; "
                            "the emulator runs no other URScript")
    body = "\n".join(lines)

    def field(name: str) -> str:
        found = re.findall(_ASSIGNMENT.format(name=name), body, flags=re.MULTILINE)
        if len(found) != 1:
            raise ScriptRefused(f"htmpc_speedj: {name} must be assigned a number exactly once "
                                f"(unfilled field?), found {len(found)}")
        return str(found[0])

    try:
        return SpeedjParameters(int(field("SPEED_REG")), int(field("COUNTER_REG")), float(field("WATCHDOG_S")),
                                float(field("STOP_ACCEL")), float(field("STEP_S")))
    except ValueError as error:
        raise ScriptRefused(f"htmpc_speedj: {error}") from None


class SpeedjProgram:
    """The running program's state; :meth:`step` is one control tick of it."""

    def __init__(self, params: SpeedjParameters, inputs: Mapping[str, Value]) -> None:
        self.params = params
        p = params
        self.speed_fields = tuple(f"input_double_register_{p.speed_register + i}" for i in range(N_JOINTS))
        self.accel_field = f"input_double_register_{p.speed_register + 6}"
        self.counter_field = f"input_int_register_{p.counter_register}"
        self.echo_field = f"output_int_register_{p.counter_register}"
        self.last_counter = inputs[self.counter_field]
        self.stale_s = p.watchdog_s  # stopped until the first new counter
        self.target = np.zeros(N_JOINTS)
        self.accel = p.stop_accel_rad_s2
        self.qd = np.zeros(N_JOINTS)
        self.echo = int(_number(self.last_counter))
        self.watchdog_stops = 0

    @property
    def stopping(self) -> bool:
        """True while the counter watchdog holds the arm stopped (``stopj``)."""
        return self.stale_s >= self.params.watchdog_s

    def halt(self) -> None:
        """The arm was stopped from outside (protective stop, pause): the program's speed is zero."""
        self.qd[:] = 0.0

    def step(self, dt_s: float, inputs: Mapping[str, Value]) -> np.ndarray:
        """One tick: read the registers (the program's thread), then speedj or stopj; the joint speeds [rad/s]."""
        counter = inputs[self.counter_field]
        if counter != self.last_counter:
            self.last_counter = counter
            speeds = np.array([_number(inputs[f]) for f in self.speed_fields])
            accel = _number(inputs[self.accel_field])
            if np.all(np.isfinite(speeds)) and math.isfinite(accel) and accel > 0.0:
                self.target, self.accel = speeds, accel
            self.stale_s = 0.0
            self.echo = int(_number(counter))
        else:
            was_stopping = self.stopping
            self.stale_s += dt_s
            if self.stopping and not was_stopping:
                self.watchdog_stops += 1
        if self.stopping:
            self.qd = _ramp(self.qd, np.zeros(N_JOINTS), self.params.stop_accel_rad_s2 * dt_s)
        else:
            self.qd = _ramp(self.qd, self.target, self.accel * dt_s)
        return self.qd.copy()


def _ramp(current: np.ndarray, target: np.ndarray, max_step: float) -> np.ndarray:
    """Step toward ``target``; the leading axis changes by at most ``max_step`` (the others in proportion)."""
    delta = target - current
    largest = float(np.max(np.abs(delta)))
    if largest <= max_step:
        return target.copy()
    return current + delta * (max_step / largest)


def _number(value: Value) -> float:
    if isinstance(value, tuple):
        raise EmulatorError(f"expected a register value, got {value!r}")
    return float(value)
