"""Settings of the UR10's ``rtde`` backend (``processes.ur10.settings.rtde`` of a profile)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from htmpc_stack.registry import BackendSettings
from stackbase.checks import boolean, choice, integer, number, positive
from stackbase.errors import ConfigError

PROGRAM_MODES = ("send", "running")
"""``program``: the driver sends its URScript program on the secondary interface, or it already runs."""

FIRST_EXTERNAL_REGISTER = 24
LAST_EXTERNAL_REGISTER = 47
"""The RTDE input/output registers reserved for external clients (the rest belong to fieldbuses)."""

REGISTERS_USED = 7
"""Input double registers the ``rtde`` backend writes from ``register``: six joint speeds and the acceleration."""


@dataclass(frozen=True, kw_only=True)
class RTDESettings(BackendSettings):
    """The ``rtde`` backend's settings: ``settings: {backend: rtde, rtde: {host: 192.168.1.10}}``.

    host: the UR controller's address. rtde_port: RTDE (30004). secondary_port: the secondary interface,
    where URScript is sent (30002). program: ``send`` (the driver sends its URScript program on start and
    again when it resumes after a fault) or ``running`` (the program is already running on the pendant).
    program_watchdog_s: the program stops the arm (``stopj``) when the command counter has not changed for
    this long [s]; at least two driver periods. rtde_rate_hz: the controller's output rate [Hz] (at most 125 on
    a CB3, 500 on an e-Series: a higher rate fails the start once the controller has said its version).
    register: first input register of the recipe (double registers ``register`` .. ``register + 6``: six
    joint speeds and the acceleration; int register ``register``: the counter; output int register
    ``register``: the program's echo of it); within the external clients' 24-47.
    resume_after_fault: after a fault (protective or emergency stop, program stopped, connection lost) the
    driver commands again once the robot is ready (running, safety normal, program playing); false: it
    stays stopped until restarted. connect_timeout_s: TCP connect and handshake timeout [s] (also each
    Dashboard reply's); reconnect_period_s: time between reconnection attempts [s], at start-up too.
    echo_timeout_s: while commanding, the program's echo of the command counter must move (or match it)
    within this long [s], else the program playing is not htmpc_speedj (a fault); at least
    ``program_watchdog_s``, as the program itself tolerates a stall that long. controller_watchdog_s: the
    controller's own RTDE watchdog on the counter register (``rtde_set_watchdog``, action stop), set by the
    program at the first command: no input package updating the counter for this long [s] stops the program
    (a backstop behind ``program_watchdog_s``; at least twice it).
    dashboard_port: the Dashboard server (29999). use_dashboard: at start, read and log the robot mode,
    safety status and program state over the Dashboard (it only reads unless ``auto_power_on``); false:
    the Dashboard is not used (the RTDE state alone tells when the robot is ready). auto_power_on (needs
    ``use_dashboard``): at start, a powered-off or idle arm is powered on and its brakes released over the
    Dashboard; false: the driver logs what to do on the pendant and waits for the robot to be running.
    Neither ever unlocks a protective stop or closes a safety popup. startup_timeout_s: how long the start
    may take [s]: the controller answering (RTDE, and the Dashboard if used; retried every
    ``reconnect_period_s``) and, with ``auto_power_on``, the arm reaching RUNNING; past it the driver
    fails to start (:class:`~stackbase.errors.DeviceError`).
    """

    host: str = "127.0.0.1"
    rtde_port: int = 30004
    secondary_port: int = 30002
    program: str = "send"
    program_watchdog_s: float = 0.1
    rtde_rate_hz: float = 125.0
    register: int = FIRST_EXTERNAL_REGISTER
    resume_after_fault: bool = False
    connect_timeout_s: float = 2.0
    reconnect_period_s: float = 1.0
    echo_timeout_s: float = 1.0
    controller_watchdog_s: float = 1.0
    dashboard_port: int = 29999
    use_dashboard: bool = True
    auto_power_on: bool = False
    startup_timeout_s: float = 30.0

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host.strip():
            raise ConfigError(f"host {self.host!r}: expected the controller's address, e.g. '127.0.0.1'")
        integer("rtde_port", self.rtde_port, lo=1, hi=65535)
        integer("secondary_port", self.secondary_port, lo=1, hi=65535)
        choice("program", self.program, PROGRAM_MODES)
        number("program_watchdog_s", self.program_watchdog_s, lo=0.0, hi=10.0, lo_open=True, unit="s")
        number("rtde_rate_hz", self.rtde_rate_hz, lo=1.0, hi=500.0, unit="Hz")
        integer("register", self.register, lo=FIRST_EXTERNAL_REGISTER,
                hi=LAST_EXTERNAL_REGISTER - REGISTERS_USED + 1)
        boolean("resume_after_fault", self.resume_after_fault)
        positive("connect_timeout_s", self.connect_timeout_s, unit="s")
        positive("reconnect_period_s", self.reconnect_period_s, unit="s")
        number("echo_timeout_s", self.echo_timeout_s, lo=self.program_watchdog_s, hi=60.0, unit="s")
        number("controller_watchdog_s", self.controller_watchdog_s, lo=2.0 * self.program_watchdog_s, hi=60.0,
               unit="s")
        integer("dashboard_port", self.dashboard_port, lo=1, hi=65535)
        boolean("use_dashboard", self.use_dashboard)
        boolean("auto_power_on", self.auto_power_on)
        if self.auto_power_on and not self.use_dashboard:
            raise ConfigError("auto_power_on: true needs use_dashboard: true (the arm is powered on over the "
                              "Dashboard)")
        positive("startup_timeout_s", self.startup_timeout_s, unit="s")

    def check_with(self, config: Any) -> None:
        """``program_watchdog_s`` at least two of the driver's periods (``config.rate_hz``)."""
        number("program_watchdog_s", self.program_watchdog_s, lo=2.0 / config.rate_hz, hi=10.0, unit="s")
