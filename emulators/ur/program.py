"""The program the emulated controller runs: URScript text, compiled and interpreted tick by tick.

:func:`compile_script` is the controller's compile step (a :class:`~emulators.ur.urscript.errors.CompileError`
refuses the script); :class:`URScriptProgram` runs it with the controller's builtins and joint motion. Any
script of the subset runs (:mod:`emulators.ur.urscript`); nothing recognises the driver's program, so a change
to its text changes what the emulated arm does.

The builtins, as the URScript manual names them (a controller has many more; a script calling one of those is
refused at compile time):

- ``read_input_integer_register(n)``, ``read_input_float_register(n)`` (n 0-47),
  ``read_input_boolean_register(n)`` (64-127), ``write_output_integer_register(n, v)``,
  ``write_output_float_register(n, v)``, ``write_output_boolean_register(n, v)``: the RTDE registers;
- ``get_steptime()``: the controller's control period [s] (0.008 CB3, 0.002 e-Series);
- ``sync()``: uses up the rest of this control tick; ``sleep(t)``: t [s], at least one tick;
- ``speedj(qd, a, t)``: joint speeds qd [rad/s] (six), approached with the leading axis accelerating at
  ``a`` [rad/s^2] (the other joints in proportion), for ``t`` [s] (at least one tick; without ``t`` until the
  speeds are reached); ``stopj(a)``: decelerate every joint to rest at ``a`` [rad/s^2] (leading axis), returning
  at rest (at least one tick);
- ``rtde_set_watchdog(name, min_frequency, action="pause")``: the controller acts (``ignore``, ``pause`` or
  ``stop`` the program, any case) when no input package updates the RTDE input ``name`` for ``1 /
  min_frequency`` [s]; removed when the program stops. As RTDE_Python_Client_Library@647788c
  examples/rtde_control_loop.urp:27 calls it (``rtde_set_watchdog("input_int_register_0", 1, "PAUSE")``) and
  examples/example_control_loop.py:71-72 feeds it (an unchanged value in every package is an update);
- ``textmsg(a, b="")`` (logged), ``abs``, ``min``, ``max``, ``sqrt``, ``floor``, ``norm`` (of a number or a list).

The emulator's assumptions where the manual says nothing (unverified without a controller): threads run in the
order they were started, the main body first, each until it uses time; a ``speedj`` whose time ran out with no
motion command after it decelerates at its own ``a``; the watchdog's time counts from the call.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Generator
from typing import Any, Protocol

import numpy as np

from emulators.ur.joint_source import N_JOINTS
from emulators.ur.urscript.errors import CompileError, ScriptValueError, URScriptError
from emulators.ur.urscript.interpreter import Builtin, CompiledProgram, Interpreter, Value, compile_program
from emulators.ur.urscript.parser import parse

log = logging.getLogger(__name__)

MAX_SCRIPT_BYTES = 64 * 1024
REGISTERS = range(0, 48)
BIT_REGISTERS = range(64, 128)
WATCHDOG_ACTIONS = ("ignore", "pause", "stop")

BUILTIN_NAMES = (
    "read_input_integer_register", "read_input_float_register", "read_input_boolean_register",
    "write_output_integer_register", "write_output_float_register", "write_output_boolean_register",
    "get_steptime", "sync", "sleep", "speedj", "stopj", "rtde_set_watchdog", "textmsg",
    "abs", "min", "max", "sqrt", "floor", "norm",
)


class ProgramIO(Protocol):
    """What a program reaches of its controller."""

    def read_input(self, name: str) -> Value: ...

    def write_output(self, name: str, value: Value) -> None: ...

    def set_watchdog(self, name: str, min_frequency_hz: float, action: str) -> None: ...


def compile_script(text: str) -> CompiledProgram:
    """The controller's compile step: :class:`CompileError` if the script is not of the emulator's subset."""
    if len(text.encode("utf-8")) > MAX_SCRIPT_BYTES:
        raise CompileError(f"script of {len(text.encode('utf-8'))} bytes: at most {MAX_SCRIPT_BYTES}")
    return compile_program(parse(text), BUILTIN_NAMES)


class JointMotion:
    """The joint speeds a program commands [rad/s], stepped each tick toward its last motion command."""

    def __init__(self) -> None:
        self.qd = np.zeros(N_JOINTS)
        self._target = np.zeros(N_JOINTS)
        self._accel = 0.0
        self._ticks_left: int | None = 0  # None: until the target is reached; 0: the command ran out
        self._stopping = False
        self.stops = 0
        """How many times a ``stopj`` began while the arm moved under another command (e.g. a watchdog's stop)."""

    @property
    def stopping(self) -> bool:
        """The last motion command was ``stopj``."""
        return self._stopping

    @property
    def at_target(self) -> bool:
        return bool(np.array_equal(self.qd, self._target))

    def speedj(self, qd: np.ndarray, accel: float, ticks: int | None) -> None:
        self._target, self._accel, self._ticks_left, self._stopping = qd, accel, ticks, False

    def stopj(self, decel: float) -> None:
        if not self._stopping and np.any(self.qd != 0.0):
            self.stops += 1
        self._target, self._accel, self._ticks_left, self._stopping = np.zeros(N_JOINTS), decel, None, True

    def halt(self) -> None:
        """Stopped from outside (a protective stop, a pause): at rest, no command."""
        self.qd = np.zeros(N_JOINTS)
        self._target = np.zeros(N_JOINTS)
        self._ticks_left = 0

    def step(self, dt_s: float) -> None:
        if self._ticks_left == 0:  # ran out without a new command: decelerate with the last acceleration
            self._target = np.zeros(N_JOINTS)
        delta = self._target - self.qd
        largest = float(np.max(np.abs(delta)))
        limit = self._accel * dt_s
        self.qd = self._target.copy() if largest <= limit else self.qd + delta * (limit / largest)
        if self._ticks_left:
            self._ticks_left -= 1


class URScriptProgram:
    """A running program: the interpreter, its joint motion and the builtins binding it to the controller."""

    def __init__(self, compiled: CompiledProgram, io: ProgramIO, *, step_s: float) -> None:
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f"step_s {step_s} must be a positive number")
        self.step_s = step_s
        self.motion = JointMotion()
        self._io = io
        self.interpreter = Interpreter(compiled, self._builtins())
        self.name = compiled.program.name
        self.messages: list[str] = []
        """What the program said with ``textmsg``, oldest first (the last 100)."""

    @property
    def finished(self) -> bool:
        return self.interpreter.finished

    @property
    def qd(self) -> np.ndarray:
        """The joint speeds the program commands now [rad/s]."""
        return self.motion.qd.copy()

    @property
    def stopping(self) -> bool:
        return self.motion.stopping

    @property
    def stops(self) -> int:
        return self.motion.stops

    def halt(self) -> None:
        self.motion.halt()

    def tick(self, dt_s: float) -> np.ndarray:
        """One control tick: the threads, then the motion; the joint speeds [rad/s]. :class:`ScriptRuntimeError`
        if the program fails (it is then finished and at rest)."""
        try:
            self.interpreter.tick()
        except URScriptError:
            self.motion.halt()
            raise
        if self.finished:
            self.motion.halt()
        else:
            self.motion.step(dt_s)
        return self.qd

    # -- the builtins ---------------------------------------------------------------------------------------------

    def _builtins(self) -> dict[str, Builtin]:
        io = self._io

        def register(kind: str, n: Value, valid: range) -> str:
            if isinstance(n, bool) or not isinstance(n, int) or n not in valid:
                raise ScriptValueError(f"register {n!r}: not one of {valid.start}-{valid.stop - 1}")
            return f"{kind}_{n}"

        def reader(kind: str, valid: range, convert: Callable[[Any], Value]) -> Builtin:
            return Builtin(lambda a, _k: convert(io.read_input(register(kind, _arg(a, 0), valid))))

        def writer(kind: str, valid: range, convert: Callable[[Any], Value]) -> Builtin:
            def write(a: list[Value], _k: dict[str, Value]) -> None:
                io.write_output(register(kind, _arg(a, 0), valid), convert(_arg(a, 1)))
            return Builtin(write)

        builtins = {
            "read_input_integer_register": reader("input_int_register", REGISTERS, int),
            "read_input_float_register": reader("input_double_register", REGISTERS, float),
            "read_input_boolean_register": reader("input_bit_register", BIT_REGISTERS, bool),
            "write_output_integer_register": writer("output_int_register", REGISTERS, _int32),
            "write_output_float_register": writer("output_double_register", REGISTERS, _finite),
            "write_output_boolean_register": writer("output_bit_register", BIT_REGISTERS, _boolean),
            "get_steptime": Builtin(lambda _a, _k: self.step_s),
            "sync": Builtin(lambda _a, _k: self._wait(1), blocking=True),
            "sleep": Builtin(lambda a, _k: self._wait(max(1, math.ceil(_finite(_arg(a, 0)) / self.step_s - 1e-9))),
                             blocking=True),
            "speedj": Builtin(self._speedj, blocking=True),
            "stopj": Builtin(self._stopj, blocking=True),
            "rtde_set_watchdog": Builtin(self._set_watchdog),
            "textmsg": Builtin(self._textmsg),
            "abs": Builtin(lambda a, _k: abs(_finite(_arg(a, 0)))),
            "min": Builtin(lambda a, _k: min(_finite(_arg(a, 0)), _finite(_arg(a, 1)))),
            "max": Builtin(lambda a, _k: max(_finite(_arg(a, 0)), _finite(_arg(a, 1)))),
            "sqrt": Builtin(lambda a, _k: math.sqrt(_non_negative(_arg(a, 0)))),
            "floor": Builtin(lambda a, _k: math.floor(_finite(_arg(a, 0)))),
            "norm": Builtin(lambda a, _k: _norm(_arg(a, 0))),
        }
        assert set(builtins) == set(BUILTIN_NAMES)
        return builtins

    def _wait(self, ticks: int) -> Generator[int, None, None]:
        yield ticks

    def _speedj(self, args: list[Value], kwargs: dict[str, Value]) -> Generator[int, None, None]:
        qd = _joint_vector(_param(args, kwargs, 0, "qd"), "speedj qd")
        accel = _positive(_param(args, kwargs, 1, "a"), "speedj a")
        t = _param(args, kwargs, 2, "t", None)
        ticks = None if t is None else max(1, round(_non_negative(t) / self.step_s))
        self.motion.speedj(qd, accel, ticks)
        if ticks is not None:
            yield ticks
            return
        yield 1
        while not self.motion.at_target:
            yield 1

    def _stopj(self, args: list[Value], kwargs: dict[str, Value]) -> Generator[int, None, None]:
        self.motion.stopj(_positive(_param(args, kwargs, 0, "a"), "stopj a"))
        yield 1
        while np.any(self.motion.qd != 0.0):
            yield 1

    def _set_watchdog(self, args: list[Value], kwargs: dict[str, Value]) -> None:
        name = _param(args, kwargs, 0, "variable_name")
        frequency = _positive(_param(args, kwargs, 1, "min_frequency"), "rtde_set_watchdog min_frequency")
        action = _param(args, kwargs, 2, "action", "pause")
        if not isinstance(name, str) or not isinstance(action, str) or action.lower() not in WATCHDOG_ACTIONS:
            raise ScriptValueError(f"rtde_set_watchdog({name!r}, {frequency}, {action!r}): a variable name and "
                                     f"one of {', '.join(WATCHDOG_ACTIONS)}")
        self._io.set_watchdog(name, float(frequency), action.lower())

    def _textmsg(self, args: list[Value], _kwargs: dict[str, Value]) -> None:
        text = "".join(str(a) for a in args)
        log.info("%s: textmsg: %s", self.name, text)
        self.messages = [*self.messages[-99:], text]


