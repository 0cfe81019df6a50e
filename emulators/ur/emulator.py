"""The UR controller emulator: the controller state, its control tick and its RTDE and Dashboard servers.

``UREmulator(config).start()`` binds its ports on 127.0.0.1 (RTDE, Dashboard, secondary) and runs the
control tick at the configured rate (125 Hz CB3, 500 Hz e-Series): each tick advances the joint source
and pushes the due data packages to every started RTDE client. ``start(clock=False)`` runs no tick thread: a test then
calls :meth:`UREmulator.step` to advance exactly one tick at a time.

Faults are injected by method call: :meth:`protective_stop`, :meth:`emergency_stop` (and
:meth:`release_emergency_stop`), :meth:`disconnect_clients` (every RTDE and Dashboard connection is
closed, as when the controller reboots or the cable is pulled) and :meth:`drop_data_packages` (the next
n ticks send no data, as a loaded network loses them).

URScript sent on the secondary port is compiled (:func:`~emulators.ur.program.compile_script`) and run in
the tick if the robot can run it (running, safety normal); a script outside the emulator's URScript subset,
or one the robot cannot run now, is refused with an RTDE text message of level error to every RTDE client,
and a program's runtime error or watchdog action is announced the same way. (A real controller reports these
on its primary interface and the pendant; the emulator has no primary interface.)
"""

from __future__ import annotations

import logging
import threading

from emulators.service import EmulatorService
from emulators.ur.config import EmulatorConfig
from emulators.ur.controller import URController
from emulators.ur.errors import EmulatorError
from emulators.ur.joint_source import FirstOrderJointModel, JointSource
from emulators.ur.modes import E_SERIES_SAFETY_MODES, SafetyMode
from emulators.ur.program import compile_script
from emulators.ur.servers import DashboardServer, RTDEServer, SecondaryServer
from emulators.ur.urscript.errors import CompileError
from protocols.rtde.protocol import MessageLevel

log = logging.getLogger(__name__)


