"""The UR controller emulator (emulators.ur): RTDE sessions byte for byte, the controller's modes and faults,
the joint model, the Dashboard replies, and the TCP servers driven tick by tick (no tick thread)."""

from __future__ import annotations

import socket
import struct
from pathlib import Path

import numpy as np
import pytest
from helpers import free_port

from emulators.ur.config import EmulatorConfig
from emulators.ur.controller import URController
from emulators.ur.dashboard import GREETING, LOCAL_MODE_REFUSAL, UNLOCK_TOO_EARLY, reply
from emulators.ur.emulator import UREmulator
from emulators.ur.errors import EmulatorError
from emulators.ur.joint_source import FirstOrderJointModel
from emulators.ur.modes import RobotMode, RuntimeState, SafetyMode, SafetyStatusBits
from emulators.ur.rtde_session import RTDESession
from protocols import rtde
from stackbase.errors import ConfigError

Q0 = (0.1, -1.2, 1.3, -0.4, 0.5, 0.6)
VERSION = rtde.ControllerVersion(5, 11, 1, 108318)


def controller(**kwargs: object) -> URController:
    return URController(FirstOrderJointModel(Q0, tau_s=0.0), **kwargs)  # type: ignore[arg-type]


def session(ctrl: URController, client_id: int = 1, rate_hz: float = 500.0) -> RTDESession:
    return RTDESession(ctrl, client_id, rate_hz=rate_hz, version=VERSION)


def replies(data: bytes, version: int = 2) -> list[object]:
    return [rtde.decode_payload(k, p, rtde.Sender.CONTROLLER, version) for k, p in rtde.PacketReader().feed(data)]


def ask(s: RTDESession, packet: object, version: int = 2) -> list[object]:
    return replies(s.receive(rtde.encode(packet, s.protocol_version)), version)  # type: ignore[arg-type]


def running(ctrl: URController) -> None:
    ctrl.power_on()
    ctrl.brake_release()
    assert ctrl.play()


# -- RTDE session ------------------------------------------------------------------------------------------


def test_version_negotiation_and_controller_version() -> None:
    s = session(controller())
    assert s.protocol_version == 1
    assert ask(s, rtde.RequestProtocolVersion(3)) == [rtde.ProtocolVersionReply(False)]
    assert s.protocol_version == 1
    assert s.receive(rtde.encode(rtde.RequestProtocolVersion(2), 1)) == b"\x00\x04V\x01"
    assert s.protocol_version == 2
    assert ask(s, rtde.GetControllerVersion()) == [VERSION]


def test_output_setup_lists_real_types_and_not_found() -> None:
    s = session(controller())
    ask(s, rtde.RequestProtocolVersion(2))
    names = ("timestamp", "actual_q", "robot_mode", "runtime_state", "joint_mode", "output_int_register_30")
    assert ask(s, rtde.SetupOutputs(names, 500.0)) == [
        rtde.SetupOutputsReply(1, ("DOUBLE", "VECTOR6D", "INT32", "UINT32", "VECTOR6INT32", "INT32"))]
    assert ask(s, rtde.SetupOutputs(("timestamp", "no_such_field"), 125.0)) == [
        rtde.SetupOutputsReply(0, ("DOUBLE", rtde.NOT_FOUND))]
    assert ask(s, rtde.SetupOutputs(("actual_qd",), 125.0)) == [rtde.SetupOutputsReply(2, ("VECTOR6D",))]


def test_data_flows_after_start_at_the_requested_rate_and_stops_after_pause() -> None:
    ctrl = controller()
    s = session(ctrl)
    ask(s, rtde.RequestProtocolVersion(2))
    ask(s, rtde.SetupOutputs(("timestamp", "actual_q"), 500.0))
    ask(s, rtde.SetupOutputs(("robot_mode",), 125.0))
    assert s.due(1) == b""  # not started
    assert ask(s, rtde.Start()) == [rtde.StartReply(True)]
    fast = rtde.Recipe(1, ("timestamp", "actual_q"), (rtde.FieldType.DOUBLE, rtde.FieldType.VECTOR6D))
    slow = rtde.Recipe(2, ("robot_mode",), (rtde.FieldType.INT32,))
    counts = {1: 0, 2: 0}
    for tick in range(1, 9):
        ctrl.tick(0.002)
        for package in replies(s.due(tick)):
            assert isinstance(package, rtde.DataPackage)
            counts[package.recipe_id or 0] += 1
            if package.recipe_id == 1:
                values = fast.unpack(package)
                assert values["timestamp"] == pytest.approx(0.002 * tick)
                assert values["actual_q"] == Q0
            else:
                assert slow.unpack(package) == {"robot_mode": int(RobotMode.POWER_OFF)}
    assert counts == {1: 8, 2: 2}  # 125 Hz of a 500 Hz tick: every 4th
    assert ask(s, rtde.Pause()) == [rtde.PauseReply(True)]
    assert s.due(12) == b""


