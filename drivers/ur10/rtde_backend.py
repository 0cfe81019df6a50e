"""UR10 backend ``rtde``: a UR controller over RTDE (TCP 30004), driving the arm through a URScript program.

The client (built on :mod:`protocols.rtde`) negotiates protocol version 2 (falling back to 1), asks for the
controller's version, subscribes to the output recipe :data:`OUTPUT_FIELDS` (plus the program's echo of
the command counter) at ``rtde_rate_hz`` and declares the input recipe: six joint speeds and the
acceleration on input double registers ``register`` .. ``register + 6`` and the counter on input int
register ``register``. A refused field (``NOT_FOUND``, ``IN_USE``) is a :class:`DriverError` naming it.

Start-up (in the constructor, bounded by ``startup_timeout_s``): with ``use_dashboard`` the backend first
connects to the Dashboard (:mod:`drivers.ur10.dashboard`) and logs the robot mode, safety status and program
state; with ``auto_power_on`` a powered-off or idle arm is powered on and its brakes released, and the
start waits for RUNNING; without it, an arm that is not running is left as it is, with a warning saying what
to do on the pendant (the backend commands once the robot is ready). A protective stop or a safety popup is
never cleared. Then the RTDE session is set up. A controller that does not answer (no connection, a
timeout, the connection closed) is tried again every ``reconnect_period_s`` (each failure logged with its
count) until ``startup_timeout_s``, then the start fails with a :class:`DeviceError`; a refusal (a recipe
field ``NOT_FOUND`` or ``IN_USE``) fails it at once.

The program (:mod:`drivers.ur10.urscript`) is sent over the secondary interface (30002) once the robot is
ready (``program: send``), or is already running on the pendant (``program: running``). Each ``send``
writes one input data package with the counter incremented; the program calls ``speedj`` while the counter
changes and ``stopj`` (:data:`STOP_ACCEL_RAD_S2`) when it has stalled for ``program_watchdog_s``, its step
the controller's ``get_steptime()``; behind it, the controller's RTDE watchdog on the counter register
(``rtde_set_watchdog``, armed by the first command) stops the program when no package has updated the counter
for ``controller_watchdog_s``.

A receive thread reads the data packages and announces each one as an :class:`ArmReading` as it arrives,
stamped with the controller's timestamp mapped to the stack clock (:class:`ClockMapping`; offset and jitter
logged every :data:`CLOCK_REPORT_S` and available as :attr:`RTDEArmBackend.clock`).

Faults: the connection lost, a protective or emergency stop (``safety_mode``), the arm not running
(``robot_mode``), the program not playing (``runtime_state``) and a text message of level error or
exception. On a fault the backend stops commanding (no more input packages: the program's counter
watchdog stops the arm if the robot has not already), logs the fault and reports it through
:meth:`fault` in the robot's own words when it sent any. Nothing is announced while disconnected, so no
stale state is published. The backend reconnects on its own; it commands again only if
``resume_after_fault`` allows it, once the robot is ready (running, safety normal) and the program plays
(re-sent first with ``program: send``).

The modules: the settings (:mod:`drivers.ur10.rtde_settings`), the session's set-up and the URScript sender
(:mod:`drivers.ur10.rtde_session`), the Dashboard start-up (:mod:`drivers.ur10.rtde_startup`), the decisions on a
running session, bytes and time in and actions out (:mod:`drivers.ur10.rtde_logic`), ``htmpc-stack check``
(:mod:`drivers.ur10.rtde_probe`); this module is the thin I/O around them: the start-up, and one receive thread
(reconnection through :class:`~drivers.device_link.DeviceLink`).
"""


from __future__ import annotations

import threading
import time

import numpy as np
from numpy.typing import NDArray

from drivers.device_link import Deadline, DeviceLink, until_reachable
from drivers.errors import DriverError, UnreachableError
from drivers.ur10.backend import ArmBackend, ArmReading
from drivers.ur10.config import UR10Config
from drivers.ur10.dashboard import DashboardClient
from drivers.ur10.rtde_logic import OUTPUT_FIELDS, SPEEDJ_ACCEL_RAD_S2, STOP_ACCEL_RAD_S2, RTDEActions, RTDELogic
from drivers.ur10.rtde_probe import probe as probe_controller
from drivers.ur10.rtde_session import PackageSkips, RTDEConnection, connect, max_rate_hz, send_script
from drivers.ur10.rtde_settings import RTDESettings
from drivers.ur10.rtde_startup import RobotStartup
from htmpc_stack.node import Node
from htmpc_stack.runtime.clock import SystemClock
from htmpc_stack.runtime.clock_mapping import ClockMapping

