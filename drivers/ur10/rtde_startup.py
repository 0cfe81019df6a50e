"""The start-up of the UR10's ``rtde`` backend over the Dashboard server: what the robot is doing, and with
``auto_power_on`` its power-up; time read from a :class:`~htmpc_stack.runtime.clock.Clock` (tested on a fake one).

The Dashboard is asked for the robot mode, safety status and program state (logged); with ``auto_power_on`` a
powered-off or idle arm is powered on and its brakes released, and the start waits for RUNNING; without it, an
arm that is not running is left as it is, with a warning saying what to do on the pendant. A protective stop or
a safety popup is never cleared. An e-Series pendant in Local mode is a fault (:meth:`RobotStartup.prepare`
returns it) when the driver needs Remote Control.
"""

from __future__ import annotations

import logging

from drivers.device_link import Deadline, Wait
from drivers.errors import DriverError
from drivers.ur10.dashboard import REMOTE_CONTROL_QUERY_SINCE, SAFETY_OK, DashboardClient
from drivers.ur10.rtde_settings import RTDESettings
from htmpc_stack.runtime.clock import Clock
from stackbase.errors import DeviceError

DASHBOARD_POLL_S = 0.1
"""How often the start-up asks the Dashboard for the robot mode while the arm powers up [s]."""
WAIT_MODES = ("NO_CONTROLLER", "DISCONNECTED", "BOOTING", "POWER_ON")
"""Robot modes the arm passes through on its own while it boots or powers up: ``auto_power_on`` waits them out."""


class RobotStartup:
    """The Dashboard's look at the robot (and its power-up if allowed) for settings ``settings``."""

    def __init__(self, settings: RTDESettings, log: logging.Logger, clock: Clock, wait: Wait) -> None:
        self._config = settings
        self._log = log
        self._clock = clock
        self._wait = wait

    def prepare(self, dashboard: DashboardClient, deadline: Deadline) -> str | None:
        """Log the robot's state; with ``auto_power_on`` power the arm up to RUNNING, else say what to do.

        An e-Series (PolyScope 5.6 and later) is asked whether its pendant is in Remote Control: in Local mode
        the controller ignores URScript on 30002 and the Dashboard refuses power on, brake release and play, so
        the driver does not try them and says so on its status (a fault until it commands: returned)."""
        c = self._config
        try:
            mode, safety, program = dashboard.robot_mode(), dashboard.safety_status(), dashboard.program_state()
            self._log.info("UR Dashboard: robot mode %s, safety status %s, program %s%s", mode, safety,
                           program.state, f" ({program.program})" if program.program else "")
            local = self._local_mode(dashboard, mode)
            if local is not None:
                return local
            if c.program == "running" and not program.playing:
                self._log.warning("program: running, but the pendant's program is %s: load and play the program "
                                  "with htmpc_speedj on the pendant; the driver waits for it", program.state)
            if mode == "RUNNING":
                if safety not in SAFETY_OK:
                    self._log.warning("safety status %s: clear it on the pendant (the driver never unlocks a "
                                      "protective stop or closes a popup itself); the driver waits", safety)
                return None
            if safety not in SAFETY_OK:
                self._log.warning("the arm is %s with safety status %s: clear the stop on the pendant, then power "
                                  "the arm on and release its brakes (the driver never unlocks a protective stop "
                                  "or closes a popup itself); the driver waits and commands once the robot is "
                                  "RUNNING", mode, safety)
                return None
            if not c.auto_power_on:
                self._log.warning("the arm is %s: power it on and release its brakes on the pendant (or set "
                                  "auto_power_on: true); the driver waits and commands once the robot is RUNNING",
                                  mode)
                return None
            self._power_up(dashboard, mode, deadline)
            return None
        except DriverError as error:  # no reply, or a reply saying no: the robot did not start
            raise DeviceError(f"start-up over the Dashboard failed: {error}") from None

    def _local_mode(self, dashboard: DashboardClient, mode: str) -> str | None:
        """Why the driver cannot command if the pendant is in Local mode and it needs Remote Control (logged)."""
        c = self._config
        try:
            version = dashboard.polyscope_version()
        except DriverError as error:  # PolyScope has it since 1.8: a server that is not quite PolyScope
            self._log.warning("cannot tell the PolyScope version (%s): Remote Control not checked", error)
            return None
        if version[0] < 5:
            return None  # a CB3: no Local/Remote mode
        if version[:2] < REMOTE_CONTROL_QUERY_SINCE:
            self._log.warning("PolyScope %s cannot be asked for Remote Control (from 5.6): if the pendant is in Local "
                              "mode, the program will not run", ".".join(map(str, version)))
            return None
        remote = dashboard.remote_control()
        self._log.info("UR Dashboard: PolyScope %s, %s", ".".join(map(str, version)),
                       {True: "Remote Control", False: "Local mode", None: "no Remote Control query"}[remote])
        if remote is not False:
            return None
        refused = []
        if c.program == "send":
            refused.append("the program sent on 30002 (program: send)")
        if c.auto_power_on and mode != "RUNNING":
            refused.append("power on and brake release (auto_power_on)")
        if not refused:
            return None  # program: running, played on the pendant: Local mode is fine
        why = (f"the pendant is in Local mode: the controller refuses {' and '.join(refused)}; switch it to Remote "
               "Control on the pendant (the toggle at its top right; enabled under Settings > System > Remote "
               "Control); the driver waits and commands once the program plays")
        self._log.error(why)
        return why

    def _power_up(self, dashboard: DashboardClient, mode: str, deadline: Deadline) -> None:
        """Power on and release the brakes as the robot mode asks, until RUNNING or ``deadline``."""
        start = self._clock.monotonic_s()
        acted: set[str] = set()
        last = ""
        while True:
            if mode != last:
                self._log.info("start-up: robot mode %s", mode)
                last = mode
            if mode == "RUNNING":
                self._log.warning("the arm is powered on, brakes released (%.1f s)", self._clock.monotonic_s() - start)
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
            if deadline.passed(self._clock.monotonic_s()):
                raise DeviceError(f"auto_power_on: the arm is not RUNNING within startup_timeout_s "
                                  f"{deadline.timeout_s:g} s (robot mode {mode}, safety status "
                                  f"{dashboard.safety_status()}): check the pendant")
            if self._wait(DASHBOARD_POLL_S):
                raise DeviceError("auto_power_on: stopped during the start-up")
            mode = dashboard.robot_mode()