def test_protocol_1_data_packages_carry_no_recipe_id() -> None:
    s = session(controller())
    assert ask(s, rtde.SetupOutputs(("robot_mode", "safety_mode")), 1) == [
        rtde.SetupOutputsReply(None, ("INT32", "INT32"))]
    ask(s, rtde.Start(), 1)
    data = s.due(1)
    assert data == struct.pack(">HBii", 11, ord("U"), int(RobotMode.POWER_OFF), int(SafetyMode.NORMAL))


def test_protocol_1_input_packages_name_their_recipe_by_its_id() -> None:
    ctrl = controller()
    s = session(ctrl)
    first = ask(s, rtde.SetupInputs(("input_int_register_30",)), 1)
    second = ask(s, rtde.SetupInputs(("input_double_register_31",)), 1)
    assert first == [rtde.SetupInputsReply(1, ("INT32",))] and second == [rtde.SetupInputsReply(2, ("DOUBLE",))]
    # The recipe id leads the payload, as UR's clients send it (built here from that layout).
    assert s.receive(struct.pack(">HBBi", 8, ord("U"), 1, 42)) == b""
    assert s.receive(struct.pack(">HBBd", 12, ord("U"), 2, 0.5)) == b""
    assert ctrl.input_value("input_int_register_30") == 42 and ctrl.input_value("input_double_register_31") == 0.5


def test_start_without_any_recipe_is_refused() -> None:
    s = session(controller())
    ask(s, rtde.RequestProtocolVersion(2))
    assert ask(s, rtde.Start()) == [rtde.StartReply(False)]


def test_inputs_are_exclusive_between_clients_shared_within_one_and_released_on_close() -> None:
    ctrl = controller()
    a, b = session(ctrl, 1), session(ctrl, 2)
    for s in (a, b):
        ask(s, rtde.RequestProtocolVersion(2))
    assert ask(a, rtde.SetupInputs(("input_int_register_23", "input_int_register_18"))) == [
        rtde.SetupInputsReply(1, ("INT32", "INT32"))]
    assert ask(a, rtde.SetupInputs(("input_int_register_23", "speed_slider_fraction"))) == [
        rtde.SetupInputsReply(2, ("INT32", "DOUBLE"))]  # ur_rtde repeats register 23 in every recipe
    assert ask(b, rtde.SetupInputs(("input_int_register_18", "input_double_register_24"))) == [
        rtde.SetupInputsReply(0, (rtde.IN_USE, "DOUBLE"))]
    assert ask(b, rtde.SetupInputs(("bogus", "input_double_register_24"))) == [
        rtde.SetupInputsReply(0, (rtde.NOT_FOUND, "DOUBLE"))]
    assert ask(b, rtde.SetupInputs(("input_double_register_24",))) == [rtde.SetupInputsReply(1, ("DOUBLE",))]
    a.close()
    assert ask(b, rtde.SetupInputs(("input_int_register_18",))) == [rtde.SetupInputsReply(2, ("INT32",))]


def test_input_data_reaches_the_controller_and_its_outputs() -> None:
    ctrl = controller()
    s = session(ctrl)
    ask(s, rtde.RequestProtocolVersion(2))
    names = ("input_int_register_24", "input_double_register_25", "speed_slider_mask", "speed_slider_fraction",
             "standard_digital_output_mask", "standard_digital_output")
    (granted,) = ask(s, rtde.SetupInputs(names))
    assert isinstance(granted, rtde.SetupInputsReply)
    recipe = rtde.Recipe.from_reply(names, granted)
    package = recipe.pack({"input_int_register_24": -7, "input_double_register_25": 0.25, "speed_slider_mask": 1,
                           "speed_slider_fraction": 0.4, "standard_digital_output_mask": 0b101,
                           "standard_digital_output": 0b111})
    assert s.receive(rtde.encode(package)) == b""  # no START needed (ur_rtde's IO interface sends none)
    assert ctrl.input_value("input_int_register_24") == -7
    assert ctrl.values(["input_int_register_24", "input_double_register_25", "target_speed_fraction",
                        "actual_digital_output_bits"]) == {
        "input_int_register_24": -7, "input_double_register_25": 0.25, "target_speed_fraction": 0.4,
        "actual_digital_output_bits": 0b101}


