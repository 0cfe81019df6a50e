"""The UR10 driver's Dashboard client: PolyScope's replies parsed, and the client against the UR emulator's
Dashboard server and against servers that misbehave (wrong greeting, silence, a closed connection).

Every server a test starts is closed by it; waits are socket timeouts, no test asserts a duration.
"""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import SimpleNamespace

import pytest

from drivers.errors import DriverError, UnreachableError
from drivers.ur10.config import UR10Config
from drivers.ur10.dashboard import (
    ACTIONS,
    GREETING,
    DashboardClient,
    ProgramState,
    check_action,
    check_greeting,
    not_understood,
    parse_polyscope_version,
    parse_program_state,
    parse_remote_control,
    parse_robot_mode,
    parse_safety,
)
from drivers.ur10.rtde_backend import RTDEArmBackend
from emulators.ur.config import EmulatorConfig
from emulators.ur.dashboard import GREETING as EMULATOR_GREETING
from emulators.ur.dashboard import UNLOCK_TOO_EARLY
from emulators.ur.emulator import UREmulator
from stackbase.errors import DeviceError

LOG = logging.getLogger("test_drivers_ur10_dashboard")

# -- parsing -----------------------------------------------------------------------------------------------------


def test_robot_mode_replies_are_parsed_and_anything_else_is_refused() -> None:
    assert parse_robot_mode("Robotmode: RUNNING") == "RUNNING"
    assert parse_robot_mode("Robotmode: POWER_OFF\r") == "POWER_OFF"
    for bad in ("Robotmode: FLYING", "Safetymode: NORMAL", "could not understand: 'robotmode'", ""):
        with pytest.raises(DriverError, match="unexpected reply to 'robotmode'"):
            parse_robot_mode(bad)


def test_safety_replies_are_parsed_for_either_query() -> None:
    assert parse_safety("safetystatus", "Safetystatus: NORMAL") == "NORMAL"
    assert parse_safety("safetystatus", "Safetystatus: PROTECTIVE_STOP") == "PROTECTIVE_STOP"
    assert parse_safety("safetymode", "Safetymode: ROBOT_EMERGENCY_STOP") == "ROBOT_EMERGENCY_STOP"
    with pytest.raises(DriverError, match="unexpected reply to 'safetystatus'"):
        parse_safety("safetystatus", "Safetymode: NORMAL")  # the other query's reply
    with pytest.raises(DriverError, match="unexpected reply"):
        parse_safety("safetymode", "Safetymode: all calm")
    with pytest.raises(DriverError, match="not a safety query"):
        parse_safety("robotmode", "Robotmode: RUNNING")
    assert not_understood("could not understand: 'safetystatus'")
    assert not not_understood("Safetystatus: NORMAL")


# Universal_Robots_ROS2_Driver@696e1a7b ur_dashboard_msgs/msg/SafetyStatus.msg:14-22: the e-Series safety
# statuses after SYSTEM_THREE_POSITION_ENABLING_STOP (13); 21 is not assigned there.
E_SERIES_SAFETY_STATUSES = {
    14: "TP_THREE_POSITION_ENABLING_STOP", 15: "IMMI_EMERGENCY_STOP", 16: "IMMI_SAFEGUARD_STOP",
    17: "PROFISAFE_WAITING_FOR_PARAMETERS", 18: "PROFISAFE_AUTOMATIC_MODE_SAFEGUARD_STOP",
    19: "PROFISAFE_SAFEGUARD_STOP", 20: "PROFISAFE_EMERGENCY_STOP", 22: "SAFETY_API_SAFEGUARD_STOP",
    23: "IO_PLANE_STOP",
}


@pytest.mark.parametrize("name", E_SERIES_SAFETY_STATUSES.values())
def test_the_e_series_safety_statuses_14_to_23_are_named_not_unexpected(name: str) -> None:
    assert parse_safety("safetystatus", f"Safetystatus: {name}") == name