__all__ = ["OUTPUT_FIELDS", "SPEEDJ_ACCEL_RAD_S2", "STOP_ACCEL_RAD_S2", "PackageSkips", "RTDEArmBackend", "connect",
           "max_rate_hz", "probe", "send_script"]


def probe(config: UR10Config) -> list[str]:
    """``htmpc-stack check``: :func:`drivers.ur10.rtde_probe.probe` of the backend's settings."""
    return probe_controller(RTDESettings.of(config))


class RTDEArmBackend(ArmBackend):
    """The UR10 on a UR controller over RTDE; see the module docstring. Readings are announced as they arrive."""

    announces_readings = True
    Settings = RTDESettings

    @classmethod
    def probe(cls, config: UR10Config) -> list[str]:
        return probe(config)

    def __init__(self, node: Node, config: UR10Config) -> None:
        self._log = node.log
        self._config = c = RTDESettings.of(config)
        self._lock = threading.Lock()  # the connection and the logic
        self._stop = threading.Event()
        self._clock, self._wait = SystemClock(), self._stop.wait
        self._logic = RTDELogic(c, self._log, self._clock.monotonic_s())
        fields = self._logic.fields
        self.speed_fields, self.accel_field, self.counter_field, self.echo_field = (
            fields.speeds, fields.accel, fields.counter, fields.echo)
        self.output_fields, self.input_fields = fields.outputs, fields.inputs
        self.sent_packages = 0
        self._link = DeviceLink(f"the UR controller's RTDE at {c.host}:{c.rtde_port}", self._connect,
                                period_s=c.reconnect_period_s, log=self._log, clock=self._clock, wait=self._wait,
                                unreachable=(UnreachableError, OSError), reconnecting_on=(DriverError, OSError))
        self._conn: RTDEConnection | None = self._start_up()  # the first connection: a refusal stops the start
        self._thread = threading.Thread(target=self._run, name="ur10-rtde-receive", daemon=True)
        self._thread.start()

    # -- the driver's interface ------------------------------------------------------------------------------

    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        """Write the joint speeds [rad/s] with the next counter value; nothing while not commanding (fault)."""
        with self._lock:
            conn = self._conn
            data = self._logic.command(velocity) if conn is not None else None
            if conn is None or data is None:
                return
            try:
                conn.sock.sendall(data)
                self.sent_packages += 1
            except OSError as error:  # the receive thread sees the connection go and reports it
                self._log.warning("RTDE send failed: %s", error)

    def read(self) -> ArmReading | None:
        return None  # readings are announced as they arrive

    def fault(self) -> str | None:
        """The current fault, in the robot's words where it gave any; None while commanding or about to."""
        with self._lock:
            return self._logic.fault()

    @property
    def clock(self) -> ClockMapping:
        """The controller's timestamps mapped onto the stack clock (offset and jitter)."""
        return self._logic.clock

    @property
    def echo(self) -> int | None:
        """The counter the program last acted on (its watchdog echo); None before the first package."""
        with self._lock:
            return self._logic.echo

    @property
    def skipped_packages(self) -> int:
        """Packages received but not understood and skipped (:class:`PackageSkips`), over every connection."""
        return self._logic.skips.count

    @property
    def protocol_version(self) -> int | None:
        """The RTDE protocol version of the current connection (None while disconnected)."""
        with self._lock:
            return self._conn.version if self._conn is not None else None

    @property
    def commanding(self) -> bool:
        with self._lock:
            return self._logic.latch.commanding

    @property
    def executing(self) -> bool:
        """Sends reach the arm only while commanding (see :class:`VelocityBackend`)."""
        return self.commanding

    @property
    def counter(self) -> int:
        with self._lock:
            return self._logic.counter

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        with self._lock:
            conn, self._conn = self._conn, None
            self._logic.disconnected()
            self._logic.latch.release()
        if conn is not None:
            conn.close()

    # -- start-up and the connection -------------------------------------------------------------------------

    def _start_up(self) -> RTDEConnection:
        """The Dashboard's look at the robot (and its power-up if allowed), then the RTDE session."""
        c = self._config
        deadline = Deadline.after(c.startup_timeout_s, self._clock)
        if c.use_dashboard:
            dashboard = until_reachable(
                lambda: DashboardClient(c.host, c.dashboard_port, timeout_s=c.connect_timeout_s),
                what=f"the UR Dashboard at {c.host}:{c.dashboard_port}", deadline=deadline,
                period_s=c.reconnect_period_s, log=self._log, clock=self._clock, wait=self._wait,
                unreachable=(UnreachableError, OSError))
            try:
                fault = RobotStartup(c, self._log, self._clock, self._wait).prepare(dashboard, deadline)
            finally:
                dashboard.close()
            if fault is not None:
                with self._lock:
                    self._logic.trip(fault)
        return self._link.start(deadline)

    def _connect(self) -> RTDEConnection:
        c = self._config
        conn = connect(c.host, c.rtde_port, outputs=self.output_fields, inputs=self.input_fields,
                       frequency_hz=c.rtde_rate_hz, timeout_s=c.connect_timeout_s, log=self._log,
                       skips=self._logic.skips)
        try:
            with self._lock:
                zero = self._logic.connected(conn.version, conn.outputs, conn.inputs, conn.reader)
            conn.sock.sendall(zero)
        except BaseException:
            conn.close()
            raise
        return conn

    def _reconnect(self) -> None:
        if self._wait(self._link.wait_s(self._clock.monotonic_s())):
            return
        conn = self._link.reconnect(self._clock.monotonic_s())
        if conn is None:
            return
        with self._lock:
            self._conn = conn
        self._log.warning("reconnected to the UR controller; commanding %s", "once the robot is ready"
                          if self._config.resume_after_fault else "not resumed (resume_after_fault: false)")

    def _lost(self, conn: RTDEConnection, why: str) -> None:
        conn.close()
        with self._lock:
            if self._conn is conn:
                self._conn = None
                self._logic.disconnected()
            self._logic.trip(f"connection to the UR controller lost ({why})")
        self._link.lost(self._clock.monotonic_s())

    # -- the receive thread ----------------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            conn = self._conn
            if conn is None:
                self._reconnect()
                continue
            try:
                actions = self._receive(conn)
                if actions is not None:
                    self._execute(conn, actions)
            except Exception:  # the thread lives on; the connection is dropped and made again
                self._log.exception("RTDE receive failed")
                self._lost(conn, "receive failed")

    def _receive(self, conn: RTDEConnection) -> RTDEActions | None:
        """What the logic makes of the frames left from the set-up, else of the next bytes; None: nothing came."""
        frames, conn.pending = conn.pending, []
        if frames:
            with self._lock:
                return self._logic.frames(frames, self._clock.monotonic_s(), time.time_ns())
        try:
            chunk = conn.sock.recv(65536)
        except TimeoutError:
            return None
        except OSError as error:
            return RTDEActions(drop=str(error))
        if not chunk:
            return RTDEActions(drop="closed by the controller")
        with self._lock:
            return self._logic.received(chunk, self._clock.monotonic_s(), time.time_ns())

    def _execute(self, conn: RTDEConnection, actions: RTDEActions) -> None:
        """Writes, the program, the readings (see :class:`RTDEActions`); a drop loses the connection."""
        if actions.program is not None:
            self._send_program(conn, actions)
        if actions.drop is not None:
            self._lost(conn, actions.drop)
            return
        for reading in actions.readings:
            self.announce(reading)

    def _send_program(self, conn: RTDEConnection, actions: RTDEActions) -> None:
        c = self._config
        try:
            with self._lock:
                for data in actions.write:
                    conn.sock.sendall(data)
            assert actions.program is not None
            send_script(c.host, c.secondary_port, actions.program, c.connect_timeout_s)
        except OSError as error:
            self._log.error("cannot send the URScript program to %s:%d: %s", c.host, c.secondary_port, error)
            return
        self._log.info("sent the URScript program htmpc_speedj to %s:%d", c.host, c.secondary_port)
