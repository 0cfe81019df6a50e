"""An independent client against the UR controller emulator: SDU ur_rtde (PyPI ``ur-rtde``).

ur_rtde runs in a child process (tests/ur_rtde_client.py): its calls hold the GIL while they block, so
it cannot share a process with the emulator's threads. Its RTDE interfaces always dial port 30004 (the
Python bindings take no port), so the emulator binds 127.0.0.1:30004; the test is skipped if another
process holds that port. Nothing here checks a rate against the wall clock: the rate ur_rtde asks for (500 Hz
e-Series, 125 Hz CB3, by the controller version) is read on the emulator's session. ur_rtde sends no PAUSE (its
receive interface's ``disconnect`` closes the socket, ``reconnect`` sets up and starts a new session): pause and
start again are in tests/test_ur_emulator_rtde_golden.py, a conversation in the layout of UR's own client.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from emulators.ur.config import EmulatorConfig
from emulators.ur.emulator import UREmulator
from emulators.ur.joint_source import FirstOrderJointModel

pytest.importorskip("rtde_receive", reason="ur-rtde (a dev dependency) is not installed")

pytestmark = pytest.mark.slow

CLIENT = Path(__file__).with_name("ur_rtde_client.py")
Q_TEST = (0.123456789012, -1.5707963267948966, 2.0943951023931953, -0.5, 1e-7, -3.0)
RTDE_PORT = 30004


class UrRtde:
    """Calls into the ur_rtde child process, one JSON line each way."""

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, str(CLIENT)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True)

    def __call__(self, *request: Any) -> Any:
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.proc.stdin.write(json.dumps(request) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, f"ur_rtde client died on {request}"
        answer = json.loads(line)
        if "error" in answer:
            raise RuntimeError(answer["error"])
        return answer["ok"]

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@pytest.fixture(scope="module", params=["e-series", "cb3"])
def emulator(request: pytest.FixtureRequest) -> Iterator[UREmulator]:
    joints = FirstOrderJointModel(Q_TEST, tau_s=0.0)
    config = EmulatorConfig(rtde_port=RTDE_PORT, dashboard_port=0, secondary_port=0, series=request.param,
                            q0=Q_TEST)
    deadline = time.monotonic() + 5.0
    while True:
        try:
            emu = UREmulator(config, joints).start()
            break
        except OSError as error:
            if time.monotonic() > deadline:
                pytest.skip(f"127.0.0.1:{RTDE_PORT} is taken ({error}); ur_rtde cannot dial another port")
            time.sleep(0.2)
    yield emu
    emu.close()


@pytest.fixture(scope="module")
def ur(emulator: UREmulator) -> Iterator[UrRtde]:
    client = UrRtde()
    client("open", "receive", "127.0.0.1")
    client("open", "io", "127.0.0.1")
    client("open", "dashboard", "127.0.0.1", emulator.dashboard_port, False)
    yield client
    for name in ("receive", "io", "dashboard"):
        try:
            client(name, "disconnect")
        except (RuntimeError, AssertionError):
            pass
    client.close()


def eventually(check: Any, timeout_s: float = 10.0) -> Any:
    """Poll ``check`` until it returns a truthy value (the data path is asynchronous, not timed)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = check()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(0.02)


