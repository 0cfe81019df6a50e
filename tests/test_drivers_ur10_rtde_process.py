"""The UR10 driver as a process (``python -m drivers.ur10``, backend ``rtde``) against the UR emulator, over Zenoh.

The emulator runs in the test process on its own clock (125 Hz), the driver as the supervisor starts it; the
test plays the controller on ``cmd/arm/joint_velocity`` and reads ``state/arm/joints`` and ``status/ur10``.
Wall-clock waits are generous polls; nothing asserts a duration.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers import LEASE_MS, collecting, free_port, wait_until

from emulators.ur.config import EmulatorConfig
from emulators.ur.emulator import UREmulator
from emulators.ur.joint_source import FirstOrderJointModel
from emulators.ur.modes import RuntimeState
from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, ArmJointVelocityCommand, NodeStatus
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config, router_config

pytestmark = [pytest.mark.realtime, pytest.mark.slow]

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
Q0 = (1.0, -1.5, 1.2, -0.5, 0.3, 0.1)
PROFILE = """\
robot: mm1
router: {router}
lease_ms: {lease_ms}
groups: [[ur10]]
processes:
  ur10:
    module: drivers.ur10
    hardware: true
    settings: {{backend: rtde, status_period_s: 0.2,
               rtde: {{rtde_port: {rtde}, secondary_port: {secondary}, dashboard_port: {dashboard},
                      program_watchdog_s: 0.1, controller_watchdog_s: 30.0}}}}
