"""The whole simulated stack as real processes over Zenoh on loopback (no mocked transport).

Router, MuJoCo plant, both drivers, motion capture, controller and planner are started by the
supervisor from the sim profile (on a free port), as a user would with ``htmpc-stack up``.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import free_port

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    MessageError,
    NodeStatus,
    PlantBaseState,
    decode,
)
from htmpc_stack.profile import derive_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from stack_cli.monitor import MissionMonitor

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SHORT_MISSION = Path(__file__).parent / "fixtures" / "short_mission.yaml"


class PlantWatch:
    """Records the plant's true base and arm velocities (the simulated robot's motion)."""

    def __init__(self, supervisor: Supervisor) -> None:
        keys = Keys(supervisor.profile.robot)
        self.samples: list[tuple[float, float]] = []  # (time, largest |velocity|)
        self._base = 0.0
        self._arm = 0.0
        self._lock = threading.Lock()
        session = supervisor.session
        self._subs = [
            session.declare_subscriber(keys.plant_state_base, self._on_base),
            session.declare_subscriber(keys.plant_state_arm, self._on_arm),
        ]

    def _on_base(self, sample) -> None:
        msg = decode(bytes(sample.payload), PlantBaseState)
        with self._lock:
            self._base = max(abs(msg.vx), abs(msg.vy), abs(msg.wz))
            self.samples.append((time.monotonic(), max(self._base, self._arm)))

    def _on_arm(self, sample) -> None:
        msg = decode(bytes(sample.payload), ArmJointState)
        with self._lock:
            self._arm = float(np.max(np.abs(msg.qd)))
            self.samples.append((time.monotonic(), max(self._base, self._arm)))

    def speed_since(self, t0: float) -> list[tuple[float, float]]:
        with self._lock:
            return [(t, v) for t, v in self.samples if t >= t0]

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


@pytest.fixture
def stack(tmp_path):
    profile = derive_profile(
        packaged_profile("sim"), tmp_path / "profile.yaml",
        router=f"tcp/127.0.0.1:{free_port()}",
        settings={"planner": {"mission": str(SHORT_MISSION)}},
    )
    supervisor = Supervisor(profile, tmp_path / "logs", startup_timeout_s=240)
    supervisor.start()
    try:
        yield supervisor
    finally:
        supervisor.stop()
        assert all(p.exited() is not None for p in supervisor.processes.values())


def test_short_mission_completes_end_to_end(stack):
    monitor = MissionMonitor(stack)
    try:
        assert stack.run_until(lambda: monitor.done, timeout_s=120), (monitor.summary(), stack.reports)
        summary = monitor.summary()
    finally:
        monitor.close()
    assert summary.tasks_done == summary.tasks_total == 2
    assert stack.failure is None


def test_killing_the_controller_stops_the_robot_and_is_reported(stack):
    watch = PlantWatch(stack)
    try:
        # Wait until the robot is clearly moving under the controller's commands.
        assert stack.run_until(lambda: any(v > 0.05 for _, v in watch.speed_since(0.0)), timeout_s=60)
        controller = stack.processes["htmpc"]
        killed_at = time.monotonic()
        os.kill(controller.pid, signal.SIGKILL)  # a crash: no chance to command zero
        time.sleep(1.5)
        after = watch.speed_since(killed_at)
        stack.poll()
    finally:
        watch.close()
    # Watchdog 0.2 s, then a ramp at the acceleration limits: at rest well within a second.
    settled = [v for t, v in after if t > killed_at + 1.0]
    assert settled and max(settled) < 0.01, after[-5:]
    assert any("htmpc exited" in r for r in stack.reports), stack.reports


def test_malformed_messages_on_every_key_are_dropped_and_nothing_moves(tmp_path):
    # No planner: the robot has no task and must stay still whatever arrives on the bus.
    profile = derive_profile(packaged_profile("sim"), tmp_path / "profile.yaml",
                             router=f"tcp/127.0.0.1:{free_port()}", drop=("planner",))
    supervisor = Supervisor(profile, tmp_path / "logs", startup_timeout_s=240)
    supervisor.start()
    keys = Keys(profile.robot)
    statuses: dict[str, NodeStatus] = {}

    def on_status(sample) -> None:
        try:
            msg = decode(bytes(sample.payload), NodeStatus)
        except MessageError:
            return
        statuses[msg.node] = msg

    watch = PlantWatch(supervisor)
    sub = supervisor.session.declare_subscriber(keys.all_status, on_status)
    try:
        garbage = [b"", b"\xff\xfe", b"{not json", b'{"type": "BaseTwistCommand", "vx": NaN}',
                   b'{"type": "ArmJointVelocityCommand", "stamp_ns": 1, "seq": 0, "qd": [1e9, 0, 0, 0, 0, 0]}',
                   b'{"type": "BaseTwistCommand", "stamp_ns": 1, "seq": 0, "vx": 50.0, "vy": 0.0, "wz": 0.0}',
                   b'{"type": "ArmJointState", "stamp_ns": 1, "seq": 0, "q": [0, 0], "qd": [0, 0]}']
        targets = [keys.cmd_arm_joint_velocity, keys.cmd_base_twist, keys.state_arm_joints, keys.state_base_odom,
                   keys.state_base_pose, keys.plan_tasks, keys.plant_cmd_arm, keys.plant_cmd_base]
        started = time.monotonic()
        for _ in range(5):
            for key in targets:
                for payload in garbage:
                    supervisor.session.put(key, payload)
            time.sleep(0.1)
        time.sleep(2.5)  # at least one status period of every node
        moved = [v for t, v in watch.speed_since(started)]
        supervisor.poll()
    finally:
        sub.undeclare()
        watch.close()
        supervisor.stop()
    assert moved and max(moved) < 1e-3
    assert supervisor.failure is None
    for node in ("ur10", "ridgeback", "htmpc", "simplant"):
        assert statuses[node].dropped_messages > 0, (node, statuses[node])
