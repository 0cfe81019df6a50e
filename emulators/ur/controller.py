"""The emulated UR controller's state: modes, program, registers, I/O, joints and injectable faults.

One :class:`URController` is shared by the RTDE sessions, the Dashboard server and the control tick;
every method takes its lock, so it is safe from any thread. It has no sockets and no clock: time
advances only through :meth:`URController.tick` (controller time, ``timestamp`` on RTDE), so tests
drive it tick by tick.

What it models: robot mode (power off → idle → running), safety mode (normal, protective stop,
emergency stop), the program's runtime state (stopped, playing, paused), the speed slider, the digital
outputs, the 48 int and double registers each way and the 128 bit registers, ``IN_USE`` ownership of
input fields per client, and the joints through a :class:`JointSource`. The running program: any URScript
of the emulator's subset (sent on the secondary interface, :meth:`run_program`, or loaded on the pendant,
:meth:`load_program` then ``play``), interpreted in the tick (:class:`~emulators.ur.program.URScriptProgram`):
its register reads and writes, motion commands and RTDE input watchdogs (``rtde_set_watchdog``) act on this
controller. A program that fails (a runtime error, a runaway thread) is stopped and its error reported
through ``on_program_event``. Without a program, commanded joint speeds arrive through
:meth:`command_joint_speeds` and output registers through :meth:`set_output_register`. Every other
output field the RTDE guide lists is reported as zero of its type.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from emulators.ur.errors import EmulatorError
from emulators.ur.joint_source import N_JOINTS, JointSource
from emulators.ur.modes import JointMode, RobotMode, RobotStatusBits, RuntimeState, SafetyMode, SafetyStatusBits
from emulators.ur.program import URScriptProgram
from emulators.ur.urscript.errors import URScriptError
from emulators.ur.urscript.interpreter import CompiledProgram
from htmpc_stack.locked import Locked
from protocols.rtde.fields import INPUTS, OUTPUTS
from protocols.rtde.protocol import Value
from protocols.rtde.types import IN_USE, FieldType

DEFAULT_STEP_S = 1.0 / 125.0
"""The control period a program's ``get_steptime()`` reports unless the controller is given its own [s]."""

PROTECTIVE_STOP_UNLOCK_DELAY_S = 5.0
"""PolyScope refuses ``unlock protective stop`` until this long after the stop [s]."""

_SAFETY_BITS: dict[SafetyMode, SafetyStatusBits] = {
    SafetyMode.NORMAL: SafetyStatusBits.NORMAL_MODE,
    SafetyMode.REDUCED: SafetyStatusBits.REDUCED_MODE,
    SafetyMode.PROTECTIVE_STOP: SafetyStatusBits.PROTECTIVE_STOPPED | SafetyStatusBits.STOPPED_DUE_TO_SAFETY,
    SafetyMode.SAFEGUARD_STOP: SafetyStatusBits.SAFEGUARD_STOPPED | SafetyStatusBits.STOPPED_DUE_TO_SAFETY,
    SafetyMode.ROBOT_EMERGENCY_STOP: (SafetyStatusBits.ROBOT_EMERGENCY_STOPPED | SafetyStatusBits.EMERGENCY_STOPPED
                                      | SafetyStatusBits.STOPPED_DUE_TO_SAFETY),
    SafetyMode.SYSTEM_EMERGENCY_STOP: (SafetyStatusBits.SYSTEM_EMERGENCY_STOPPED | SafetyStatusBits.EMERGENCY_STOPPED
                                       | SafetyStatusBits.STOPPED_DUE_TO_SAFETY),
}

_DIGITAL_OUTPUT_BANKS = (  # (mask field, value field, bit offset in actual_digital_output_bits)
    ("standard_digital_output_mask", "standard_digital_output", 0),
    ("configurable_digital_output_mask", "configurable_digital_output", 8),
    ("tool_digital_output_mask", "tool_digital_output", 16),
)


@dataclass
class InputWatchdog:
    """``rtde_set_watchdog``: ``action`` when ``name`` has had no input package for ``1 / min_frequency_hz``."""

    name: str
    min_frequency_hz: float
    action: str
    since_s: float
    fired: bool = False