def _arg(args: list[Value], i: int) -> Value:
    if i >= len(args):
        raise ScriptValueError(f"missing argument {i + 1}")
    return args[i]


def _param(args: list[Value], kwargs: dict[str, Value], i: int, name: str, default: Any = ...) -> Value:
    if i < len(args):
        return args[i]
    if name in kwargs:
        return kwargs[name]
    if default is ...:
        raise ScriptValueError(f"missing argument {name!r}")
    return default


def _finite(value: Value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScriptValueError(f"expected a finite number, got {value!r}")
    return float(value)


def _non_negative(value: Value) -> float:
    number = _finite(value)
    if number < 0.0:
        raise ScriptValueError(f"expected a number >= 0, got {value!r}")
    return number


def _positive(value: Value, what: str) -> float:
    number = _finite(value)
    if number <= 0.0:
        raise ScriptValueError(f"{what} must be > 0, got {value!r}")
    return number


def _int32(value: Value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not -2**31 <= value < 2**31:
        raise ScriptValueError(f"expected an integer (int32), got {value!r}")
    return value


def _boolean(value: Value) -> bool:
    if not isinstance(value, bool):
        raise ScriptValueError(f"expected True or False, got {value!r}")
    return value


def _joint_vector(value: Value, what: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != N_JOINTS:
        raise ScriptValueError(f"{what} must be a list of {N_JOINTS} numbers, got {value!r}")
    return np.array([_finite(v) for v in value])


def _norm(value: Value) -> float:
    if isinstance(value, list):
        return math.sqrt(sum(_finite(v) ** 2 for v in value))
    return abs(_finite(value))
