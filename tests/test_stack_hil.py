"""The whole stack on the real protocols (profiles/hil.yaml on free ports): the UR10 on RTDE, the Ridgeback on
Puma CAN, the motion capture on NatNet, against the three emulators on simplant.

``htmpc-stack demo`` runs as a child process, as a user runs it; the test listens on the stack's bus with its
own session and injects faults with ``htmpc-stack inject``. Waits are generous polls; no duration is asserted.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from helpers import collecting, free_port, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointVelocityCommand, BaseTwistCommand, PlanProgress
from htmpc_stack.profile import Profile, derive_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
HIL = packaged_profile("hil")
KEYS = Keys("mm1")


def hil_profile(tmp_path: Path, **extra: dict[str, object]) -> Profile:
    """profiles/hil.yaml with every port free: the router, the three emulators and the drivers that dial them."""
    rtde, secondary, dashboard, slcan, command, data = (free_port() for _ in range(6))
    arm = {"rtde_port": rtde, "secondary_port": secondary, "dashboard_port": dashboard}
    settings: dict[str, dict[str, object]] = {
        "ur_emulator": arm, "ur10": {"rtde": arm},
        "ridgeback_emulator": {"slcan_port": slcan}, "ridgeback": {"can": {"channel": f"socket://127.0.0.1:{slcan}"}},
        "mocap_emulator": {"natnet_command_port": command, "natnet_data_port": data},
        "mocap": {"natnet": {"command_port": command}},
    }
    for name, values in extra.items():
        settings[name] = {**settings.get(name, {}), **values}
    return derive_profile(HIL, tmp_path / "hil.yaml", router=loopback_endpoint(free_port()), settings=settings)


def demo(profile: Profile, tmp_path: Path, *args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "HTMPC_RECORD_DIR": str(tmp_path / "recordings")}
    return subprocess.Popen([sys.executable, "-m", "stack_cli", "demo", "--profile", str(profile.path),
                             "--log-dir", str(tmp_path / "logs"), *args], cwd=REPO, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def finish(process: subprocess.Popen[str], timeout_s: float) -> tuple[int, str]:
    try:
        out, _ = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGINT)  # the demo stops the stack on Ctrl-C
        out, _ = process.communicate(timeout=60)
    return process.returncode, out


def wait_for_exit(process: subprocess.Popen[str], timeout_s: float) -> int:
    """The exit status, for a process whose output another thread reads (``communicate`` would race it)."""
    try:
        return process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGINT)
        return process.wait(timeout=60)


def test_the_delivery_completes_on_rtde_puma_can_and_natnet_against_the_emulators(tmp_path: Path) -> None:
    profile = hil_profile(tmp_path)
    status, out = finish(demo(profile, tmp_path, "--json", "--timeout", "240"), timeout_s=600)
    assert status == 0, out
    summary = json.loads(out[out.index("{\n"):])
    assert summary["finished"] and summary["tasks_done"] == summary["tasks_total"] == 6
    assert summary["backends"] == {"ur10": "rtde", "ridgeback": "can", "mocap": "natnet"}


FAULTS = {
    # emulator, command, words the demo's output must name, words the supervisor's report must name
    "arm protective stop": ("ur_emulator", "protective-stop", "device: ur10:", "ur10 reports a device fault"),
    "silent wheel driver": ("ridgeback_emulator", "silence FL", "FL (device 5)", "ridgeback reports a device fault"),
    "mocap tracking loss": ("mocap_emulator", "lose base", "not tracked: base", "mocap reports a device fault"),
}


@pytest.mark.parametrize("fault", FAULTS)
def test_a_fault_in_an_emulator_during_the_mission_stops_the_robot_and_is_named(tmp_path: Path, fault: str) -> None:
    emulator, command, demo_words, supervisor_words = FAULTS[fault]
    profile = hil_profile(tmp_path)
    session = open_session(peer_config(connect=(profile.router,), listen=(), lease_ms=profile.lease_ms))
    process = demo(profile, tmp_path, "--timeout", "30")
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(process.stdout.readline, "")), daemon=True)  # type: ignore[union-attr]
    reader.start()
    try:
        with collecting(session, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand) as arm, \
                collecting(session, KEYS.cmd_base_twist, BaseTwistCommand) as base, \
                collecting(session, KEYS.plan_progress, PlanProgress) as progress:
            wait_until(lambda: progress and progress[-1].elapsed_s > 4.0 and any(any(c.qd) for c in arm[-20:]),
                       "the mission under way, the arm moving", timeout_s=300.0)
            inject = subprocess.run([sys.executable, "-m", "stack_cli", "inject", "--profile",
                                     str(profile.path), emulator, *command.split()], cwd=REPO, capture_output=True,
                                    text=True, timeout=60, check=False)
            assert inject.returncode == 0, inject.stdout + inject.stderr
            injected = (len(arm), len(base))

            def stopped() -> bool:  # the controller commands zero to the whole robot, for a while
                tail_arm, tail_base = arm[injected[0]:][-50:], base[injected[1]:][-50:]
                return (len(tail_arm) == 50 and len(tail_base) == 50 and not any(any(c.qd) for c in tail_arm)
                        and not any((c.vx, c.vy, c.wz) != (0.0, 0.0, 0.0) for c in tail_base))

            wait_until(stopped, "zero commands to the arm and the base", timeout_s=60.0)
        status = wait_for_exit(process, timeout_s=180)
    finally:
        if process.poll() is None:
            process.kill()
        session.close()
    reader.join(timeout=10)
    out = "".join(lines)
    assert status != 0, out  # the mission does not complete (the demo times out or is stopped)
    assert demo_words in out and supervisor_words in out, out
