"""The Dashboard server's commands (TCP 29999) and their replies, as PolyScope prints them.

Newline-terminated ASCII both ways; the server greets each connection with :data:`GREETING`. The reply
strings are the ones the public UR clients expect (Universal_Robots_Client_Library's dashboard client,
SDU ur_rtde's ``DashboardClient``). :func:`reply` is pure: the server calls it per line.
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


@dataclass(frozen=True)
class DashboardReply:
    text: str
    close: bool = False


def _program_state(controller: URController) -> str:
    state = controller.runtime_state
    word = {RuntimeState.PLAYING: "PLAYING", RuntimeState.PAUSED: "PAUSED"}.get(state, "STOPPED")
    return f"{word} {controller.program_name}"


def reply(controller: URController, line: str, *, series: str, robot_model: str = "UR10",
          serial_number: str = "20185500000") -> DashboardReply:
    """The Dashboard's answer to one command line (without its newline)."""
    command = line.strip()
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
            return DashboardReply("true")
        case "get robot model":
            return DashboardReply(robot_model)
        case "get serial number":
            return DashboardReply(serial_number)
        case "quit":
            return DashboardReply("Disconnected", close=True)
    return DashboardReply(f"could not understand: '{command}'")
