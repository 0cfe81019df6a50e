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
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from drivers.errors import DriverError, UnreachableError
from drivers.ur10.backend import ArmBackend, ArmReading
from drivers.ur10.config import UR10Config
from drivers.ur10.dashboard import REMOTE_CONTROL_QUERY_SINCE, SAFETY_OK, DashboardClient
from drivers.ur10.limits import UR10_LIMITS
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
from htmpc_stack.node import Node
from htmpc_stack.runtime.clock_mapping import ClockMapping
from protocols.rtde import (
    ControllerVersion,
    DataPackage,
    GetControllerVersion,
    MessageLevel,
    PackageType,
    PacketReader,
    ProtocolVersionReply,
    Recipe,
    RequestProtocolVersion,
    RTDEProtocolError,
    Sender,
    SetupInputs,
    SetupInputsReply,
    SetupOutputs,
    SetupOutputsReply,
    Start,
    StartReply,
    TextMessage,
    decode_payload,
    encode,
)
from protocols.rtde.protocol import Packet, Value
from stackbase.errors import DeviceError

OUTPUT_FIELDS = ("timestamp", "actual_q", "actual_qd", "robot_mode", "safety_mode", "runtime_state")
"""What the backend reads every controller period (the counter echo is added to these)."""

SPEEDJ_ACCEL_RAD_S2 = max(UR10_LIMITS.max_acceleration)
"""speedj's acceleration (leading axis): the commands are already limited per joint by the driver."""
STOP_ACCEL_RAD_S2 = 4.0
"""stopj's deceleration when the counter stalls (leading axis) [rad/s^2]: the ROS driver's, STOPJ_ACCELERATION in
Universal_Robots_Client_Library@c5d1e26c resources/external_control.urscript:13, used by every stop of its
program (:193, 253, 269). Harder than the UR10's smallest joint acceleration bound (2.16): a watchdog stop is
not a planned motion."""

CB3_MAX_RATE_HZ = 125.0
E_SERIES_MAX_RATE_HZ = 500.0
"""RTDE's highest output rate: a controller before major version 5 (CB3) 125 Hz, from 5 (e-Series, PolyScope X)
500 Hz (Universal_Robots_Client_Library@c5d1e26c include/ur_client_library/rtde/rtde_client.h:345-346, chosen by
the major version in src/rtde/rtde_client.cpp:306-323)."""


def max_rate_hz(controller: ControllerVersion) -> float:
    """The controller's highest RTDE output rate [Hz]."""
    return CB3_MAX_RATE_HZ if controller.major < 5 else E_SERIES_MAX_RATE_HZ


def _check_rate(where: str, frequency_hz: float, controller: ControllerVersion) -> None:
    limit = max_rate_hz(controller)
    if frequency_hz > limit:
        raise DriverError(f"{where}: rtde_rate_hz {frequency_hz:g} Hz exceeds the controller's maximum {limit:g} Hz "
                          f"(controller {_version(controller)}: CB3 {CB3_MAX_RATE_HZ:g} Hz, e-Series "
                          f"{E_SERIES_MAX_RATE_HZ:g} Hz)")

CLOCK_WINDOW_S = 2.0
"""Packages over which the clock offset is the least delay [s]."""
CLOCK_REPORT_S = 10.0
"""How often the clock mapping's offset and jitter are logged [s]."""
SKIP_LOG_PERIOD_S = 1.0
"""Skipped packages are logged as a warning at most this often [s] (the rest at debug, all counted)."""
SCRIPT_RETRY_S = 2.0
"""With ``program: send``: the program is sent again if it does not play this long after it was sent [s]."""
RECV_TIMEOUT_S = 0.2
DASHBOARD_POLL_S = 0.1
"""How often the start-up asks the Dashboard for the robot mode while the arm powers up [s]."""
WAIT_MODES = ("NO_CONTROLLER", "DISCONNECTED", "BOOTING", "POWER_ON")
"""Robot modes the arm passes through on its own while it boots or powers up: ``auto_power_on`` waits them out."""

P = TypeVar("P")