def test_bad_input_data_gets_an_error_message_and_is_ignored() -> None:
    ctrl = controller()
    s = session(ctrl)
    ask(s, rtde.RequestProtocolVersion(2))
    ask(s, rtde.SetupInputs(("input_int_register_30",)))
    (unknown,) = ask(s, rtde.DataPackage(9, b"\x00\x00\x00\x01"))
    assert isinstance(unknown, rtde.TextMessage) and unknown.level is rtde.MessageLevel.ERROR
    assert "recipe id 9" in unknown.message
    (short,) = ask(s, rtde.DataPackage(1, b"\x00\x01"))
    assert isinstance(short, rtde.TextMessage) and "expected 4" in short.message
    assert ctrl.input_value("input_int_register_30") == 0


def test_a_broken_stream_raises_for_the_server_to_close() -> None:
    s = session(controller())
    with pytest.raises(rtde.RTDEProtocolError, match="unknown RTDE package type"):
        s.receive(b"\x00\x03X")
    with pytest.raises(rtde.RTDEProtocolError, match="out of sync"):
        session(controller()).receive(b"\xff\xffO" + b"x" * 10)  # larger than a setup package may be
    with pytest.raises(rtde.RTDEProtocolError, match="unexpected payload"):
        # a controller's reply is not a client's START
        session(controller()).receive(rtde.encode(rtde.StartReply(True)))


# -- controller modes, faults and joints --------------------------------------------------------------------


def test_power_on_brake_release_play_and_stop() -> None:
    ctrl = controller()
    assert not ctrl.play()
    ctrl.power_on()
    assert ctrl.robot_mode is RobotMode.IDLE
    ctrl.brake_release()
    assert ctrl.robot_mode is RobotMode.RUNNING
    assert ctrl.play() and ctrl.runtime_state is RuntimeState.PLAYING
    assert ctrl.values(["robot_status_bits"])["robot_status_bits"] == 0b11
    assert ctrl.pause() and ctrl.runtime_state is RuntimeState.PAUSED
    ctrl.stop()
    assert ctrl.runtime_state is RuntimeState.STOPPED


def test_joints_integrate_commanded_speeds_only_while_the_program_plays() -> None:
    ctrl = URController(FirstOrderJointModel(Q0, tau_s=0.01))
    qd = np.array([0.1, -0.2, 0.0, 0.05, 0.0, 0.3])
    ctrl.command_joint_speeds(qd)
    for _ in range(10):
        ctrl.tick(0.002)
    assert ctrl.values(["actual_q"])["actual_q"] == Q0  # not running: no motion
    running(ctrl)
    for _ in range(500):  # 1 s
        ctrl.tick(0.002)
    v = ctrl.values(["actual_q", "actual_qd", "target_q", "target_qd", "speed_scaling"])
    np.testing.assert_allclose(v["target_q"], np.array(Q0) + qd * 1.0, atol=1e-12)
    np.testing.assert_allclose(v["actual_qd"], qd, atol=1e-9)  # a 10 ms lag has settled after 1 s
    alpha = 1.0 - np.exp(-0.002 / 0.01)
    lag_s = 0.002 * (1.0 - alpha) / alpha  # the discrete lag's steady delay, about tau
    np.testing.assert_allclose(v["actual_q"], np.array(Q0) + qd * (1.0 - lag_s), atol=1e-9)
    assert v["speed_scaling"] == 1.0


def test_speed_slider_scales_the_motion() -> None:
    ctrl = controller()
    running(ctrl)
    ctrl.write_inputs({"speed_slider_mask": 1, "speed_slider_fraction": 0.5})
    ctrl.command_joint_speeds([1.0, 0, 0, 0, 0, 0])
    ctrl.tick(0.1)
    assert ctrl.values(["actual_q"])["actual_q"][0] == pytest.approx(Q0[0] + 0.05)  # type: ignore[index]
    ctrl.write_inputs({"speed_slider_mask": 0, "speed_slider_fraction": 0.1})  # mask clear: ignored
    assert ctrl.values(["target_speed_fraction"])["target_speed_fraction"] == 0.5


