"""Settings of the UR10's ``rtde`` backend (``processes.ur10.settings.rtde`` of a profile)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from htmpc_stack.registry import BackendSettings
from stackbase.checks import Boolean, Choice, Integer, Number, Text, number
from stackbase.errors import SettingError
from stackbase.settings import Settings, setting

PROGRAM_MODES = ("send", "running")
"""``program``: the driver sends its URScript program on the secondary interface, or it already runs."""

FIRST_EXTERNAL_REGISTER = 24
LAST_EXTERNAL_REGISTER = 47
"""The RTDE input/output registers reserved for external clients (the rest belong to fieldbuses)."""

REGISTERS_USED = 7
"""Input double registers the ``rtde`` backend writes from ``register``: six joint speeds and the acceleration."""

PORT = Integer(lo=1, hi=65535)
POSITIVE_S = Number(lo=0.0, lo_open=True, unit="s")


@dataclass(frozen=True, kw_only=True)
class RTDESettings(BackendSettings, Settings):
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

    host: str = setting(Text(pattern=r"\S+", what="without spaces (a host name or IP address)"), "127.0.0.1",
                        "the UR controller's address")
    rtde_port: int = setting(PORT, 30004, "RTDE port")
    secondary_port: int = setting(PORT, 30002, "the secondary interface's port, where URScript is sent")
    program: str = setting(Choice(PROGRAM_MODES), "send", "send: the driver sends its URScript program; running: it "
                           "already runs on the pendant")
    program_watchdog_s: float = setting(Number(lo=0.0, hi=10.0, lo_open=True, unit="s"), 0.1,
                                        "the program stops the arm when the command counter stalls this long (at "
                                        "least two driver periods)")
    rtde_rate_hz: float = setting(Number(lo=1.0, hi=500.0, unit="Hz"), 125.0,
                                  "the controller's output rate (at most 125 on a CB3, 500 on an e-Series)")
    register: int = setting(Integer(lo=FIRST_EXTERNAL_REGISTER, hi=LAST_EXTERNAL_REGISTER - REGISTERS_USED + 1),
                            FIRST_EXTERNAL_REGISTER, "first input register of the recipe (external clients' 24-47)")
    resume_after_fault: bool = setting(Boolean(), False, "after a fault, command again once the robot is ready")
    connect_timeout_s: float = setting(POSITIVE_S, 2.0, "TCP connect and handshake timeout (each Dashboard reply's)")
    reconnect_period_s: float = setting(POSITIVE_S, 1.0, "time between reconnection attempts, at start-up too")
    echo_timeout_s: float = setting(Number(lo=0.0, hi=60.0, unit="s"), 1.0,
                                    "the program's counter echo must move this often while commanding (at least "
                                    "program_watchdog_s)")
    controller_watchdog_s: float = setting(Number(lo=0.0, hi=60.0, unit="s"), 1.0,
                                           "the controller's RTDE watchdog on the counter (at least twice "
                                           "program_watchdog_s)")
    dashboard_port: int = setting(PORT, 29999, "the Dashboard server's port")
    use_dashboard: bool = setting(Boolean(), True, "at start, read and log the robot's state over the Dashboard")
    auto_power_on: bool = setting(Boolean(), False, "at start, power the arm on and release its brakes over the "
                                  "Dashboard (needs use_dashboard)")
    startup_timeout_s: float = setting(POSITIVE_S, 30.0, "how long the start may take, else a DeviceError")

    def _check(self) -> None:
        number("echo_timeout_s", self.echo_timeout_s, lo=self.program_watchdog_s, hi=60.0, unit="s")
        number("controller_watchdog_s", self.controller_watchdog_s, lo=2.0 * self.program_watchdog_s, hi=60.0,
               unit="s")
        if self.auto_power_on and not self.use_dashboard:
            raise SettingError("auto_power_on", "true: needs use_dashboard: true (the arm is powered on over the "
                                                "Dashboard)")

    def check_with(self, config: Any) -> None:
        """``program_watchdog_s`` at least two of the driver's periods (``config.rate_hz``)."""
        number("program_watchdog_s", self.program_watchdog_s, lo=2.0 / config.rate_hz, hi=10.0, unit="s")
