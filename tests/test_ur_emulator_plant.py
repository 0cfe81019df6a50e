"""The UR emulator as a stack node on the plant's arm (emulators.ur.node), and the profile that uses it.

A scripted plant in the test session stands in for simplant: it records ``plant/cmd/arm`` and publishes
``plant/state/arm``; the node must pass the program's joint speeds to the one and report the other over RTDE.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import collecting, fast_peer, running, wait_until

from emulators.ur.node import URControllerNode, URControllerNodeConfig
from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand, EmulatorControl
from htmpc_stack.preflight import check_profile
from htmpc_stack.profile import load_profile
from htmpc_stack.profiles import packaged_profile
from stackbase.errors import ConfigError

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
PLANT_Q = (0.5, -1.0, 1.0, -0.2, 0.4, 0.0)
PLANT_QD = (0.01, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.realtime
def test_the_emulator_node_moves_the_plant_arm_and_reports_its_state(router: str, observer: object) -> None:
    config = URControllerNodeConfig(name="ur_emulator", session=fast_peer(router), rtde_port=0, dashboard_port=0,
                                    secondary_port=0)
    assert config.rate_hz == 125.0
    node = URControllerNode(config)
    controller = node.emulator.controller
    with collecting(observer, KEYS.plant_cmd_arm, ArmJointVelocityCommand) as commands, running(node):  # type: ignore[arg-type]
        publisher = observer.declare_publisher(KEYS.plant_state_arm)  # type: ignore[attr-defined]

        def plant_reported() -> bool:
            publisher.put(ArmJointState(stamp_ns=time.time_ns(), seq=0, q=PLANT_Q, qd=PLANT_QD).encode())
            return controller.values(["actual_q"])["actual_q"] == PLANT_Q

        wait_until(plant_reported, "the plant's arm reported as actual_q", timeout_s=30.0)
        assert controller.values(["actual_qd"])["actual_qd"] == PLANT_QD
        assert controller.play()  # powered at start (power_on): a program may move the arm
        controller.command_joint_speeds((0.0, 0.25, 0.0, 0.0, 0.0, 0.0))
        wait_until(lambda: commands and commands[-1].qd[1] == 0.25, "the speeds on plant/cmd/arm", timeout_s=30.0)
        controller.stop()
        wait_until(lambda: commands[-1].qd == (0.0,) * 6, "zero after stop", timeout_s=30.0)
        publisher.undeclare()


@pytest.mark.realtime
def test_a_fault_sent_on_the_control_key_reaches_the_emulated_controller(router: str, observer: object) -> None:
    config = URControllerNodeConfig(name="ur_emulator", session=fast_peer(router), rtde_port=0, dashboard_port=0,
                                    secondary_port=0)
    node = URControllerNode(config)
    controller = node.emulator.controller
    with running(node):
        publisher = observer.declare_publisher(KEYS.emulator_control("ur_emulator"))  # type: ignore[attr-defined]
        wait_until(lambda: publisher.matching_status.matching, "the emulator's control subscription", timeout_s=30.0)
        publisher.put(EmulatorControl(stamp_ns=time.time_ns(), seq=0, command="no-such-fault").encode())
        publisher.put(EmulatorControl(stamp_ns=time.time_ns(), seq=1, command="protective-stop").encode())
        wait_until(lambda: controller.safety_mode.name == "PROTECTIVE_STOP", "the protective stop", timeout_s=30.0)
        publisher.undeclare()
    assert node.emulator.apply_control("drop x").startswith("error: unknown control")  # the list of faults


def test_emulator_node_settings_are_checked() -> None:
    assert URControllerNodeConfig(name="ur_emulator", series="e-series").rate_hz == 500.0
    for bad in ({"series": "cb2"}, {"rtde_port": 70000}, {"power_on": 1}):
        with pytest.raises(ConfigError):
            URControllerNodeConfig(name="ur_emulator", **bad)


@pytest.mark.filterwarnings("ignore:'emulators.ur.node' found in sys.modules")  # imported by this test module
def test_the_hil_arm_profile_runs_the_ur10_on_rtde_against_the_emulator() -> None:
    path = str(packaged_profile("hil-arm"))
    assert check_profile(path) == []  # every process's settings, as the supervisor checks them
    profile = load_profile(path)
    ur10, emulator = profile.process("ur10"), profile.process("ur_emulator")
    assert ur10.settings["backend"] == "rtde" and emulator.module == "emulators.ur.node"
    assert ur10.settings["rtde_port"] == emulator.settings["rtde_port"]
    groups = [list(g) for g in profile.groups]
    assert groups.index(["ur_emulator"]) < next(i for i, g in enumerate(groups) if "ur10" in g)


def test_the_emulator_node_checks_its_profile_entry() -> None:
    result = subprocess.run([sys.executable, "-m", "emulators.ur.node", "--profile", "hil-arm",
                             "--name", "ur_emulator", "--check"], cwd=REPO, capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
