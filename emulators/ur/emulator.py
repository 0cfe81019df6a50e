"""The UR controller emulator: the controller state, its control tick and its RTDE and Dashboard servers.

``UREmulator(config).start()`` binds both ports on 127.0.0.1 and runs the control tick at the
configured rate (125 Hz CB3, 500 Hz e-Series): each tick advances the joint source and pushes the due
data packages to every started RTDE client. ``start(clock=False)`` runs no tick thread: a test then
calls :meth:`UREmulator.step` to advance exactly one tick at a time.

Faults are injected by method call: :meth:`protective_stop`, :meth:`emergency_stop` (and
:meth:`release_emergency_stop`), :meth:`disconnect_clients` (every RTDE and Dashboard connection is
closed, as when the controller reboots or the cable is pulled) and :meth:`drop_data_packages` (the next
n ticks send no data, as a loaded network loses them).
"""

from __future__ import annotations

import logging
import threading
import time

from emulators.ur.config import EmulatorConfig
from emulators.ur.controller import URController
from emulators.ur.errors import EmulatorError
from emulators.ur.joint_source import FirstOrderJointModel, JointSource
from emulators.ur.servers import DashboardServer, RTDEServer
from protocols.rtde.protocol import MessageLevel

log = logging.getLogger(__name__)


class UREmulator:
    def __init__(self, config: EmulatorConfig | None = None, joints: JointSource | None = None) -> None:
        self.config = config or EmulatorConfig()
        self.joints = joints if joints is not None else FirstOrderJointModel(self.config.q0, self.config.tau_s)
        self.controller = URController(self.joints, program_name=self.config.program_name,
                                       unlock_delay_s=self.config.unlock_delay_s)
        self.dt_s = 1.0 / self.config.control_rate_hz
        self.tick_count = 0
        self._drop_ticks = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.rtde: RTDEServer | None = None
        self.dashboard: DashboardServer | None = None

    # -- life cycle ------------------------------------------------------------------------------------------

    def start(self, *, clock: bool = True) -> UREmulator:
        if self.rtde is not None:
            raise EmulatorError("emulator already started")
        c = self.config
        self.rtde = RTDEServer(self.controller, c.host, c.rtde_port, rate_hz=c.control_rate_hz,
                               version=c.controller_version)
        try:
            self.dashboard = DashboardServer(self.controller, c.host, c.dashboard_port, series=c.series)
        except OSError:
            self.rtde.server.close()
            raise
        self.rtde.server.start()
        self.dashboard.server.start()
        if clock:
            self._thread = threading.Thread(target=self._run, name="ur-emulator-tick", daemon=True)
            self._thread.start()
        log.info("UR emulator (%s) on RTDE %d, Dashboard %d, %.0f Hz", c.series, self.rtde_port,
                 self.dashboard_port, c.control_rate_hz)
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for server in (self.rtde, self.dashboard):
            if server is not None:
                server.server.close()

    def __enter__(self) -> UREmulator:
        return self if self.rtde is not None else self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    @property
    def rtde_port(self) -> int:
        if self.rtde is None:
            raise EmulatorError("emulator not started")
        return self.rtde.port

    @property
    def dashboard_port(self) -> int:
        if self.dashboard is None:
            raise EmulatorError("emulator not started")
        return self.dashboard.port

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

    def _run(self) -> None:
        next_due = time.monotonic()
        while not self._stop.is_set():
            self.step()
            next_due += self.dt_s
            now = time.monotonic()
            if next_due < now - 10 * self.dt_s:  # far behind (a loaded machine): skip, do not burst
                next_due = now
            self._stop.wait(max(0.0, next_due - now))

    # -- faults ----------------------------------------------------------------------------------------------

    def protective_stop(self) -> None:
        self.controller.protective_stop()
        self._broadcast("Protective stop: emulated fault", MessageLevel.ERROR)

    def emergency_stop(self) -> None:
        self.controller.emergency_stop()
        self._broadcast("Robot emergency stop: emulated fault", MessageLevel.ERROR)

    def release_emergency_stop(self) -> None:
        self.controller.release_emergency_stop()

    def disconnect_clients(self) -> None:
        for server in (self.rtde, self.dashboard):
            if server is not None:
                server.server.disconnect_all()

    def drop_data_packages(self, ticks: int) -> None:
        """Send no data package on the next ``ticks`` control ticks."""
        if ticks < 0:
            raise EmulatorError(f"ticks must be >= 0, got {ticks}")
        with self._lock:
            self._drop_ticks = ticks

    def _broadcast(self, message: str, level: MessageLevel) -> None:
        if self.rtde is not None:
            self.rtde.broadcast_text(message, level)