def test_protective_stop_halts_pauses_and_unlocks_only_after_5_s() -> None:
    ctrl = controller()
    running(ctrl)
    ctrl.command_joint_speeds([0.5] * 6)
    ctrl.protective_stop()
    v = ctrl.values(["safety_mode", "safety_status_bits", "runtime_state", "speed_scaling"])
    assert v["safety_mode"] == SafetyMode.PROTECTIVE_STOP and v["runtime_state"] == RuntimeState.PAUSED
    assert int(v["safety_status_bits"]) & SafetyStatusBits.PROTECTIVE_STOPPED  # type: ignore[call-overload]
    assert v["speed_scaling"] == 0.0
    ctrl.tick(1.0)
    assert ctrl.values(["actual_q"])["actual_q"] == Q0
    assert not ctrl.unlock_protective_stop()
    ctrl.tick(4.0)
    assert ctrl.unlock_protective_stop() and ctrl.safety_mode is SafetyMode.NORMAL
    assert ctrl.runtime_state is RuntimeState.PAUSED and ctrl.play()


def test_emergency_stop_powers_off_until_released_and_powered_on() -> None:
    ctrl = controller()
    running(ctrl)
    ctrl.emergency_stop()
    assert (ctrl.robot_mode, ctrl.safety_mode, ctrl.runtime_state) == (
        RobotMode.POWER_OFF, SafetyMode.ROBOT_EMERGENCY_STOP, RuntimeState.STOPPED)
    bits = int(ctrl.values(["safety_status_bits"])["safety_status_bits"])  # type: ignore[call-overload]
    assert bits & SafetyStatusBits.EMERGENCY_STOPPED
    ctrl.power_on()
    assert ctrl.robot_mode is RobotMode.POWER_OFF
    ctrl.release_emergency_stop()
    ctrl.power_on()
    assert ctrl.robot_mode is RobotMode.IDLE


def test_unmodelled_outputs_are_zero_of_their_type() -> None:
    v = controller().values(["actual_TCP_pose", "joint_temperatures", "actual_tool_accelerometer", "payload",
                             "output_bit_register_70", "actual_digital_input_bits"])
    assert v == {"actual_TCP_pose": (0.0,) * 6, "joint_temperatures": (0.0,) * 6,
                 "actual_tool_accelerometer": (0.0,) * 3, "payload": 0.0, "output_bit_register_70": False,
                 "actual_digital_input_bits": 0}


def test_invalid_commands_and_settings_are_refused() -> None:
    ctrl = controller()
    with pytest.raises(EmulatorError, match="6 finite"):
        ctrl.command_joint_speeds([0.0, np.nan, 0, 0, 0, 0])
    with pytest.raises(EmulatorError, match="not an output register"):
        ctrl.set_output_register("actual_q", 1)
    with pytest.raises(ConfigError, match="series"):
        EmulatorConfig(series="cb2")
    with pytest.raises(ConfigError, match="host"):
        EmulatorConfig(host="0.0.0.0")
    assert EmulatorConfig(series="e-series").control_rate_hz == 500.0
    assert EmulatorConfig().control_rate_hz == 125.0


# -- Dashboard ----------------------------------------------------------------------------------------------


def test_a_cb3_does_not_understand_the_e_series_queries_and_has_no_local_mode() -> None:
    ctrl = controller()
    for command in ("safetystatus", "is in remote control"):
        assert reply(ctrl, command, series="cb3").text == f"could not understand: '{command}'"
    assert reply(ctrl, "safetymode", series="cb3").text == "Safetymode: NORMAL"
    assert reply(ctrl, "power on", series="cb3", remote_session=False).text == "Powering on"
    with pytest.raises(ConfigError, match="remote_control"):
        EmulatorConfig(remote_control=False)


def test_an_e_series_in_local_mode_refuses_power_brakes_play_and_unlock() -> None:
    ctrl = controller(remote_control=False)

    def say(line: str, remote_session: bool = True) -> str:
        return reply(ctrl, line, series="e-series", remote_session=remote_session).text

    assert say("is in remote control") == "false"
    for command in ("power on", "brake release", "play", "unlock protective stop"):
        assert say(command) == LOCAL_MODE_REFUSAL
    assert say("robotmode") == "Robotmode: POWER_OFF" and say("safetystatus") == "Safetystatus: NORMAL"
    ctrl.set_remote_control(True)
    assert say("power on", remote_session=False) == LOCAL_MODE_REFUSAL  # opened in Local mode: reconnect
    assert say("is in remote control") == "true" and say("power on") == "Powering on"


