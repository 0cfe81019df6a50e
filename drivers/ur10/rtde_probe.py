"""``htmpc-stack check`` for the UR10's ``rtde`` backend: what the UR controller says about itself, over the
Dashboard (if ``use_dashboard``) and RTDE (an output recipe only: no input registers are taken, so it works beside
a running driver). Nothing is commanded."""

from __future__ import annotations

import logging
import socket

from drivers.errors import DriverError, UnreachableError
from drivers.ur10.dashboard import DashboardClient
from drivers.ur10.rtde_logic import not_ready, scalar
from drivers.ur10.rtde_session import Handshake, PackageSkips, check_rate, version_text
from drivers.ur10.rtde_settings import RTDESettings
from drivers.ur10.states import RUNTIME_NAMES
from protocols import rtde
from protocols.rtde.protocol import Value

PROBE_FIELDS = ("timestamp", "robot_mode", "safety_mode", "runtime_state")
"""What :func:`probe` reads once over RTDE."""


def probe(settings: RTDESettings) -> list[str]:
    """One line per interface; an unreachable or refusing controller raises :class:`DriverError`."""
    c = settings
    lines = [_dashboard(c)] if c.use_dashboard else []
    version, controller, values = _rtde_once(c)
    runtime = int(scalar(values["runtime_state"]))
    modes = not_ready(int(scalar(values["robot_mode"])), int(scalar(values["safety_mode"])), runtime)
    if modes is None:
        state = "ready, the program plays"
    elif modes.startswith("program") and c.program == "send":
        state = f"ready for the driver's program ({RUNTIME_NAMES.get(runtime, runtime)} now)"
    else:
        state = f"not ready: {modes}"
    lines.append(f"RTDE {c.host}:{c.rtde_port}: protocol {version}, controller {version_text(controller)}, {state}")
    return lines


def _dashboard(c: RTDESettings) -> str:
    with DashboardClient(c.host, c.dashboard_port, timeout_s=c.connect_timeout_s) as dashboard:
        program = dashboard.program_state()
        return (f"Dashboard {c.host}:{c.dashboard_port}: {dashboard.ask('PolyscopeVersion')}, robot mode "
                f"{dashboard.robot_mode()}, safety {dashboard.safety_status()}, program {program.state} "
                f"{program.program}").rstrip()


def _rtde_once(c: RTDESettings) -> tuple[int, rtde.ControllerVersion, dict[str, Value]]:
    """The protocol version, the controller's version and one data package of :data:`PROBE_FIELDS`."""
    log = logging.getLogger(__name__)
    where = f"UR controller at {c.host}:{c.rtde_port}"
    try:
        sock = socket.create_connection((c.host, c.rtde_port), timeout=c.connect_timeout_s)
    except OSError as error:
        raise UnreachableError(f"{where}: cannot connect ({error})") from None
    with sock:
        session = Handshake(sock, where, log, PackageSkips(log))
        version = session.negotiate()
        controller = session.ask(rtde.GetControllerVersion(), rtde.ControllerVersion)
        check_rate(where, c.rtde_rate_hz, controller)
        reply = session.ask(rtde.SetupOutputs(PROBE_FIELDS, c.rtde_rate_hz if version == 2 else None),
                            rtde.SetupOutputsReply)
        try:
            recipe = rtde.Recipe.from_reply(PROBE_FIELDS, reply)
        except rtde.RTDEProtocolError as error:
            raise DriverError(f"{where}: output recipe refused: {error}") from None
        if not session.ask(rtde.Start(), rtde.StartReply).accepted:
            raise DriverError(f"{where}: refused to start the data synchronisation")
        frame = next((f for f in session.pending if f[0] == rtde.PackageType.DATA_PACKAGE), None)
        package = rtde.decode_payload(*frame, rtde.Sender.CONTROLLER, version) if frame is not None else None
        data = package if isinstance(package, rtde.DataPackage) else session.ask(None, rtde.DataPackage)
        return version, controller, recipe.unpack(data)