class PackageSkips:
    """Packages read whole but not understood: an unknown package type, a text message level outside 0-3, a
    payload with bytes its layout does not account for. Each is counted and logged (a warning at most every
    :data:`SKIP_LOG_PERIOD_S`, the rest at debug) and skipped; the stream keeps its framing, so the connection
    stays. UR's own clients do the same: RTDE_Python_Client_Library@647788c rtde/rtde.py:274-275 logs an
    unknown command and goes on, rtde.py:443-451 has no branch for another level, and its struct.unpack_from
    leaves trailing bytes unread (rtde/serialize.py:85-94, 211); Universal_Robots_Client_Library@c5d1e26c
    src/rtde/rtde_parser.cpp:149-154 logs a package "not parsed completely" and skips it."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._lock = threading.Lock()
        self.count = 0
        self._last_warning_s = -math.inf

    def skip(self, where: str, kind: int, error: RTDEProtocolError) -> None:
        now = time.monotonic()
        with self._lock:
            self.count += 1
            count = self.count
            warn = now - self._last_warning_s >= SKIP_LOG_PERIOD_S
            if warn:
                self._last_warning_s = now
        name = chr(kind) if 32 <= kind < 127 else "?"
        self._log.log(logging.WARNING if warn else logging.DEBUG, "%s: package type %d (%r) skipped: %s (%d skipped "
                      "so far)", where, kind, name, error, count)


class RTDEConnection:
    """One RTDE session, set up: the socket, the protocol version, both recipes and the controller's version.

    ``pending``: frames (type, payload) that arrived with the last set-up reply, read before the socket."""

    def __init__(self, sock: socket.socket, version: int, controller: ControllerVersion, outputs: Recipe,
                 inputs: Recipe, reader: PacketReader, pending: list[tuple[int, bytes]], skips: PackageSkips) -> None:
        self.sock = sock
        self.version = version
        self.controller = controller
        self.outputs = outputs
        self.inputs = inputs
        self.reader = reader
        self.pending = pending
        self.skips = skips

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)
        with contextlib.suppress(OSError):
            self.sock.close()


def connect(host: str, port: int, *, outputs: tuple[str, ...], inputs: tuple[str, ...], frequency_hz: float,
            timeout_s: float, log: logging.Logger, skips: PackageSkips | None = None) -> RTDEConnection:
    """Connect and set up both recipes, then start; a refusal is a :class:`DriverError` that says why."""
    where = f"UR controller at {host}:{port}"
    skips = skips if skips is not None else PackageSkips(log)
    try:
        sock = socket.create_connection((host, port), timeout=timeout_s)
    except OSError as error:
        raise UnreachableError(f"{where}: cannot connect ({error})") from None
    try:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        session = _Handshake(sock, where, log, skips)
        version = session.negotiate()
        controller = session.ask(GetControllerVersion(), ControllerVersion)
        _check_rate(where, frequency_hz, controller)
        out_reply = session.ask(SetupOutputs(outputs, frequency_hz if version == 2 else None), SetupOutputsReply)
        in_reply = session.ask(SetupInputs(inputs), SetupInputsReply)
        try:
            out_recipe = Recipe.from_reply(outputs, out_reply)
        except RTDEProtocolError as error:
            raise DriverError(f"{where}: output recipe refused: {error} (NOT_FOUND: the controller has no such "
                              f"field; check its software version {_version(controller)})") from None
        try:
            in_recipe = Recipe.from_reply(inputs, in_reply)
        except RTDEProtocolError as error:
            raise DriverError(f"{where}: input recipe refused: {error} (IN_USE: another RTDE client or a fieldbus "
                              "writes these registers; NOT_FOUND: no such field)") from None
        if not session.ask(Start(), StartReply).accepted:
            raise DriverError(f"{where}: refused to start the data synchronisation")
    except BaseException:
        with contextlib.suppress(OSError):
            sock.close()
        raise
    sock.settimeout(RECV_TIMEOUT_S)
    log.info("%s: RTDE protocol %d, controller %s, outputs at %.0f Hz", where, version, _version(controller),
             frequency_hz)
    return RTDEConnection(sock, version, controller, out_recipe, in_recipe, session.reader, session.pending, skips)


_REPLY_KINDS: dict[type, PackageType] = {
    ProtocolVersionReply: PackageType.REQUEST_PROTOCOL_VERSION,
    ControllerVersion: PackageType.GET_URCONTROL_VERSION,
    SetupOutputsReply: PackageType.CONTROL_PACKAGE_SETUP_OUTPUTS,
    SetupInputsReply: PackageType.CONTROL_PACKAGE_SETUP_INPUTS,
    StartReply: PackageType.CONTROL_PACKAGE_START,
    DataPackage: PackageType.DATA_PACKAGE,
}
"""The package type each awaited reply comes as: a malformed one of that type is a refusal, any other skipped."""


class _Handshake:
    """Request/reply during set-up; text messages in between are logged, data packages kept for later, packages
    not understood skipped (:class:`PackageSkips`)."""

    def __init__(self, sock: socket.socket, where: str, log: logging.Logger, skips: PackageSkips) -> None:
        self.sock = sock
        self.where = where
        self.log = log
        self.skips = skips
        self.version = 1
        self.reader = PacketReader()
        self.pending: list[tuple[int, bytes]] = []
        self.frames: deque[tuple[int, bytes]] = deque()

    def negotiate(self) -> int:
        """Protocol version 2, else 1 (set on the session and returned); neither is a :class:`DriverError`."""
        for version in (2, 1):
            if self.ask(RequestProtocolVersion(version), ProtocolVersionReply, version=1).accepted:
                self.version = version
                return version
        raise DriverError(f"{self.where}: refuses RTDE protocol versions 2 and 1")

    def ask(self, request: Packet | None, reply_type: type[P], *, version: int | None = None) -> P:
        """Send ``request`` (None: nothing) and wait for the first packet of ``reply_type``."""
        v = self.version if version is None else version
        try:
            if request is not None:
                self.sock.sendall(encode(request, v))
            while True:
                while not self.frames:
                    chunk = self.sock.recv(65536)
                    if not chunk:
                        raise UnreachableError(f"{self.where}: closed the connection during set-up")
                    self.frames.extend(self.reader.feed(chunk))
                kind, payload = self.frames.popleft()
                if kind == PackageType.DATA_PACKAGE and reply_type is not DataPackage:
                    self.pending.append((kind, payload))  # read by the receive thread, with the recipe
                    continue
                try:
                    packet = decode_payload(kind, payload, Sender.CONTROLLER, v)
                except RTDEProtocolError as error:
                    if kind == _REPLY_KINDS.get(reply_type):
                        raise
                    self.skips.skip(self.where, kind, error)
                    continue
                if isinstance(packet, reply_type):
                    self.pending.extend(self.frames)
                    self.frames.clear()
                    return packet
                if isinstance(packet, TextMessage):
                    self.log.log(_log_level(packet.level), "%s says: %s", self.where, packet.message)
                    if packet.level <= MessageLevel.ERROR:
                        raise DriverError(f"{self.where}: {packet.message}")
                else:
                    raise DriverError(f"{self.where}: expected {reply_type.__name__}, got {type(packet).__name__}")
        except TimeoutError:
            raise UnreachableError(f"{self.where}: no {reply_type.__name__} within the connect timeout") from None
        except RTDEProtocolError as error:
            raise DriverError(f"{self.where}: {error}") from None
        except OSError as error:
            raise UnreachableError(f"{self.where}: {error}") from None


PROBE_FIELDS = ("timestamp", "robot_mode", "safety_mode", "runtime_state")
"""What :func:`probe` reads once over RTDE."""


def probe(config: UR10Config) -> list[str]:
    """``htmpc-stack check``: what the UR controller says about itself, over the Dashboard (if ``use_dashboard``)
    and RTDE (an output recipe only: no input registers are taken, so it works beside a running driver).
    Nothing is commanded. An unreachable or refusing controller raises :class:`DriverError`."""
    c, log = RTDESettings.of(config), logging.getLogger(__name__)
    lines = []
    if c.use_dashboard:
        with DashboardClient(c.host, c.dashboard_port, timeout_s=c.connect_timeout_s) as dashboard:
            program = dashboard.program_state()
            lines.append(f"Dashboard {c.host}:{c.dashboard_port}: {dashboard.ask('PolyscopeVersion')}, robot mode "
                         f"{dashboard.robot_mode()}, safety {dashboard.safety_status()}, program {program.state} "
                         f"{program.program}".rstrip())
    where = f"UR controller at {c.host}:{c.rtde_port}"
    try:
        sock = socket.create_connection((c.host, c.rtde_port), timeout=c.connect_timeout_s)
    except OSError as error:
        raise UnreachableError(f"{where}: cannot connect ({error})") from None
    with sock:
        session = _Handshake(sock, where, log, PackageSkips(log))
        version = session.negotiate()
        controller = session.ask(GetControllerVersion(), ControllerVersion)
        _check_rate(where, c.rtde_rate_hz, controller)
        reply = session.ask(SetupOutputs(PROBE_FIELDS, c.rtde_rate_hz if version == 2 else None), SetupOutputsReply)
        try:
            recipe = Recipe.from_reply(PROBE_FIELDS, reply)
        except RTDEProtocolError as error:
            raise DriverError(f"{where}: output recipe refused: {error}") from None
        if not session.ask(Start(), StartReply).accepted:
            raise DriverError(f"{where}: refused to start the data synchronisation")
        frame = next((f for f in session.pending if f[0] == PackageType.DATA_PACKAGE), None)
        package = decode_payload(*frame, Sender.CONTROLLER, version) if frame is not None else None
        values = recipe.unpack(package if isinstance(package, DataPackage) else session.ask(None, DataPackage))
    modes = _not_ready(int(_scalar(values["robot_mode"])), int(_scalar(values["safety_mode"])),
                       int(_scalar(values["runtime_state"])))
    runtime = int(_scalar(values["runtime_state"]))
    if modes is None:
        state = "ready, the program plays"
    elif modes.startswith("program") and c.program == "send":
        state = f"ready for the driver's program ({RUNTIME_NAMES.get(runtime, runtime)} now)"
    else:
        state = f"not ready: {modes}"
    lines.append(f"RTDE {c.host}:{c.rtde_port}: protocol {version}, controller {_version(controller)}, {state}")
    return lines


def _version(v: ControllerVersion) -> str:
    return f"{v.major}.{v.minor}.{v.bugfix}.{v.build}"


def _log_level(level: MessageLevel) -> int:
    return {MessageLevel.EXCEPTION: logging.ERROR, MessageLevel.ERROR: logging.ERROR,
            MessageLevel.WARNING: logging.WARNING}.get(level, logging.INFO)


def send_script(host: str, port: int, program: str, timeout_s: float) -> None:
    """Send a URScript program on the secondary interface; the controller runs it in place of the current one."""
    with socket.create_connection((host, port), timeout=timeout_s) as sock:
        sock.sendall(program.encode("utf-8"))
        with contextlib.suppress(OSError):
            sock.shutdown(socket.SHUT_WR)


class RTDEArmBackend(ArmBackend):
    """The UR10 on a UR controller over RTDE; see the module docstring. Readings are announced as they arrive."""

    announces_readings = True
    Settings = RTDESettings

    @classmethod
    def probe(cls, config: UR10Config) -> list[str]:
        return probe(config)

    def __init__(self, node: Node, config: UR10Config) -> None:
        self._log = node.log
        self._config = RTDESettings.of(config)
        reg = self._config.register
        self.speed_fields = tuple(f"input_double_register_{reg + i}" for i in range(6))
        self.accel_field = f"input_double_register_{reg + 6}"
        self.counter_field = f"input_int_register_{reg}"
        self.echo_field = f"output_int_register_{reg}"
        self.output_fields = (*OUTPUT_FIELDS, self.echo_field)
        self.input_fields = (*self.speed_fields, self.accel_field, self.counter_field)
        self.clock = ClockMapping(max(1, round(CLOCK_WINDOW_S * self._config.rtde_rate_hz)))
        self._lock = threading.Lock()  # the connection, the counter and the command state
        self._stop = threading.Event()
        self._counter = 0
        self._commanding = False
        self._may_start = True  # False after a fault unless resume_after_fault
        self._fault: str | None = None
        self._fault_words: list[str] = []  # error texts the robot sent since the fault
        self._fault_state: str | None = None  # why the robot is not ready now, while faulted
        self._script_sent_s: float | None = None
        self._echo_ok_s = 0.0  # when the program's echo last moved or matched the counter [s, monotonic]
        self._last_echo: int | None = None
        self.echo: int | None = None
        """The counter the program last acted on (its watchdog echo); None before the first package."""
        self.sent_packages = 0
        self._skips = PackageSkips(self._log)
        self._last_clock_report_s = time.monotonic()
        self._conn: RTDEConnection | None = self._start_up()  # the first connection: a refusal stops the start
        self._thread = threading.Thread(target=self._run, name="ur10-rtde-receive", daemon=True)
        self._thread.start()

    # -- the driver's interface ------------------------------------------------------------------------------

    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        """Write the joint speeds [rad/s] with the next counter value; nothing while not commanding (fault)."""
        with self._lock:
            conn = self._conn
            if conn is None or not self._commanding:
                return
            self._counter = (self._counter + 1) & 0x7FFFFFFF
            values: dict[str, Value] = {name: float(v) for name, v in zip(self.speed_fields, velocity, strict=True)}
            values[self.accel_field] = SPEEDJ_ACCEL_RAD_S2
            values[self.counter_field] = self._counter
            data = encode(conn.inputs.pack(values), conn.version)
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
            if self._fault is None:
                return None
            parts = [self._fault]
            if self._fault_state is not None and self._fault_state not in self._fault:
                parts.append(f"robot state: {self._fault_state}")
            parts += [f"robot: {w}" for w in self._fault_words if w not in self._fault]
            return "; ".join(parts)

    @property
    def skipped_packages(self) -> int:
        """Packages received but not understood and skipped (:class:`PackageSkips`), over every connection."""
        return self._skips.count

    @property
    def protocol_version(self) -> int | None:
        """The RTDE protocol version of the current connection (None while disconnected)."""
        with self._lock:
            return self._conn.version if self._conn is not None else None

    @property
    def commanding(self) -> bool:
        with self._lock:
            return self._commanding

    @property
    def executing(self) -> bool:
        """Sends reach the arm only while commanding (see :class:`VelocityBackend`)."""
        return self.commanding

    @property
    def counter(self) -> int:
        with self._lock:
            return self._counter

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        with self._lock:
            conn, self._conn = self._conn, None
            self._commanding = False
        if conn is not None:
            conn.close()

    # -- start-up --------------------------------------------------------------------------------------------

    def _start_up(self) -> RTDEConnection:
        """The Dashboard's look at the robot (and its power-up if allowed), then the RTDE session."""
        c = self._config
        deadline = time.monotonic() + c.startup_timeout_s
        if c.use_dashboard:
            dashboard = self._until_reachable(
                deadline, f"the UR Dashboard at {c.host}:{c.dashboard_port}",
                lambda: DashboardClient(c.host, c.dashboard_port, timeout_s=c.connect_timeout_s))
            try:
                self._prepare_robot(dashboard, deadline)
            finally:
                dashboard.close()
        return self._until_reachable(deadline, f"the UR controller's RTDE at {c.host}:{c.rtde_port}", self._connect)

    def _until_reachable(self, deadline: float, what: str, attempt: Callable[[], P]) -> P:
        """``attempt()`` again every ``reconnect_period_s`` while the device does not answer, until ``deadline``."""
        c = self._config
        count = 0
        while True:
            count += 1
            try:
                return attempt()
            except (UnreachableError, OSError) as error:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    raise DeviceError(f"{what} not reachable within startup_timeout_s {c.startup_timeout_s:g} s "
                                      f"({count} attempts): {error}") from None
                self._log.warning("start-up: %s not reachable (attempt %d): %s; trying again in %.1f s", what,
                                  count, error, min(c.reconnect_period_s, left))
                time.sleep(min(c.reconnect_period_s, left))

    def _prepare_robot(self, dashboard: DashboardClient, deadline: float) -> None:
        """Log the robot's state; with ``auto_power_on`` power the arm up to RUNNING, else say what to do.

        An e-Series (PolyScope 5.6 and later) is asked whether its pendant is in Remote Control: in Local mode
        the controller ignores URScript on 30002 and the Dashboard refuses power on, brake release and play, so
        the driver does not try them and says so on its status (a fault until it commands)."""
        c = self._config
        try:
            mode, safety, program = dashboard.robot_mode(), dashboard.safety_status(), dashboard.program_state()
            self._log.info("UR Dashboard: robot mode %s, safety status %s, program %s%s", mode, safety,
                           program.state, f" ({program.program})" if program.program else "")
            if self._in_local_mode(dashboard, mode):
                return
            if c.program == "running" and not program.playing:
                self._log.warning("program: running, but the pendant's program is %s: load and play the program "
                                  "with htmpc_speedj on the pendant; the driver waits for it", program.state)
            if mode == "RUNNING":
                if safety not in SAFETY_OK:
                    self._log.warning("safety status %s: clear it on the pendant (the driver never unlocks a "
                                      "protective stop or closes a popup itself); the driver waits", safety)
                return
            if safety not in SAFETY_OK:
                self._log.warning("the arm is %s with safety status %s: clear the stop on the pendant, then power "
                                  "the arm on and release its brakes (the driver never unlocks a protective stop "
                                  "or closes a popup itself); the driver waits and commands once the robot is "
                                  "RUNNING", mode, safety)
                return
            if not c.auto_power_on:
                self._log.warning("the arm is %s: power it on and release its brakes on the pendant (or set "
                                  "auto_power_on: true); the driver waits and commands once the robot is RUNNING",
                                  mode)
                return
            self._power_up(dashboard, mode, deadline)
        except DriverError as error:  # no reply, or a reply saying no: the robot did not start
            raise DeviceError(f"start-up over the Dashboard failed: {error}") from None

    def _in_local_mode(self, dashboard: DashboardClient, mode: str) -> bool:
        """True if the pendant is in Local mode and the driver needs Remote Control (logged, and the fault set)."""
        c = self._config
        try:
            version = dashboard.polyscope_version()
        except DriverError as error:  # PolyScope has it since 1.8: a server that is not quite PolyScope
            self._log.warning("cannot tell the PolyScope version (%s): Remote Control not checked", error)
            return False
        if version[0] < 5:
            return False  # a CB3: no Local/Remote mode
        if version[:2] < REMOTE_CONTROL_QUERY_SINCE:
            self._log.warning("PolyScope %s cannot be asked for Remote Control (from 5.6): if the pendant is in Local "
                              "mode, the program will not run", ".".join(map(str, version)))
            return False
        remote = dashboard.remote_control()
        self._log.info("UR Dashboard: PolyScope %s, %s", ".".join(map(str, version)),
                       {True: "Remote Control", False: "Local mode", None: "no Remote Control query"}[remote])
        if remote is not False:
            return False
        refused = []
        if c.program == "send":
            refused.append("the program sent on 30002 (program: send)")
        if c.auto_power_on and mode != "RUNNING":
            refused.append("power on and brake release (auto_power_on)")
        if not refused:
            return False  # program: running, played on the pendant: Local mode is fine
        why = (f"the pendant is in Local mode: the controller refuses {' and '.join(refused)}; switch it to Remote "
               "Control on the pendant (the toggle at its top right; enabled under Settings > System > Remote "
               "Control); the driver waits and commands once the program plays")
        self._log.error(why)
        with self._lock:
            self._fault = why
        return True

    def _power_up(self, dashboard: DashboardClient, mode: str, deadline: float) -> None:
        """Power on and release the brakes as the robot mode asks, until RUNNING or ``deadline``."""
        start = time.monotonic()
        acted: set[str] = set()
        last = ""
        while True:
            if mode != last:
                self._log.info("start-up: robot mode %s", mode)
                last = mode
            if mode == "RUNNING":
                self._log.warning("the arm is powered on, brakes released (%.1f s)", time.monotonic() - start)
                return
            if mode == "POWER_OFF" and mode not in acted:
                self._log.warning("auto_power_on: powering the arm on")
                dashboard.power_on()
                acted.add(mode)
            elif mode == "IDLE" and mode not in acted:
                self._log.warning("auto_power_on: releasing the brakes")
                dashboard.brake_release()
                acted.add(mode)
            elif mode not in WAIT_MODES and mode not in ("POWER_OFF", "IDLE"):
                self._log.warning("the arm is %s: the driver does not power it on from there; resolve it on the "
                                  "pendant; the driver waits and commands once the robot is RUNNING", mode)
                return
            if time.monotonic() > deadline:
                raise DeviceError(f"auto_power_on: the arm is not RUNNING within startup_timeout_s "
                                  f"{self._config.startup_timeout_s:g} s (robot mode {mode}, safety status "
                                  f"{dashboard.safety_status()}): check the pendant")
            time.sleep(DASHBOARD_POLL_S)
            mode = dashboard.robot_mode()

    # -- connection ------------------------------------------------------------------------------------------

    def _connect(self) -> RTDEConnection:
        c = self._config
        conn = connect(c.host, c.rtde_port, outputs=self.output_fields, inputs=self.input_fields,
                       frequency_hz=c.rtde_rate_hz, timeout_s=c.connect_timeout_s, log=self._log, skips=self._skips)
        self.clock.reset()  # the controller may have rebooted: its clock starts again
        self._write_zero(conn)
        return conn

    def _write_zero(self, conn: RTDEConnection) -> None:
        """Zero speeds and the current counter: the registers never hold a stale command for a new program."""
        values: dict[str, Value] = dict.fromkeys(self.speed_fields, 0.0)
        values[self.accel_field] = SPEEDJ_ACCEL_RAD_S2
        values[self.counter_field] = self._counter
        conn.sock.sendall(encode(conn.inputs.pack(values), conn.version))

    def _run(self) -> None:
        while not self._stop.is_set():
            conn = self._conn
            if conn is None:
                self._reconnect()
                continue
            frames, conn.pending = conn.pending, []
            if not frames:
                try:
                    chunk = conn.sock.recv(65536)
                except TimeoutError:
                    continue
                except OSError as error:
                    self._lost(conn, str(error))
                    continue
                if not chunk:
                    self._lost(conn, "closed by the controller")
                    continue
                try:
                    frames = conn.reader.feed(chunk)
                except RTDEProtocolError as error:  # a size field out of range: the stream has lost its framing
                    self._lost(conn, f"protocol error: {error}")
                    continue
            try:
                for kind, payload in frames:
                    self._frame(conn, kind, payload)
            except Exception:  # the thread lives on; the connection is dropped and made again
                self._log.exception("RTDE receive failed")
                self._lost(conn, "receive failed")

    def _frame(self, conn: RTDEConnection, kind: int, payload: bytes) -> None:
        """One package: handled, or skipped if it cannot be read (:class:`PackageSkips`)."""
        try:
            self._handle(conn, decode_payload(kind, payload, Sender.CONTROLLER, conn.version))
        except RTDEProtocolError as error:
            conn.skips.skip(f"UR controller at {self._config.host}:{self._config.rtde_port}", kind, error)

    def _reconnect(self) -> None:
        if self._stop.wait(self._config.reconnect_period_s):
            return
        try:
            conn = self._connect()
        except (DriverError, OSError) as error:
            self._log.debug("reconnect failed: %s", error)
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
        self._set_fault(f"connection to the UR controller lost ({why})")

    # -- packets ---------------------------------------------------------------------------------------------

    def _handle(self, conn: RTDEConnection, packet: Packet) -> None:
        if isinstance(packet, DataPackage):
            self._on_data(conn, conn.outputs.unpack(packet), time.time_ns())
        elif isinstance(packet, TextMessage):
            self._on_text(packet)

    def _on_text(self, message: TextMessage) -> None:
        self._log.log(_log_level(message.level), "UR controller says (%s): %s", message.source or "RTDE",
                      message.message)
        if message.level > MessageLevel.ERROR:
            return
        with self._lock:
            self._fault_words = [*self._fault_words[-3:], message.message]
        self._set_fault(message.message)

    def _on_data(self, conn: RTDEConnection, values: dict[str, Value], arrival_ns: int) -> None:
        stamp_ns = self.clock.stamp(round(_scalar(values["timestamp"]) * 1e9), arrival_ns)
        self.echo = int(_scalar(values[self.echo_field]))
        robot_mode = int(_scalar(values["robot_mode"]))
        safety_mode = int(_scalar(values["safety_mode"]))
        runtime = int(_scalar(values["runtime_state"]))
        problem = _not_ready(robot_mode, safety_mode, runtime)
        now_s = time.monotonic()
        with self._lock:
            if self.echo == self._counter or self.echo != self._last_echo:  # caught up, or following a period late
                self._echo_ok_s = now_s
            self._last_echo = self.echo
            if problem is None and self._commanding and now_s - self._echo_ok_s > self._config.echo_timeout_s:
                problem = (f"the program does not echo the command counter on {self.echo_field} "
                           f"(echo {self.echo}, sent {self._counter}): htmpc_speedj is not running")
        ready = _not_ready(robot_mode, safety_mode, RUNTIME_PLAYING) is None  # the program aside
        with self._lock:
            commanding, may_start, sent_s = self._commanding, self._may_start, self._script_sent_s
            self._fault_state = problem
        if commanding and problem is not None:
            self._set_fault(problem)
        elif not commanding and may_start and ready:
            if self._config.program == "send" and (
                    sent_s is None or (problem is not None and time.monotonic() - sent_s > SCRIPT_RETRY_S)):
                self._send_program(conn)
            elif problem is None:
                self._start_commanding()
        self._report_clock()
        self.announce(ArmReading(stamp_ns=stamp_ns, q=_vector(values["actual_q"]), qd=_vector(values["actual_qd"])))

    def _start_commanding(self) -> None:
        with self._lock:
            self._commanding = True
            self._echo_ok_s = time.monotonic()
            was = self._fault
            self._fault = None
            self._fault_words = []
            self._fault_state = None
        self._log.warning("commanding the UR10%s", f" again after: {was}" if was else "")

    def _send_program(self, conn: RTDEConnection) -> None:
        now = time.monotonic()
        c = self._config
        program = speedj_program(speed_register=c.register, counter_register=c.register,
                                 watchdog_s=c.program_watchdog_s, stop_accel_rad_s2=STOP_ACCEL_RAD_S2,
                                 backstop_s=c.controller_watchdog_s)
        self._script_sent_s = now
        try:
            with self._lock:
                self._write_zero(conn)
            send_script(c.host, c.secondary_port, program, c.connect_timeout_s)
        except OSError as error:
            self._log.error("cannot send the URScript program to %s:%d: %s", c.host, c.secondary_port, error)
            return
        self._log.info("sent the URScript program htmpc_speedj to %s:%d", c.host, c.secondary_port)

    def _set_fault(self, why: str) -> None:
        with self._lock:
            was_commanding = self._commanding
            self._commanding = False
            if self._fault is None or was_commanding:
                self._fault = why
            if was_commanding:
                self._may_start = self._config.resume_after_fault
                self._script_sent_s = None
        if was_commanding:
            self._log.error("UR10 stopped commanding: %s", why)

    def _report_clock(self) -> None:
        now = time.monotonic()
        if now - self._last_clock_report_s < CLOCK_REPORT_S:
            return
        self._last_clock_report_s = now
        offset, jitter = self.clock.offset_ns, self.clock.jitter_ns
        if offset is not None and jitter is not None:
            self._log.info("controller clock: offset %.3f ms, jitter %.3f ms over %.0f s",
                           offset / 1e6, jitter / 1e6, CLOCK_WINDOW_S)


def _not_ready(robot_mode: int, safety_mode: int, runtime: int) -> str | None:
    """Why the robot cannot execute commands now, in its own state names; None if it can."""
    if safety_mode not in SAFETY_MODES_OK:
        return f"safety mode {safety_mode_name(safety_mode)}"
    if robot_mode != ROBOT_MODE_RUNNING:
        return f"robot mode {ROBOT_MODE_NAMES.get(robot_mode, robot_mode)}"
    if runtime != RUNTIME_PLAYING:
        return f"program {RUNTIME_NAMES.get(runtime, runtime)}"
    return None


def _scalar(value: Value) -> float:
    if isinstance(value, tuple):
        raise RTDEProtocolError(f"expected a scalar field, got {value!r}")
    return float(value)


def _vector(value: Value) -> tuple[float, ...]:
    if not isinstance(value, tuple):
        raise RTDEProtocolError(f"expected a vector field, got {value!r}")
    return tuple(float(v) for v in value)