def test_a_safety_status_of_a_newer_polyscope_is_returned_by_its_name() -> None:
    # A name the driver does not list is a stop it cannot clear either: reported, never taken for NORMAL.
    assert parse_safety("safetystatus", "Safetystatus: SOME_FUTURE_STOP") == "SOME_FUTURE_STOP"
    for bad in ("Safetystatus: ", "Safetystatus: normal mode", "Safetystatus: 16"):
        with pytest.raises(DriverError, match="unexpected reply"):
            parse_safety("safetystatus", bad)


def test_the_polyscope_version_and_remote_control_replies_are_parsed() -> None:
    assert parse_polyscope_version("URSoftware 5.11.1.108318 (Jan 26 2022)") == (5, 11, 1, 108318)
    assert parse_polyscope_version("URSoftware 3.15.7.106331 (Sep 08 2021)") == (3, 15, 7, 106331)
    assert parse_remote_control("true") is True and parse_remote_control("false\r") is False
    assert parse_remote_control("could not understand: 'is in remote control'") is None  # a CB3
    for bad, parse in (("URSoftware five", parse_polyscope_version), ("yes", parse_remote_control)):
        with pytest.raises(DriverError, match="unexpected reply"):
            parse(bad)


def test_program_state_replies_are_parsed() -> None:
    assert parse_program_state("PLAYING htmpc_rtde.urp") == ProgramState("PLAYING", "htmpc_rtde.urp")
    assert parse_program_state("PLAYING htmpc_rtde.urp").playing
    assert parse_program_state("STOPPED <unnamed>") == ProgramState("STOPPED", "<unnamed>")
    assert parse_program_state("PAUSED") == ProgramState("PAUSED", "")
    assert not parse_program_state("PAUSED x.urp").playing
    for bad in ("RUNNING x.urp", "Program running: true", ""):
        with pytest.raises(DriverError, match="unexpected reply to 'programState'"):
            parse_program_state(bad)


@pytest.mark.parametrize(("command", "done"), [
    ("power on", "Powering on"), ("brake release", "Brake releasing"), ("play", "Starting program"),
    ("stop", "Stopped"), ("unlock protective stop", "Protective stop releasing"),
    ("close safety popup", "closing safety popup"),
])
def test_each_action_accepts_polyscopes_reply_only(command: str, done: str) -> None:
    check_action(command, done)
    check_action(command, done + "\r")
    for bad in (f"could not understand: '{command}'", "Failed to execute: " + command, "", done.upper() + "!"):
        with pytest.raises(DriverError, match=f"'{command}' not done"):
            check_action(command, bad)


def test_action_failures_quote_the_robot_and_unknown_actions_are_refused() -> None:
    with pytest.raises(DriverError, match="Cannot unlock protective stop until 5s"):
        check_action("unlock protective stop", UNLOCK_TOO_EARLY)
    with pytest.raises(DriverError, match="Failed to execute: play"):
        check_action("play", "Failed to execute: play")
    with pytest.raises(DriverError, match="not an action"):
        check_action("power off", "Powering off")
    assert set(ACTIONS) == {"power on", "brake release", "play", "stop", "unlock protective stop",
                            "close safety popup"}


def test_the_greeting_is_the_dashboards() -> None:
    assert GREETING == EMULATOR_GREETING
    check_greeting(GREETING)
    with pytest.raises(DriverError, match="unexpected greeting"):
        check_greeting("RTDE")


# -- against the emulator ----------------------------------------------------------------------------------------


@pytest.fixture
def emulator() -> Iterator[UREmulator]:
    emu = UREmulator(EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0,
                                    unlock_delay_s=0.0)).start(clock=False)
    try:
        yield emu
    finally:
        emu.close()


