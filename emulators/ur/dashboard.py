"""The Dashboard server's commands (TCP 29999) and their replies, as PolyScope prints them.

Newline-terminated ASCII both ways; the server greets each connection with :data:`GREETING`. The reply
strings are the ones the public UR clients expect (Universal_Robots_Client_Library's dashboard client,
SDU ur_rtde's ``DashboardClient``). :func:`reply` is pure: the server calls it per line.

Which PolyScope has which command: Universal_Robots_Client_Library@c5d1e26c
src/ur/dashboard_client_implementation_g5.cpp:44-148 (per command the least CB3 and e-Series version).
``safetystatus`` (5.4.0 for both) and ``is in remote control`` (5.6.0 for both) exist on e-Series only: a
CB3 answers them as any command it does not know, ``could not understand: '<command>'`` (the prefix the
same library matched, @8bb50f53 src/ur/dashboard_client.cpp:418; an older table there, line 407, had
``safetystatus`` from CB3 3.11: the emulator's CB3 follows the current one).

Local and Remote control (e-Series): in Local mode the pendant is the single point of control and the
Dashboard refuses the commands that power, release, start or restart (Universal_Robots_ROS2_Driver@696e1a7b
ur_robot_driver/doc/operation_modes.rst:17-27) with :data:`LOCAL_MODE_REFUSAL` (the text a real e-Series
sent, quoted in Universal_Robots_ROS_Driver issue #125); a connection opened in Local mode keeps refusing
after the switch to Remote (that text: "reconnect to port 29999"). Queries are answered in either mode.
"""

from __future__ import annotations

from dataclasses import dataclass

from emulators.ur.controller import URController
from emulators.ur.modes import RuntimeState

GREETING = "Connected: Universal Robots Dashboard Server"

POLYSCOPE_VERSIONS = {
    "cb3": "URSoftware 3.15.7.106331 (Sep 08 2021)",
    "e-series": "URSoftware 5.11.1.108318 (Jan 26 2022)",
}

UNLOCK_TOO_EARLY = ("Cannot unlock protective stop until 5s after occurrence. "
                    "Always inspect cause of protective stop before unlocking")

LOCAL_MODE_REFUSAL = ("Command is not allowed due to safety reasons, please switch robot to Remote Control mode "
                      "and reconnect to port 29999")

REMOTE_ONLY = frozenset({"power on", "brake release", "play", "unlock protective stop", "restart safety"})
"""Commands an e-Series refuses in Local mode (power on and brake release, starting programs, restarting after a
protective stop: operation_modes.rst:21-27 above)."""

E_SERIES_ONLY = frozenset({"safetystatus", "is in remote control"})
"""Commands a CB3 does not understand."""


@dataclass(frozen=True)
class DashboardReply:
    text: str
    close: bool = False


def _program_state(controller: URController) -> str:
    state = controller.runtime_state
    word = {RuntimeState.PLAYING: "PLAYING", RuntimeState.PAUSED: "PAUSED"}.get(state, "STOPPED")
    return f"{word} {controller.program_name}"


def not_understood(command: str) -> DashboardReply:
    """What PolyScope answers a command it does not know."""
    return DashboardReply(f"could not understand: '{command}'")


def reply(controller: URController, line: str, *, series: str, remote_session: bool = True,
          robot_model: str = "UR10", serial_number: str = "20185500000") -> DashboardReply:
    """The Dashboard's answer to one command line (without its newline).

    ``remote_session``: the connection was opened in Remote mode (always true on a CB3, which has none)."""
    command = line.strip()
    if series == "cb3" and command in E_SERIES_ONLY:
        return not_understood(command)
    if series == "e-series" and command in REMOTE_ONLY and not (remote_session and controller.remote_control):
        return DashboardReply(LOCAL_MODE_REFUSAL)
    match command:
        case "robotmode":
            return DashboardReply(f"Robotmode: {controller.robot_mode.name}")
        case "safetymode":
            return DashboardReply(f"Safetymode: {controller.safety_mode.name}")
        case "safetystatus":
            return DashboardReply(f"Safetystatus: {controller.safety_mode.name}")
        case "programState":
            return DashboardReply(_program_state(controller))
        case "PolyscopeVersion":
            return DashboardReply(POLYSCOPE_VERSIONS[series])
        case "power on":
            controller.power_on()
            return DashboardReply("Powering on")
        case "power off":
            controller.power_off()
            return DashboardReply("Powering off")
        case "brake release":
            controller.brake_release()
            return DashboardReply("Brake releasing")
        case "play":
            return DashboardReply("Starting program" if controller.play() else "Failed to execute: play")
        case "pause":
            return DashboardReply("Pausing program" if controller.pause() else "Failed to execute: pause")
        case "stop":
            controller.stop()
            return DashboardReply("Stopped")
        case "unlock protective stop":
            return DashboardReply("Protective stop releasing" if controller.unlock_protective_stop()
                                  else UNLOCK_TOO_EARLY)
        case "close safety popup":
            return DashboardReply("closing safety popup")
        case "close popup":
            return DashboardReply("closing popup")
        case "running":
            playing = controller.runtime_state is RuntimeState.PLAYING
            return DashboardReply(f"Program running: {'true' if playing else 'false'}")
        case "get loaded program":
            return DashboardReply(f"Loaded program: /programs/{controller.program_name}")
        case "isProgramSaved":
            return DashboardReply(f"true {controller.program_name}")
        case "is in remote control":
            return DashboardReply("true" if controller.remote_control else "false")
        case "get robot model":
            return DashboardReply(robot_model)
        case "get serial number":
            return DashboardReply(serial_number)
        case "quit":
            return DashboardReply("Disconnected", close=True)
    return not_understood(command)