def test_receive_interface_reads_the_emulators_joints(emulator: UREmulator, ur: UrRtde) -> None:
    q = ur("receive", "getActualQ")
    np.testing.assert_allclose(q, emulator.joints.sample().actual_q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(q, Q_TEST, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ur("receive", "getTargetQ"), Q_TEST, rtol=0, atol=1e-9)
    assert ur("receive", "getTimestamp") > 0.0
    assert ur("receive", "getSafetyMode") == 1  # NORMAL
    # ur_rtde picks its rate from the controller version: 500 Hz on e-Series, 125 Hz on CB3; either is
    # served on every control tick of the emulator's matching rate.
    subscriptions = [sub for s in emulator.rtde.sessions() for sub in s.outputs]  # type: ignore[union-attr]
    assert [sub.every_n_ticks for sub in subscriptions] == [1]
    assert [sub.requested_hz for sub in subscriptions] == [emulator.config.control_rate_hz]


def test_receive_interface_follows_the_joints_as_they_move(emulator: UREmulator, ur: UrRtde) -> None:
    emulator.joints.set_positions([0.2, -1.0, 1.0, -0.3, 0.4, 0.5])
    q = eventually(lambda: (lambda v: v if abs(v[0] - 0.2) < 1e-12 else None)(ur("receive", "getActualQ")))
    assert q is not None
    np.testing.assert_allclose(q, emulator.joints.sample().actual_q, rtol=0, atol=1e-9)
    emulator.joints.set_positions(Q_TEST)


def test_io_interface_writes_inputs_that_come_back_on_the_outputs(emulator: UREmulator, ur: UrRtde) -> None:
    assert ur("io", "setInputIntRegister", 18, -123456)
    assert ur("io", "setInputDoubleRegister", 20, 0.3125)
    assert ur("io", "setSpeedSlider", 0.25)
    assert ur("io", "setStandardDigitalOut", 3, True)
    ctrl = emulator.controller
    assert eventually(lambda: ctrl.input_value("input_int_register_18") == -123456)
    assert eventually(lambda: ctrl.input_value("input_double_register_20") == 0.3125)
    # ...and the controller reports them on its outputs, which ur_rtde's receive interface reads.
    assert eventually(lambda: ur("receive", "getTargetSpeedFraction") == 0.25)
    assert eventually(lambda: ur("receive", "getDigitalOutState", 3) is True)
    assert ctrl.values(["input_int_register_18", "input_double_register_20"]) == {
        "input_int_register_18": -123456, "input_double_register_20": 0.3125}
    ctrl.set_output_register("output_int_register_12", 77)
    ctrl.set_output_register("output_double_register_13", -2.5)
    assert eventually(lambda: ur("receive", "getOutputIntRegister", 12) == 77)
    assert eventually(lambda: ur("receive", "getOutputDoubleRegister", 13) == -2.5)


ECHO_PROGRAM = """\
def echo():
  while True:
    write_output_integer_register(12, read_input_integer_register(18))
    write_output_float_register(13, read_input_float_register(20) + 1.0)
    sync()
  end
end
"""
"""A URScript program, run by the emulator's interpreter: ur_rtde's input registers back on its output registers
(ur_rtde's IO interface writes int 18-22 / double 18-22, its receive interface reads int and double 12-19)."""


def test_the_running_program_echoes_ur_rtdes_input_registers(emulator: UREmulator, ur: UrRtde) -> None:
    emulator.controller.power_on()
    emulator.controller.brake_release()
    assert emulator.run_script(ECHO_PROGRAM), emulator.scripts_refused
    try:
        assert ur("io", "setInputIntRegister", 18, 31415)
        assert ur("io", "setInputDoubleRegister", 20, 0.5)
        assert eventually(lambda: ur("receive", "getOutputIntRegister", 12) == 31415)
        assert eventually(lambda: ur("receive", "getOutputDoubleRegister", 13) == 1.5)
        assert ur("io", "setInputIntRegister", 18, -2)
        assert eventually(lambda: ur("receive", "getOutputIntRegister", 12) == -2)
    finally:
        emulator.controller.power_off()  # as the module's later tests expect the arm


def test_ur_rtde_disconnects_and_reconnects_its_receive_interface(emulator: UREmulator, ur: UrRtde) -> None:
    before = ur("receive", "getTimestamp")
    ur("receive", "disconnect")
    assert not ur("receive", "isConnected")
    assert ur("receive", "reconnect")
    assert eventually(lambda: ur("receive", "getTimestamp") > before)  # a new session, started again
    subscriptions = [sub for s in emulator.rtde.sessions() for sub in s.outputs]  # type: ignore[union-attr]
    assert [sub.requested_hz for sub in subscriptions] == [emulator.config.control_rate_hz]


def test_dashboard_client_gets_polyscopes_replies(emulator: UREmulator, ur: UrRtde) -> None:
    assert ur("dashboard", "robotmode") == "Robotmode: POWER_OFF"
    ur("dashboard", "powerOn")
    ur("dashboard", "brakeRelease")
    assert ur("dashboard", "robotmode") == "Robotmode: RUNNING"
    ur("dashboard", "play")  # ur_rtde raises unless the reply is "Starting program"
    assert ur("dashboard", "programState") == "PLAYING htmpc_rtde.urp"
    assert ur("dashboard", "running") is True
    expected_version = "5.11.1.108318" if emulator.config.series == "e-series" else "3.15.7.106331"
    assert ur("dashboard", "polyscopeVersion") == expected_version
    assert ur("dashboard", "safetymode") == "Safetymode: NORMAL"
    if emulator.config.series == "e-series":
        assert ur("dashboard", "safetystatus") == "Safetystatus: NORMAL"
        assert ur("dashboard", "isInRemoteControl") is True
    else:  # a CB3 does not know the e-Series queries
        assert ur("dashboard", "safetystatus") == "could not understand: 'safetystatus'"
        # ur_rtde takes anything but "true" for False: on a CB3 "could not understand" reads as Local mode (the
        # driver's parse_remote_control returns None there, no Local/Remote mode).
        assert ur("dashboard", "isInRemoteControl") is False
    assert eventually(lambda: ur("receive", "getRobotMode") == 7)  # RUNNING, on RTDE too
    assert eventually(lambda: ur("receive", "getRuntimeState") == 2)  # PLAYING, once the next data package is in
    ur("dashboard", "stop")  # raises unless "Stopped"
    ur("dashboard", "closeSafetyPopup")


def test_protective_stop_fault_seen_through_ur_rtde(emulator: UREmulator, ur: UrRtde) -> None:
    ur("dashboard", "powerOn")
    ur("dashboard", "brakeRelease")
    ur("dashboard", "play")
    emulator.protective_stop()
    assert eventually(lambda: ur("receive", "isProtectiveStopped"))
    assert ur("dashboard", "safetymode") == "Safetymode: PROTECTIVE_STOP"
    assert ur("dashboard", "programState") == "PAUSED htmpc_rtde.urp"
    with pytest.raises(RuntimeError, match="Cannot unlock protective stop until 5s"):
        ur("dashboard", "unlockProtectiveStop")
    emulator.controller.unlock_delay_s = 0.0
    ur("dashboard", "unlockProtectiveStop")  # raises unless "Protective stop releasing"
    assert eventually(lambda: not ur("receive", "isProtectiveStopped"))
    emulator.controller.unlock_delay_s = 5.0


def test_emergency_stop_fault_seen_through_ur_rtde(emulator: UREmulator, ur: UrRtde) -> None:
    emulator.emergency_stop()
    assert eventually(lambda: ur("receive", "isEmergencyStopped"))
    assert ur("dashboard", "robotmode") == "Robotmode: POWER_OFF"
    emulator.release_emergency_stop()
    assert eventually(lambda: not ur("receive", "isEmergencyStopped"))