class UREmulator(EmulatorService):
    thread_name = "ur-emulator"
    error_type = EmulatorError

    def __init__(self, config: EmulatorConfig | None = None, joints: JointSource | None = None) -> None:
        super().__init__()
        self.config = config or EmulatorConfig()
        self.joints = joints if joints is not None else FirstOrderJointModel(self.config.q0, self.config.tau_s)
        self.dt_s = 1.0 / self.config.control_rate_hz
        self.tick_s = self.dt_s
        self.controller = URController(self.joints, program_name=self.config.program_name,
                                       unlock_delay_s=self.config.unlock_delay_s,
                                       remote_control=self.config.remote_control, step_s=self.dt_s)
        self.controller.on_program_event = self._program_event
        self.program_events: list[str] = []
        """What happened to programs (ended, failed, a watchdog), oldest first."""
        self.tick_count = 0
        self._drop_ticks = 0
        self._lock = threading.Lock()
        self.rtde: RTDEServer | None = None
        self.dashboard: DashboardServer | None = None
        self.secondary: SecondaryServer | None = None
        self.scripts_refused: list[str] = []
        """Why each refused script was refused (the RTDE error text), oldest first."""
        self.scripts_ignored = 0
        """Scripts sent on a secondary connection opened in Local mode (e-Series), not run."""

    # -- life cycle (start, close, ``with`` and the tick thread: :class:`~emulators.service.EmulatorService`) ----

    def _open(self) -> None:
        c = self.config
        self.rtde = RTDEServer(self.controller, c.host, c.rtde_port, rate_hz=c.control_rate_hz,
                               version=c.reported_version, max_protocol=c.max_protocol)
        self._on_close(self.rtde.server.close)
        self.dashboard = DashboardServer(self.controller, c.host, c.dashboard_port, series=c.series)
        self._on_close(self.dashboard.server.close)
        self.secondary = SecondaryServer(c.host, c.secondary_port, self.run_script,
                                         writable=lambda: self.controller.remote_control,
                                         on_ignored=self._ignore_script)
        self._on_close(self.secondary.server.close)
        self.rtde.server.start()
        self.dashboard.server.start()
        self.secondary.server.start()

    def _started(self) -> None:
        log.info("UR emulator (%s) on RTDE %d, Dashboard %d, secondary %d, %.0f Hz", self.config.series,
                 self.rtde_port, self.dashboard_port, self.secondary_port, self.config.control_rate_hz)

    @property
    def rtde_port(self) -> int:
        return self._port_of(self.rtde, "emulator not started")

    @property
    def dashboard_port(self) -> int:
        return self._port_of(self.dashboard, "emulator not started")

    @property
    def secondary_port(self) -> int:
        return self._port_of(self.secondary, "emulator not started")

    # -- URScript --------------------------------------------------------------------------------------------

    def run_script(self, text: str) -> bool:
        """A script from the secondary interface: compiled, then run if the robot can run it now."""
        try:
            compiled = compile_script(text)
        except CompileError as error:
            return self._refuse(f"Compile error: {error}")
        why = self.controller.run_program(compiled)
        if why is not None:
            return self._refuse(why)
        log.info("running URScript program %s", compiled.program.name)
        self._broadcast(f"Program {compiled.program.name} started", MessageLevel.INFO)
        return True

    def _program_event(self, what: str, error: bool) -> None:
        (log.warning if error else log.info)("program: %s", what)
        self.program_events.append(what)
        self._broadcast(what, MessageLevel.ERROR if error else MessageLevel.INFO)

    def _ignore_script(self, text: str) -> None:
        """A script on a read-only secondary connection (opened in Local mode): the controller does not run it."""
        log.warning("URScript ignored: the secondary connection was opened in Local mode (%d bytes)", len(text))
        self.scripts_ignored += 1

    def _refuse(self, why: str) -> bool:
        log.warning("URScript refused: %s", why)
        self.scripts_refused.append(why)
        self._broadcast(why, MessageLevel.ERROR)
        return False

    # -- the control tick ------------------------------------------------------------------------------------

    def step(self, ticks: int = 1) -> None:
        """Advance ``ticks`` control periods: joints, then the due data packages to every started client."""
        for _ in range(ticks):
            with self._lock:
                self.controller.tick(self.dt_s)
                self.tick_count += 1
                tick = self.tick_count
                dropped = self._drop_ticks > 0
                if dropped:
                    self._drop_ticks -= 1
            if self.rtde is not None and not dropped:
                self.rtde.send_due(tick)

    # -- faults ----------------------------------------------------------------------------------------------

    def protective_stop(self) -> None:
        self.controller.protective_stop()
        self._broadcast("Protective stop: emulated fault", MessageLevel.ERROR)

    def emergency_stop(self) -> None:
        self.controller.emergency_stop()
        self._broadcast("Robot emergency stop: emulated fault", MessageLevel.ERROR)

    def release_emergency_stop(self) -> None:
        self.controller.release_emergency_stop()

    def safety_stop(self, mode: SafetyMode) -> None:
        """Any safety stop by its mode (a CB3 has none of the e-Series' codes 14-23)."""
        if mode in E_SERIES_SAFETY_MODES and self.config.series != "e-series":
            raise EmulatorError(f"safety mode {mode.name} ({mode.value}) exists on an e-Series controller only")
        self.controller.safety_stop(mode)
        self._broadcast(f"{mode.name.replace('_', ' ').capitalize()}: emulated fault", MessageLevel.ERROR)

    def disconnect_clients(self) -> None:
        for server in (self.rtde, self.dashboard):
            if server is not None:
                server.server.disconnect_all()

    def send_raw(self, data: bytes) -> None:
        """Send ``data`` unchanged to every RTDE client, between two ticks' data packages (a package type, a
        message level or a layout this controller's clients may not know)."""
        if self.rtde is not None:
            self.rtde.broadcast_raw(data)

    def drop_data_packages(self, ticks: int) -> None:
        """Send no data package on the next ``ticks`` control ticks."""
        if ticks < 0:
            raise EmulatorError(f"ticks must be >= 0, got {ticks}")
        with self._lock:
            self._drop_ticks = ticks

    def apply_control(self, line: str) -> str:
        """A fault command in words (``htmpc-stack inject``): ``protective-stop``, ``estop``, ``release-estop``,
        ``disconnect``, ``drop TICKS``, ``safety MODE`` (any stop by its safety-mode name, e.g.
        ``safety immi_safeguard_stop``), ``safety-clear``, ``local`` / ``remote`` (the pendant's Local or Remote
        Control, e-Series); returns what was done (``error: ...`` for a command it
        does not know).
        A protective stop is unlocked as on a real robot: over the Dashboard (``unlock protective stop``)."""
        match line.lower().split():
            case ["protective-stop"]:
                self.protective_stop()
            case ["estop"]:
                self.emergency_stop()
            case ["release-estop"]:
                self.release_emergency_stop()
            case ["disconnect"]:
                self.disconnect_clients()
            case ["drop", ticks] if ticks.isdigit():
                self.drop_data_packages(int(ticks))
            case ["safety", name] if name.upper() in SafetyMode.__members__:
                try:
                    self.safety_stop(SafetyMode[name.upper()])
                except EmulatorError as error:
                    return f"error: {error}"
            case ["safety-clear"]:
                self.controller.clear_safety_stop()
            case ["local" | "remote" as mode]:
                if self.config.series != "e-series":
                    return f"error: {mode}: a CB3 has no Local/Remote Control"
                self.controller.set_remote_control(mode == "remote")
            case _:
                return (f"error: unknown control {line.strip()!r}: protective-stop | estop | release-estop | "
                        "disconnect | drop TICKS | safety MODE | safety-clear | local | remote")
        return "ok: " + " ".join(line.split())

    def _broadcast(self, message: str, level: MessageLevel) -> None:
        if self.rtde is not None:
            self.rtde.broadcast_text(message, level)