def test_the_client_powers_the_emulated_arm_up_plays_and_stops(emulator: UREmulator) -> None:
    with DashboardClient("127.0.0.1", emulator.dashboard_port, timeout_s=10.0) as dash:
        assert dash.robot_mode() == "POWER_OFF"
        assert dash.safety_status() == "NORMAL"
        assert dash.program_state() == ProgramState("STOPPED", "htmpc_rtde.urp")
        with pytest.raises(DriverError, match=r"'play' not done: 'Failed to execute: play'"):
            dash.play()  # powered off
        dash.power_on()
        assert dash.robot_mode() == "IDLE"
        dash.brake_release()
        assert dash.robot_mode() == "RUNNING"
        dash.play()
        assert dash.program_state().playing
        dash.stop()
        assert dash.program_state().state == "STOPPED"


def test_the_client_unlocks_a_protective_stop_and_closes_the_popup_when_asked(emulator: UREmulator) -> None:
    emulator.controller.power_on()
    emulator.controller.brake_release()
    emulator.protective_stop()
    with DashboardClient("127.0.0.1", emulator.dashboard_port, timeout_s=10.0) as dash:
        assert dash.safety_status() == "PROTECTIVE_STOP"
        dash.close_safety_popup()
        dash.unlock_protective_stop()
        assert dash.safety_status() == "NORMAL"


@pytest.mark.parametrize(("series", "remote", "expected"), [("cb3", True, None), ("e-series", True, True),
                                                            ("e-series", False, False)])
def test_the_client_asks_for_remote_control_and_falls_back_on_a_cb3(series: str, remote: bool,
                                                                   expected: bool | None) -> None:
    config = EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, series=series, remote_control=remote)
    with UREmulator(config).start(clock=False) as emu, \
            DashboardClient("127.0.0.1", emu.dashboard_port, timeout_s=10.0) as dash:
        assert dash.remote_control() is expected
        assert dash.safety_status() == "NORMAL"  # a CB3 through safetymode
        assert dash.polyscope_version()[0] == (3 if series == "cb3" else 5)


def test_a_closed_dashboard_connection_is_unreachable(emulator: UREmulator) -> None:
    with DashboardClient("127.0.0.1", emulator.dashboard_port, timeout_s=10.0) as dash:
        assert dash.robot_mode() == "POWER_OFF"
        emulator.disconnect_clients()
        with pytest.raises(UnreachableError, match="UR Dashboard at 127.0.0.1"):
            dash.robot_mode()


# -- servers that misbehave --------------------------------------------------------------------------------------


@contextmanager
def fake_server(serve: Callable[[socket.socket], None]) -> Iterator[int]:
    """A one-connection TCP server on 127.0.0.1 running ``serve(connection)`` on a thread; yields its port."""
    listener = socket.create_server(("127.0.0.1", 0))
    done = threading.Event()

    def run() -> None:
        try:
            connection, _ = listener.accept()
        except OSError:
            return
        with connection:
            serve(connection)
            done.wait(10.0)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield listener.getsockname()[1]
    finally:
        done.set()
        listener.close()
        thread.join(timeout=10.0)


def test_a_server_with_another_greeting_is_refused() -> None:
    with fake_server(lambda c: c.sendall(b"Hello from something else\n")) as port, \
            pytest.raises(DriverError, match="unexpected greeting 'Hello from something else'") as info:
        DashboardClient("127.0.0.1", port, timeout_s=10.0)
    assert not isinstance(info.value, UnreachableError)  # a wrong port is not retried


def test_a_silent_server_times_out() -> None:
    with fake_server(lambda c: c.sendall((GREETING + "\n").encode())) as port:
        with DashboardClient("127.0.0.1", port, timeout_s=0.3) as dash, \
                pytest.raises(UnreachableError, match="nothing within the timeout while waiting for the reply to"):
            dash.robot_mode()


def test_a_server_that_hangs_up_is_unreachable() -> None:
    def serve(connection: socket.socket) -> None:
        connection.sendall((GREETING + "\n").encode())
        connection.recv(100)
        connection.shutdown(socket.SHUT_RDWR)

    with fake_server(serve) as port:
        with DashboardClient("127.0.0.1", port, timeout_s=10.0) as dash, \
                pytest.raises(UnreachableError, match="closed the connection while waiting for the reply to 'safe"):
            dash.safety_status()


