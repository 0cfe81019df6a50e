"""The arm on the real protocol with the simulated physics: simplant, the UR emulator node and the UR10 driver
(backend ``rtde``) as processes, as profiles/hil-arm.yaml runs them (on free ports).

The test plays the controller on ``cmd/arm/joint_velocity`` and reads simplant's truth and the driver's
``state/arm/joints``. Wall-clock waits are generous polls.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import LEASE_MS, collecting, free_port, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config, router_config

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
PROFILE = """\
robot: mm1
router: {router}
lease_ms: {lease_ms}
groups: [[simplant], [ur_emulator], [ur10]]
processes:
  simplant: {{module: simplant.node, settings: {{}}}}
  ur_emulator:
    module: emulators.ur.node
    settings: {{rtde_port: {rtde}, secondary_port: {secondary}, dashboard_port: {dashboard}}}
  ur10:
    module: drivers.ur10
    settings: {{backend: rtde, rtde: {{rtde_port: {rtde}, secondary_port: {secondary}, dashboard_port: {dashboard}}}}}
"""
NODES = {"simplant": "simplant.node", "ur_emulator": "emulators.ur.node", "ur10": "drivers.ur10"}


def test_a_joint_velocity_command_moves_simplants_arm_through_rtde_and_urscript(tmp_path: Path) -> None:
    endpoint = loopback_endpoint(free_port())
    profile = tmp_path / "profile.yaml"
    profile.write_text(PROFILE.format(router=endpoint, lease_ms=LEASE_MS, rtde=free_port(), secondary=free_port(),
                                      dashboard=free_port()))
    router = open_session(router_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    session = open_session(peer_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    processes: dict[str, subprocess.Popen[bytes]] = {}
    stop = threading.Event()
    qd = [0.0] * 6

    def command() -> None:
        publisher = session.declare_publisher(KEYS.cmd_arm_joint_velocity, express=True)
        seq = 0
        while not stop.wait(0.02):
            publisher.put(ArmJointVelocityCommand(stamp_ns=time.time_ns(), seq=seq, qd=tuple(qd)).encode())
            seq += 1
        publisher.undeclare()

    commander = threading.Thread(target=command, daemon=True)
    statuses: dict[str, int] = {}
    try:
        with collecting(session, KEYS.plant_state_arm, ArmJointState) as plant, \
                collecting(session, KEYS.state_arm_joints, ArmJointState) as arm:
            for name, module in NODES.items():  # in group order, each once the previous one is up
                with open(tmp_path / f"{name}.log", "wb") as log:
                    processes[name] = subprocess.Popen(
                        [sys.executable, "-m", module, "--profile", str(profile), "--name", name],
                        cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
                if name == "simplant":
                    wait_until(lambda: plant, "simplant's arm state", timeout_s=120.0)
                if name == "ur_emulator":  # its ports are bound before its loop runs (the supervisor gates on it)
                    wait_until(lambda: "running at" in (tmp_path / "ur_emulator.log").read_text(),
                               "the emulator's ports", timeout_s=120.0)
            wait_until(lambda: arm, "state/arm/joints from the rtde driver", timeout_s=120.0)
            wait_until(lambda: "commanding the UR10" in (tmp_path / "ur10.log").read_text(), "the program running",
                       timeout_s=60.0)
            commander.start()
            qd[0] = 0.2
            wait_until(lambda: abs(plant[-1].qd[0] - 0.2) < 0.02, "simplant's shoulder at 0.2 rad/s", timeout_s=60.0)
            wait_until(lambda: abs(arm[-1].qd[0] - 0.2) < 0.02, "the driver reporting it", timeout_s=30.0)
            lag_s = (time.time_ns() - arm[-1].stamp_ns) / 1e9
            assert -0.5 < lag_s < 5.0  # stamped on the stack clock (the controller's time mapped onto it)
            qd[0] = 0.0
            wait_until(lambda: abs(plant[-1].qd[0]) < 1e-3, "simplant's arm at rest", timeout_s=60.0)
    finally:
        stop.set()
        if commander.is_alive():
            commander.join(timeout=5.0)
        for name in reversed(list(processes)):
            process = processes[name]
            if process.poll() is None:
                os.kill(process.pid, signal.SIGTERM)
            try:
                statuses[name] = process.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                os.kill(process.pid, signal.SIGKILL)
                statuses[name] = process.wait()
        session.close()
        router.close()
    assert statuses == dict.fromkeys(NODES, 0), f"exit statuses {statuses}; logs in {tmp_path}"