def test_e_series_safety_stops_are_named_on_the_dashboard_and_refused_on_a_cb3() -> None:
    with UREmulator(EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, series="e-series")) as emu:
        emu.controller.power_on()
        emu.controller.brake_release()
        assert emu.apply_control("safety immi_safeguard_stop") == "ok: safety immi_safeguard_stop"
        assert reply(emu.controller, "safetystatus", series="e-series").text == "Safetystatus: IMMI_SAFEGUARD_STOP"
        assert emu.controller.values(["safety_mode"])["safety_mode"] == 16
        assert emu.apply_control("safety-clear").startswith("ok")
        assert emu.controller.safety_mode is SafetyMode.NORMAL
        assert emu.apply_control("safety profisafe_emergency_stop").startswith("ok")
        assert emu.controller.robot_mode is RobotMode.POWER_OFF
    with UREmulator(EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0)) as cb3:
        assert cb3.apply_control("safety io_plane_stop").startswith("error: safety mode IO_PLANE_STOP (23)")
        assert cb3.apply_control("local").startswith("error: local: a CB3")


def test_the_pendants_local_and_remote_control_are_switched_on_the_control_key() -> None:
    with UREmulator(EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, series="e-series")) as emu:
        assert emu.apply_control("local") == "ok: local" and not emu.controller.remote_control
        assert emu.apply_control("remote") == "ok: remote" and emu.controller.remote_control


def test_dashboard_replies_are_polyscopes() -> None:
    ctrl = controller()

    def say(line: str) -> str:
        return reply(ctrl, line, series="e-series").text

    assert say("robotmode") == "Robotmode: POWER_OFF"
    assert say("play") == "Failed to execute: play"
    assert say("power on") == "Powering on"
    assert say("robotmode") == "Robotmode: IDLE"
    assert say("brake release") == "Brake releasing"
    assert say("robotmode") == "Robotmode: RUNNING"
    assert say("programState") == "STOPPED htmpc_rtde.urp"
    assert say("play") == "Starting program"
    assert say("programState") == "PLAYING htmpc_rtde.urp"
    assert say("running") == "Program running: true"
    assert say("safetymode") == "Safetymode: NORMAL"
    assert say("safetystatus") == "Safetystatus: NORMAL"
    assert say("PolyscopeVersion").startswith("URSoftware 5.11.1.108318")
    assert reply(ctrl, "PolyscopeVersion", series="cb3").text.startswith("URSoftware 3.")
    ctrl.protective_stop()
    assert say("safetymode") == "Safetymode: PROTECTIVE_STOP"
    assert say("unlock protective stop") == UNLOCK_TOO_EARLY
    ctrl.tick(5.0)
    assert say("unlock protective stop") == "Protective stop releasing"
    assert say("close safety popup") == "closing safety popup"
    assert say("pause") == "Failed to execute: pause"
    assert say("stop") == "Stopped"
    assert say("fly away") == "could not understand: 'fly away'"
    assert reply(ctrl, "quit", series="cb3").close


# -- servers, tick by tick ----------------------------------------------------------------------------------