def test_an_unexpected_reply_from_a_server_names_it() -> None:
    def serve(connection: socket.socket) -> None:
        connection.sendall((GREETING + "\n").encode())
        connection.recv(100)
        connection.sendall(b"Robotmode: DANCING\n")

    with fake_server(serve) as port:
        with DashboardClient("127.0.0.1", port, timeout_s=10.0) as dash, \
                pytest.raises(DriverError, match=r"127.0.0.1:\d+: unexpected reply to 'robotmode': 'Robotmode: DANC"):
            dash.robot_mode()


def test_safetystatus_falls_back_to_safetymode_on_an_older_polyscope() -> None:
    def serve(connection: socket.socket) -> None:
        connection.sendall((GREETING + "\n").encode())
        asked = b""
        for answer in (b"could not understand: 'safetystatus'\n", b"Safetymode: NORMAL\n"):
            while asked.count(b"\n") < 1:
                asked += connection.recv(100)
            _, asked = asked.split(b"\n", 1)
            connection.sendall(answer)

    with fake_server(serve) as port, DashboardClient("127.0.0.1", port, timeout_s=10.0) as dash:
        assert dash.safety_status() == "NORMAL"


def test_nothing_listening_is_unreachable() -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(UnreachableError, match="cannot connect"):
        DashboardClient("127.0.0.1", port, timeout_s=2.0)


# -- the rtde backend's start-up over a Dashboard that does not bring the arm up ---------------------------------


def answering(replies: dict[str, str]) -> Callable[[socket.socket], None]:
    """A Dashboard that answers each command from ``replies`` until the client hangs up."""

    def serve(connection: socket.socket) -> None:
        connection.sendall((GREETING + "\n").encode())
        buffer = b""
        while True:
            try:
                chunk = connection.recv(4096)
            except OSError:
                return
            if not chunk:
                return
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                command = line.decode().strip()
                connection.sendall((replies.get(command, f"could not understand: '{command}'") + "\n").encode())

    return serve


POWERED_OFF = {"robotmode": "Robotmode: POWER_OFF", "safetystatus": "Safetystatus: NORMAL",
               "programState": "STOPPED htmpc_rtde.urp"}


@pytest.mark.parametrize(("power_on_reply", "message"), [
    ("Powering on", r"not RUNNING within startup_timeout_s 0.5 s \(robot mode POWER_OFF, safety status NORMAL\)"),
    ("Failed to execute: power on", r"start-up over the Dashboard failed: .*'power on' not done: 'Failed to"),
])
def test_auto_power_on_without_the_arm_coming_up_is_a_device_error(power_on_reply: str, message: str) -> None:
    with fake_server(answering({**POWERED_OFF, "power on": power_on_reply})) as port:
        config = UR10Config(name="ur10", backend="rtde", backend_settings={
            "rtde_port": 1, "dashboard_port": port, "auto_power_on": True, "startup_timeout_s": 0.5})
        with pytest.raises(DeviceError, match=message):
            RTDEArmBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]


def test_an_e_series_safety_stop_at_start_is_named_and_waited_out(caplog: pytest.LogCaptureFixture) -> None:
    replies = {"robotmode": "Robotmode: RUNNING", "safetystatus": "Safetystatus: IMMI_SAFEGUARD_STOP",
               "programState": "PAUSED htmpc_rtde.urp", "PolyscopeVersion": "URSoftware 5.11.1.108318 (Jan 26 2022)",
               "is in remote control": "true"}
    with fake_server(answering(replies)) as port:
        config = UR10Config(name="ur10", backend="rtde", backend_settings={
            "rtde_port": 1, "dashboard_port": port, "startup_timeout_s": 0.5, "reconnect_period_s": 0.1})
        with pytest.raises(DeviceError, match="the UR controller's RTDE at 127.0.0.1:1 not reachable"):
            RTDEArmBackend(SimpleNamespace(log=LOG), config)  # type: ignore[arg-type]
    assert "safety status IMMI_SAFEGUARD_STOP: clear it on the pendant" in caplog.text