"""
# controller_watchdog_s: the controller's backstop (rtde_set_watchdog) would stop the program of a driver frozen
# longer than it; here the program's own watchdog is under test, and a frozen driver is thawed to command again.


class Commander:
    """Publishes one joint velocity command every 20 ms on a thread while ``qd`` is set."""

    def __init__(self, session: object) -> None:
        self._publisher = session.declare_publisher(KEYS.cmd_arm_joint_velocity, express=True)  # type: ignore[attr-defined]
        self.qd: tuple[float, ...] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0.02):
            if self.qd is not None:
                self._publisher.put(ArmJointVelocityCommand(stamp_ns=time.time_ns(), seq=seq, qd=self.qd).encode())
                seq += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._publisher.undeclare()


@pytest.fixture
def rig(tmp_path: Path) -> Iterator[tuple[UREmulator, subprocess.Popen[bytes], object, Path]]:
    config = EmulatorConfig(rtde_port=0, dashboard_port=0, secondary_port=0, q0=Q0, unlock_delay_s=0.0)
    emu = UREmulator(config, FirstOrderJointModel(Q0, tau_s=0.0)).start()
    emu.controller.power_on()
    emu.controller.brake_release()
    endpoint = loopback_endpoint(free_port())
    profile = tmp_path / "profile.yaml"
    profile.write_text(PROFILE.format(router=endpoint, lease_ms=LEASE_MS, rtde=emu.rtde_port,
                                      secondary=emu.secondary_port, dashboard=emu.dashboard_port))
    router = open_session(router_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    session = open_session(peer_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    log = tmp_path / "ur10.log"
    with open(log, "wb") as out:
        driver = subprocess.Popen([sys.executable, "-m", "drivers.ur10", "--profile", str(profile), "--name", "ur10"],
                                  cwd=REPO, stdout=out, stderr=subprocess.STDOUT)
    try:
        yield emu, driver, session, log
    finally:
        if driver.poll() is None:
            os.kill(driver.pid, signal.SIGCONT)
            os.kill(driver.pid, signal.SIGTERM)
        try:
            status = driver.wait(timeout=20.0)
        except subprocess.TimeoutExpired:
            os.kill(driver.pid, signal.SIGKILL)
            status = driver.wait()
        session.close()  # type: ignore[attr-defined]
        router.close()
        emu.close()
    assert status == 0, log.read_text()


def arm_speed(emu: UREmulator, joint: int) -> float:
    return float(emu.controller.values(["actual_qd"])["actual_qd"][joint])  # type: ignore[index]


def test_the_driver_process_commands_the_emulated_arm_and_its_watchdog_stops_a_frozen_driver(
        rig: tuple[UREmulator, subprocess.Popen[bytes], object, Path]) -> None:
    emu, driver, session, log = rig
    commander = Commander(session)
    try:
        with collecting(session, KEYS.state_arm_joints, ArmJointState) as states:  # type: ignore[arg-type]
            wait_until(lambda: emu.controller.runtime_state is RuntimeState.PLAYING, "the program", timeout_s=60.0)
            wait_until(lambda: states, "state/arm/joints", timeout_s=60.0)
            commander.qd = (0.3, 0.0, 0.0, 0.0, 0.0, 0.0)
            wait_until(lambda: abs(arm_speed(emu, 0) - 0.3) < 1e-6, "the joint speed step", timeout_s=30.0)
            wait_until(lambda: abs(states[-1].qd[0] - 0.3) < 1e-6, "the published speed", timeout_s=30.0)
            program = emu.controller.program
            assert program is not None and program.stops == 0
            os.kill(driver.pid, signal.SIGSTOP)  # the driver freezes: the counter stalls
            try:
                wait_until(lambda: arm_speed(emu, 0) == 0.0, "the program's watchdog to stop the arm", timeout_s=30.0)
                assert program.stops >= 1
            finally:
                os.kill(driver.pid, signal.SIGCONT)
            # Thawed, the driver sends again: the counter moves and the program follows the commands again.
            wait_until(lambda: abs(arm_speed(emu, 0) - 0.3) < 1e-6, "motion after the freeze", timeout_s=30.0)
            commander.qd = (0.0,) * 6
            wait_until(lambda: states[-1].qd[0] == 0.0 and arm_speed(emu, 0) == 0.0, "rest", timeout_s=30.0)
    finally:
        commander.close()
    assert "sent the URScript program htmpc_speedj" in log.read_text()


def test_a_protective_stop_makes_the_driver_degraded_and_is_reported_in_the_robots_words(
        rig: tuple[UREmulator, subprocess.Popen[bytes], object, Path]) -> None:
    emu, _, session, log = rig
    with collecting(session, KEYS.status("ur10"), NodeStatus) as statuses:  # type: ignore[arg-type]
        wait_until(lambda: emu.controller.runtime_state is RuntimeState.PLAYING, "the program", timeout_s=60.0)
        wait_until(lambda: statuses and statuses[-1].state == "running", "a running driver", timeout_s=60.0)
        assert statuses[-1].detail is None
        emu.protective_stop()
        wait_until(lambda: statuses[-1].state == "degraded" and statuses[-1].detail is not None,
                   "the driver degraded, saying why", timeout_s=30.0)
    detail = statuses[-1].detail
    assert detail is not None and "PROTECTIVE_STOP" in detail, detail  # the robot's state on the status key
    wait_until(lambda: "Protective stop: emulated fault" in log.read_text(), "the robot's words in the log",
               timeout_s=10.0)


@pytest.mark.parametrize(("extra", "status", "words"), [
    ("startup_timeout_s: 0.5, reconnect_period_s: 0.1", 3, "ur10: device unreachable: the UR Dashboard at 127.0.0.1:"),
    ("startup_timeout_s: 0.5, echo_timeout_s: 0.01", 2, "ur10: configuration error:"),
])
def test_an_unreachable_controller_fails_the_start_with_status_3_a_bad_setting_with_2(
        tmp_path: Path, extra: str, status: int, words: str) -> None:
    profile = tmp_path / "profile.yaml"
    profile.write_text(f"""\
robot: mm1
router: {loopback_endpoint(free_port())}
lease_ms: {LEASE_MS}
groups: [[ur10]]
processes:
  ur10:
    module: drivers.ur10
    settings: {{backend: rtde, rtde: {{rtde_port: {free_port()}, dashboard_port: {free_port()}, {extra}}}}}
""")
    result = subprocess.run([sys.executable, "-m", "drivers.ur10", "--profile", str(profile), "--name", "ur10"],
                            cwd=REPO, capture_output=True, text=True, timeout=120.0)
    assert result.returncode == status, result.stderr
    assert words in result.stderr