class Client:
    """A minimal RTDE client over TCP built on the codec (the test's own, independent of the emulator)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5.0)
        self.reader = rtde.PacketReader()
        self.pending: list[object] = []

    def send(self, packet: object) -> None:
        self.sock.sendall(rtde.encode(packet))  # type: ignore[arg-type]

    def next(self) -> object:
        while not self.pending:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed by the emulator")
            self.pending += [rtde.decode_payload(k, p, rtde.Sender.CONTROLLER) for k, p in self.reader.feed(chunk)]
        return self.pending.pop(0)

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def emulator() -> UREmulator:
    emu = UREmulator(EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, q0=Q0)).start(clock=False)
    yield emu  # type: ignore[misc]
    emu.close()


def handshake(emu: UREmulator, names: tuple[str, ...]) -> tuple[Client, rtde.Recipe]:
    client = Client(emu.rtde_port)
    client.send(rtde.RequestProtocolVersion(2))
    assert client.next() == rtde.ProtocolVersionReply(True)
    client.send(rtde.SetupOutputs(names, 125.0))
    granted = client.next()
    assert isinstance(granted, rtde.SetupOutputsReply)
    client.send(rtde.Start())
    assert client.next() == rtde.StartReply(True)
    return client, rtde.Recipe.from_reply(names, granted)


def test_server_sends_one_data_package_per_tick_and_drops_on_request(emulator: UREmulator) -> None:
    client, recipe = handshake(emulator, ("timestamp", "actual_q"))
    emulator.step(2)
    stamps = [recipe.unpack(client.next())["timestamp"] for _ in range(2)]  # type: ignore[arg-type]
    assert stamps == pytest.approx([0.008, 0.016])
    emulator.drop_data_packages(3)
    emulator.step(4)
    package = client.next()
    assert recipe.unpack(package)["timestamp"] == pytest.approx(0.048)  # type: ignore[arg-type]  # ticks 3-5 lost
    client.close()


def test_server_closes_on_garbage_and_serves_the_next_client(emulator: UREmulator) -> None:
    bad = Client(emulator.rtde_port)
    bad.send(rtde.RequestProtocolVersion(2))
    assert bad.next() == rtde.ProtocolVersionReply(True)
    bad.sock.sendall(b"\x00\x01garbage")
    message = bad.next()
    assert isinstance(message, rtde.TextMessage) and message.level is rtde.MessageLevel.EXCEPTION
    with pytest.raises((ConnectionError, OSError)):
        bad.next()
    client, recipe = handshake(emulator, ("robot_mode",))
    emulator.step()
    assert recipe.unpack(client.next()) == {"robot_mode": int(RobotMode.POWER_OFF)}  # type: ignore[arg-type]
    client.close()


def test_disconnect_fault_closes_every_client(emulator: UREmulator) -> None:
    client, _ = handshake(emulator, ("timestamp",))
    dash = socket.create_connection(("127.0.0.1", emulator.dashboard_port), timeout=5.0)
    assert dash.makefile().readline().strip() == GREETING
    emulator.disconnect_clients()
    with pytest.raises((ConnectionError, OSError)):
        client.next()
    assert dash.recv(100) == b""
    dash.close()
    client.close()


def test_protective_stop_fault_is_announced_and_reported(emulator: UREmulator) -> None:
    client, recipe = handshake(emulator, ("safety_mode", "safety_status_bits"))
    emulator.protective_stop()
    message = client.next()
    assert isinstance(message, rtde.TextMessage) and message.level is rtde.MessageLevel.ERROR
    emulator.step()
    values = recipe.unpack(client.next())  # type: ignore[arg-type]
    assert values["safety_mode"] == SafetyMode.PROTECTIVE_STOP
    client.close()


def test_dashboard_server_speaks_lines(emulator: UREmulator) -> None:
    with socket.create_connection(("127.0.0.1", emulator.dashboard_port), timeout=5.0) as sock:
        lines = sock.makefile("rw", newline="\n")
        assert lines.readline() == GREETING + "\n"
        for command, expected in [("power on", "Powering on"), ("brake release", "Brake releasing"),
                                  ("robotmode", "Robotmode: RUNNING"), ("play", "Starting program"),
                                  ("programState", "PLAYING htmpc_rtde.urp"), ("quit", "Disconnected")]:
            lines.write(command + "\n")
            lines.flush()
            assert lines.readline().strip() == expected
        assert sock.recv(10) == b""


def test_decode_of_a_whole_reply_matches_the_stream_reader() -> None:
    s = session(controller())
    data = s.receive(rtde.encode(rtde.RequestProtocolVersion(2)))
    assert rtde.decode(data, rtde.Sender.CONTROLLER) == rtde.ProtocolVersionReply(True)


@pytest.mark.slow
def test_the_emulator_runs_as_a_process_and_stops_on_sigterm() -> None:
    import os
    import subprocess
    import sys
    import time

    rtde_port, dash_port, secondary_port = free_port(), free_port(), free_port()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-m", "emulators.ur", "--rtde-port", str(rtde_port), "--dashboard-port",
                             str(dash_port), "--secondary-port", str(secondary_port), "--series", "e-series"],
                            env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while True:
            try:
                dash = socket.create_connection(("127.0.0.1", dash_port), timeout=5.0)
                break
            except OSError:
                assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
                assert time.monotonic() < deadline, "emulator did not open its Dashboard port"
                time.sleep(0.1)
        with dash:
            assert dash.makefile().readline().strip() == GREETING
        client = Client(rtde_port)
        client.send(rtde.RequestProtocolVersion(2))
        assert client.next() == rtde.ProtocolVersionReply(True)
        client.send(rtde.GetControllerVersion())
        assert client.next() == rtde.ControllerVersion(5, 11, 1, 108318)
        client.send(rtde.SetupOutputs(("timestamp",), 500.0))
        client.next()
        client.send(rtde.Start())
        assert client.next() == rtde.StartReply(True)
        assert isinstance(client.next(), rtde.DataPackage)  # the tick thread pushes data
        client.close()
    finally:
        proc.terminate()
        assert proc.wait(timeout=20) == 0