def zero_of(kind: FieldType) -> Value:
    """The value a field that is not modelled reports: zero of its type."""
    if kind.is_vector:
        return (0.0,) * kind.count if kind.code.endswith("d") else (0,) * kind.count
    if kind is FieldType.BOOL:
        return False
    return 0.0 if kind is FieldType.DOUBLE else 0


def _scalar(value: Value) -> int | float:
    if isinstance(value, tuple):
        raise EmulatorError(f"expected a scalar field value, got {value!r}")
    return value


class URController:
    """The emulated controller. ``program_name`` is what ``programState`` and ``get loaded program`` print."""

    def __init__(self, joints: JointSource, *, program_name: str = "htmpc_rtde.urp",
                 robot_mode: RobotMode = RobotMode.POWER_OFF,
                 unlock_delay_s: float = PROTECTIVE_STOP_UNLOCK_DELAY_S, remote_control: bool = True,
                 step_s: float = DEFAULT_STEP_S) -> None:
        self._lock = threading.RLock()
        self._joints = joints
        self.program_name = program_name
        self.unlock_delay_s = unlock_delay_s
        self._robot_mode = robot_mode
        self._safety_mode = SafetyMode.NORMAL
        self._runtime = RuntimeState.STOPPED
        self._time_s = 0.0
        self._protective_stop_at_s = -math.inf
        self._qd_command = np.zeros(N_JOINTS)
        self._speed_fraction = 1.0
        self._digital_outputs = 0
        self._inputs: dict[str, Value] = {name: zero_of(kind) for name, kind in INPUTS.items()}
        self._outputs: dict[str, Value] = {name: zero_of(kind) for name, kind in OUTPUTS.items()
                                           if name.startswith("output_")}
        self._owners: dict[str, int] = {}
        self._remote_control = remote_control
        self.step_s = step_s
        self._loaded: CompiledProgram | None = None
        self._program: URScriptProgram | None = None
        self._watchdogs: dict[str, InputWatchdog] = {}
        self._input_stamps: dict[str, float] = {}
        self.on_program_event: Callable[[str, bool], None] = lambda _text, _error: None
        """Called (under the controller's lock) with what happened to the program and whether it is an error."""
        self._sample = joints.sample()

    # -- time ------------------------------------------------------------------------------------------------

    time_s: Locked[float] = Locked("_time_s", "Controller time since start [s] (RTDE ``timestamp``).")

    def tick(self, dt_s: float) -> None:
        """Advance one control period of ``dt_s`` [s]: the program runs one tick and the joints move, if they
        may; the RTDE input watchdogs are checked."""
        with self._lock:
            if self._program is not None and self._motion_allowed():
                self._program_tick(self._program, dt_s)
            command = self._qd_command * self._speed_fraction if self._motion_allowed() else np.zeros(N_JOINTS)
            self._sample = self._joints.advance(dt_s, command)
            self._time_s += dt_s
            if self._program is not None and self._runtime is RuntimeState.PLAYING:
                self._check_watchdogs()

    def _program_tick(self, program: URScriptProgram, dt_s: float) -> None:
        try:
            self._qd_command = program.tick(dt_s)
        except URScriptError as error:
            self._end_program(f"Runtime error: {error}", error=True)
            return
        if program.finished:
            self._end_program(f"Program {program.name} ended", error=False)

    def _end_program(self, why: str, *, error: bool) -> None:
        """The program is over (ended, failed, stopped by a watchdog): runtime STOPPED, the arm at rest."""
        self._program = None
        self._watchdogs.clear()  # "all watchdogs are removed on program stop"
        self._runtime = RuntimeState.STOPPED
        self._qd_command[:] = 0.0
        self.on_program_event(why, error)

    def _check_watchdogs(self) -> None:
        for watchdog in list(self._watchdogs.values()):
            last_s = max(watchdog.since_s, self._input_stamps.get(watchdog.name, -math.inf))
            silent_s = self._time_s - last_s
            if silent_s < 1.0 / watchdog.min_frequency_hz or watchdog.fired:
                continue
            why = (f"RTDE input watchdog: {watchdog.name} not updated for {silent_s:.3f} s (at least "
                   f"{watchdog.min_frequency_hz:g} Hz expected)")
            if watchdog.action == "ignore":
                watchdog.fired = True  # said once
                self.on_program_event(f"{why}: ignored", False)
            elif watchdog.action == "pause":
                self._runtime = RuntimeState.PAUSED
                self._halt_program()
                self.on_program_event(f"{why}: program paused", True)
            else:
                self._end_program(f"{why}: program stopped", error=True)
                return

    # -- what a running program reaches (emulators.ur.program.ProgramIO) -----------------------------------------

    def read_input(self, name: str) -> Value:
        with self._lock:
            return self._inputs[name]

    def write_output(self, name: str, value: Value) -> None:
        with self._lock:
            self._outputs[name] = value

    def set_watchdog(self, name: str, min_frequency_hz: float, action: str) -> None:
        """``rtde_set_watchdog`` of the running program (its time counts from this call)."""
        if name not in INPUTS:
            raise EmulatorError(f"rtde_set_watchdog: {name!r} is not an RTDE input")
        with self._lock:
            self._watchdogs[name] = InputWatchdog(name, min_frequency_hz, action, self._time_s)

    @property
    def watchdogs(self) -> list[InputWatchdog]:
        with self._lock:
            return list(self._watchdogs.values())

    def _motion_allowed(self) -> bool:
        return (self._robot_mode is RobotMode.RUNNING and self._runtime is RuntimeState.PLAYING
                and self._safety_mode in (SafetyMode.NORMAL, SafetyMode.REDUCED))

    # -- the program ---------------------------------------------------------------------------------------

    def run_program(self, compiled: CompiledProgram) -> str | None:
        """Start a program sent over the secondary interface, replacing any running program.

        None if it runs; otherwise why the controller cannot run it now (robot not running, safety stop).
        """
        name = compiled.program.name
        with self._lock:
            if not self._safety_ok():
                return f"cannot start program {name}: safety mode {self._safety_mode.name}"
            if self._robot_mode is not RobotMode.RUNNING:
                return f"cannot start program {name}: robot mode {self._robot_mode.name}"
            self._start(compiled)
            return None

    def _start(self, compiled: CompiledProgram) -> None:
        self._watchdogs.clear()
        self._program = URScriptProgram(compiled, self, step_s=self.step_s)
        self._qd_command[:] = 0.0
        self._runtime = RuntimeState.PLAYING

    def load_program(self, compiled: CompiledProgram | None) -> None:
        """Load a program on the pendant (it runs on ``play``), as for ``program: running``; None: a program the
        emulator does not run (it plays, commanding nothing)."""
        with self._lock:
            self._loaded = compiled
            self._program = None
            self._watchdogs.clear()
            self._runtime = RuntimeState.STOPPED
            self._qd_command[:] = 0.0

    program: Locked[URScriptProgram | None] = Locked("_program",
                                                     "The running (or paused) program (None: none, or one the "
                                                     "emulator does not run).")

    # -- without the program, tests act through these ----------------------------------------------------------

    def command_joint_speeds(self, qd: Sequence[float]) -> None:
        """Joint speeds [rad/s] the running program commands (``speedj``); applied only while it may move."""
        array = np.asarray(qd, dtype=float)
        if array.shape != (N_JOINTS,) or not np.all(np.isfinite(array)):
            raise EmulatorError(f"joint speeds must be 6 finite values, got {qd!r}")
        with self._lock:
            self._qd_command = array.copy()

    def set_output_register(self, name: str, value: Value) -> None:
        """Write an output register (``output_int_register_N``, ``output_double_register_N``, bit registers)."""
        if name not in self._outputs:
            raise EmulatorError(f"{name!r} is not an output register")
        with self._lock:
            self._outputs[name] = value

    def input_value(self, name: str) -> Value:
        """Current value of an input field (what the program would read with ``read_input_*``)."""
        with self._lock:
            return self._inputs[name]

    # -- RTDE side -------------------------------------------------------------------------------------------

    def claim_inputs(self, client: int, names: Iterable[str]) -> list[str | None]:
        """Claim input fields for ``client``: per name None (granted) or ``IN_USE`` (another client holds it).

        Unknown names are the caller's business (NOT_FOUND). Nothing is claimed unless all are free.
        """
        with self._lock:
            names = list(names)
            verdicts: list[str | None] = [IN_USE if self._owners.get(n, client) != client else None for n in names]
            if all(v is None for v in verdicts):
                for name in names:
                    self._owners[name] = client
            return verdicts

    def release_inputs(self, client: int) -> None:
        with self._lock:
            self._owners = {name: owner for name, owner in self._owners.items() if owner != client}

    def write_inputs(self, values: dict[str, Value]) -> None:
        """Apply one input data package: registers are stored (each one's update time noted for the watchdogs),
        masks applied to the slider and the outputs."""
        with self._lock:
            self._inputs.update(values)
            for name in values:
                self._input_stamps[name] = self._time_s
            if "speed_slider_fraction" in values and int(_scalar(self._inputs["speed_slider_mask"])) & 1:
                fraction = float(_scalar(values["speed_slider_fraction"]))
                if math.isfinite(fraction):
                    self._speed_fraction = min(max(fraction, 0.0), 1.0)
            for mask_name, value_name, offset in _DIGITAL_OUTPUT_BANKS:
                if value_name in values:
                    mask = int(_scalar(self._inputs[mask_name])) << offset
                    bits = int(_scalar(values[value_name])) << offset
                    self._digital_outputs = (self._digital_outputs & ~mask) | (bits & mask)

    def values(self, names: Iterable[str]) -> dict[str, Value]:
        """Output field values for ``names`` (known output names only), all from one instant."""
        with self._lock:
            s = self._sample
            running = self._robot_mode is RobotMode.RUNNING
            scaling = self._speed_fraction if self._motion_allowed() else 0.0
            modelled: dict[str, Value] = {
                "timestamp": self._time_s,
                "actual_q": s.actual_q, "actual_qd": s.actual_qd, "target_q": s.target_q, "target_qd": s.target_qd,
                "robot_mode": int(self._robot_mode),
                "safety_mode": int(self._safety_mode), "safety_status": int(self._safety_mode),
                "runtime_state": int(self._runtime),
                "joint_mode": (int(JointMode.RUNNING if running else JointMode.IDLE
                                   if self._robot_mode is RobotMode.IDLE else JointMode.POWER_OFF),) * N_JOINTS,
                "robot_status_bits": int(self._status_bits()),
                "safety_status_bits": int(_SAFETY_BITS.get(self._safety_mode, SafetyStatusBits(0))),
                "speed_scaling": scaling, "target_speed_fraction": self._speed_fraction,
                "actual_digital_output_bits": self._digital_outputs,
                "actual_configurable_digital_output_bits": (self._digital_outputs >> 8) & 0xFF,
            }
            out: dict[str, Value] = {}
            for name in names:
                if name in modelled:
                    out[name] = modelled[name]
                elif name in self._outputs:
                    out[name] = self._outputs[name]
                elif name.startswith("input_") and name in self._inputs:
                    out[name] = self._inputs[name]
                else:
                    out[name] = zero_of(OUTPUTS[name])
            return out

    def _status_bits(self) -> RobotStatusBits:
        bits = RobotStatusBits(0)
        if self._robot_mode in (RobotMode.POWER_ON, RobotMode.IDLE, RobotMode.RUNNING, RobotMode.BACKDRIVE):
            bits |= RobotStatusBits.POWER_ON
        if self._runtime is RuntimeState.PLAYING:
            bits |= RobotStatusBits.PROGRAM_RUNNING
        return bits

    # -- Dashboard side --------------------------------------------------------------------------------------

    remote_control: Locked[bool] = Locked("_remote_control",
                                          "e-Series: the pendant is in Remote Control (False: Local; a CB3 has no "
                                          "such mode and is always True).")

    def set_remote_control(self, remote: bool) -> None:
        """The operator switches the pendant between Local (False) and Remote (True) control."""
        with self._lock:
            self._remote_control = bool(remote)

    robot_mode: Locked[RobotMode] = Locked("_robot_mode")
    safety_mode: Locked[SafetyMode] = Locked("_safety_mode")
    runtime_state: Locked[RuntimeState] = Locked("_runtime")

    def power_on(self) -> None:
        with self._lock:
            if self._safety_ok() and self._robot_mode is RobotMode.POWER_OFF:
                self._robot_mode = RobotMode.IDLE

    def power_off(self) -> None:
        with self._lock:
            self._robot_mode = RobotMode.POWER_OFF
            self.stop()

    def brake_release(self) -> None:
        with self._lock:
            if self._safety_ok() and self._robot_mode in (RobotMode.POWER_OFF, RobotMode.IDLE):
                self._robot_mode = RobotMode.RUNNING

    def play(self) -> bool:
        """Start (or resume) the loaded program; False if the robot cannot run it now."""
        with self._lock:
            if self._robot_mode is not RobotMode.RUNNING or not self._safety_ok():
                return False
            if self._loaded is not None and (self._program is None or self._runtime is RuntimeState.STOPPED):
                self._start(self._loaded)  # from its start
            elif self._program is not None:
                self._program.halt()  # resumed from a pause: the arm is at rest
                for watchdog in self._watchdogs.values():
                    watchdog.since_s = self._time_s  # (assumed) a pause does not count as silence
            self._runtime = RuntimeState.PLAYING
            return True

    def pause(self) -> bool:
        with self._lock:
            if self._runtime is not RuntimeState.PLAYING:
                return False
            self._runtime = RuntimeState.PAUSED
            self._halt_program()
            return True

    def stop(self) -> None:
        with self._lock:
            self._runtime = RuntimeState.STOPPED
            self._qd_command[:] = 0.0
            self._program = None
            self._watchdogs.clear()

    def unlock_protective_stop(self) -> bool:
        """Clear a protective stop; False while within ``unlock_delay_s`` of it (PolyScope's 5 s rule)."""
        with self._lock:
            if self._safety_mode is not SafetyMode.PROTECTIVE_STOP:
                return True
            if self._time_s - self._protective_stop_at_s < self.unlock_delay_s:
                return False
            self._safety_mode = SafetyMode.NORMAL
            return True

    def _halt_program(self) -> None:
        if self._program is not None:
            self._program.halt()

    def _safety_ok(self) -> bool:
        return self._safety_mode in (SafetyMode.NORMAL, SafetyMode.REDUCED)

    # -- injectable faults -----------------------------------------------------------------------------------

    def protective_stop(self) -> None:
        """Protective stop: motion stops, the program pauses; ``unlock protective stop`` clears it after 5 s."""
        self.safety_stop(SafetyMode.PROTECTIVE_STOP)

    def emergency_stop(self, mode: SafetyMode = SafetyMode.ROBOT_EMERGENCY_STOP) -> None:
        """An emergency stop (robot, system, IMMI, PROFIsafe): the arm powers off and the program stops."""
        with self._lock:
            self._safety_mode = mode
            self._robot_mode = RobotMode.POWER_OFF
            self.stop()

    def safety_stop(self, mode: SafetyMode) -> None:
        """Enter safety mode ``mode``: an emergency stop (a name with ``EMERGENCY``) as :meth:`emergency_stop`,
        any other stop as a safeguard stop (motion stops, the program pauses; :meth:`clear_safety_stop` ends it)."""
        if mode in (SafetyMode.NORMAL, SafetyMode.REDUCED):
            raise EmulatorError(f"{mode.name} is not a stop")
        if "EMERGENCY" in mode.name:
            self.emergency_stop(mode)
            return
        with self._lock:
            self._safety_mode = mode
            if mode is SafetyMode.PROTECTIVE_STOP:
                self._protective_stop_at_s = self._time_s
            if self._runtime is RuntimeState.PLAYING:
                self._runtime = RuntimeState.PAUSED
            self._qd_command[:] = 0.0
            self._halt_program()

    def clear_safety_stop(self) -> None:
        """The cause of a safeguard stop is gone (a guard closed, the enabling device pressed): safety normal."""
        with self._lock:
            if self._safety_mode is not SafetyMode.PROTECTIVE_STOP and "EMERGENCY" not in self._safety_mode.name:
                self._safety_mode = SafetyMode.NORMAL

    def release_emergency_stop(self) -> None:
        """The e-stop button is released: safety back to normal, the arm still powered off."""
        with self._lock:
            if "EMERGENCY" in self._safety_mode.name:
                self._safety_mode = SafetyMode.NORMAL
