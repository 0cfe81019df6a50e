"""The security of the running stack on one host without credentials (issue 21, Security), in one stack run.

Tried as a hostile peer would on the stack before this issue: a foreign session's fresh-stamped twist moved the
base 1.06 m and the arm 1.45 rad (the second-publisher report degraded the driver, the controller commanded zero
and the intruder drove alone; a copied publisher id hid it), a forged ``state/base/pose`` made the controller
drive the base 0.40 m, a forged task window was followed, and a stream of 5 MB valid payloads stalled every
node's callbacks while the recorder wrote 462 MB of them.

Here, on the sim profile (on a free port) with the recorder and a slow mission, one after the other: the
intruder on both command keys under its own id, then on the base under the controller's copied id; a forged
pose; a forged window; each time the robot holds (the plant's own state says so), a status names it, a resume
while the intruder is on is refused, and ``htmpc-stack plan resume`` once it is gone lets the mission go on.
Then a stream of 5 MB and 200 kB payloads in turn: the 5 MB ones dropped by Zenoh at the link, the 200 kB ones
undecoded by each subscriber (above the key's cap), counted; the nodes keep their rates, the recorder stays small.
The mission then completes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers import free_port, wait_until

from drivers.logic import QUIET_BEFORE_RESUME_S
from htmpc_stack.keys import SMALL_PAYLOAD_BYTES, ZENOH_MAX_MESSAGE_BYTES, Keys
from htmpc_stack.messages import (
    HOLD_PREFIX,
    ArmJointState,
    ArmJointVelocityCommand,
    BasePose,
    BaseTwistCommand,
    Message,
    PlantBaseState,
    Task,
    TaskReference,
    TaskWindow,
    decode,
)
from htmpc_stack.profile import derive_profile
from htmpc_stack.profile_recorder import recording_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from stack_cli.main import main
from stack_cli.monitor import MissionMonitor

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
KEYS = Keys("mm1")
MISSION = """\
name: slow
window_size: 2
tasks:
  - {kind: base_line, name: base_slow, position: [0.6, 0.0], speed: 0.03, tolerance: 0.1, serves: reach}
  - {kind: ee_target, name: reach, position: [2.15, 0.1, 0.8], tolerance: 0.03, hold: 0.3}
"""
MOVING = 0.01  # [m/s or rad/s] the plant moves under the controller's commands
AT_REST = 2e-3


class Plant:
    """The simulated robot's truth: base pose and twist, arm rates (plant/state/*), from Zenoh's thread."""

    def __init__(self, supervisor: Supervisor) -> None:
        self._lock = threading.Lock()
        self.base: list[tuple[float, PlantBaseState]] = []
        self.arm: list[tuple[float, ArmJointState]] = []
        session = supervisor.session
        self._subs = [session.declare_subscriber(KEYS.plant_state_base, self._on_base),
                      session.declare_subscriber(KEYS.plant_state_arm, self._on_arm)]

    def _on_base(self, sample) -> None:
        with self._lock:
            self.base.append((time.monotonic(), decode(bytes(sample.payload), PlantBaseState)))

    def _on_arm(self, sample) -> None:
        with self._lock:
            self.arm.append((time.monotonic(), decode(bytes(sample.payload), ArmJointState)))

    def speed(self) -> float:
        with self._lock:
            base, arm = self.base[-1][1], self.arm[-1][1]
        return max(abs(base.vx), abs(base.vy), abs(base.wz), float(np.max(np.abs(arm.qd))))

    def position(self) -> np.ndarray:
        with self._lock:
            base, arm = self.base[-1][1], self.arm[-1][1]
        return np.array([base.x, base.y, base.yaw, *arm.q])

    def max_speed_since(self, t0: float) -> float:
        with self._lock:
            bases = [abs(b.vx) + abs(b.vy) for t, b in self.base if t >= t0]
            arms = [float(np.max(np.abs(a.qd))) for t, a in self.arm if t >= t0]
        return max([*bases, *arms, 0.0])

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()


class Attacker:
    """A foreign session's stream on one key, on its own thread: ``make(seq)`` builds each message, sent with
    the Zenoh attachment ``publisher_id`` (its own, or a copied one) every ``period_s``."""

    def __init__(self, supervisor: Supervisor, key: str, publisher_id: str, make: Callable[[int], Message | bytes],
                 period_s: float = 0.01) -> None:
        self._publisher = supervisor.session.declare_publisher(key, express=True)
        self._id, self._make, self._period_s = publisher_id.encode(), make, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(self._period_s):
            message = self._make(seq)
            payload = message if isinstance(message, bytes) else message.encode()
            self._publisher.put(payload, attachment=self._id)
            seq += 1

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self._publisher.undeclare()


@pytest.fixture
def stack(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[Supervisor, Path, Path]]:
    mission = tmp_path / "slow.yaml"
    mission.write_text(MISSION)
    monkeypatch.setenv("HTMPC_RECORD_DIR", str(tmp_path / "recordings"))
    profile = derive_profile(packaged_profile("sim"), tmp_path / "profile.yaml",
                             router=f"tcp/127.0.0.1:{free_port()}", settings={"planner": {"mission": str(mission)}})
    supervisor = Supervisor(recording_profile(profile, record=True), tmp_path / "logs", startup_timeout_s=240)
    supervisor.start()
    try:
        yield supervisor, profile.path, tmp_path / "recordings"
    finally:
        supervisor.stop()
        assert all(p.exited() is not None for p in supervisor.processes.values())


def test_the_robot_holds_for_intruders_and_forgeries_resumes_on_the_operators_word_and_survives_a_flood(stack):
    supervisor, profile, recordings = stack
    monitor = MissionMonitor(supervisor)
    plant = Plant(supervisor)
    attackers: list[Attacker] = []
    controller_ids: set[str] = set()
    id_sub = supervisor.session.declare_subscriber(
        KEYS.cmd_base_twist, lambda s: controller_ids.add(s.attachment.to_bytes().decode()) if s.attachment else None)

    def detail(node: str) -> str:
        status = monitor.nodes.get(node)
        return status.detail or "" if status is not None and status.state == "degraded" else ""

    def attack(*streams: Attacker) -> float:
        attackers.extend(streams)
        return time.monotonic()

    def stop_attack() -> None:
        while attackers:
            attackers.pop().stop()

    def resume() -> int:
        return main(["plan", "resume", "--profile", str(profile)])

    def held_then_resumed(holders: dict[str, str], started_s: float) -> None:
        """Each of ``holders`` (node -> words its hold must name) holds, the plant stops and stays where it
        stopped while the attack goes on, a resume during it is refused; then the attack ends and a resume once
        it is gone brings the motion back."""
        for node, words in holders.items():
            wait_until(lambda node=node: detail(node).startswith(HOLD_PREFIX), f"{node} to hold", timeout_s=10.0)
            assert words in detail(node), detail(node)
        wait_until(lambda: plant.speed() < AT_REST, "the robot to stop", timeout_s=10.0)
        stopped_s, stopped_at = time.monotonic(), plant.position()
        time.sleep(1.0)  # the attack goes on: the robot must not follow it
        assert plant.max_speed_since(stopped_s + 0.3) < AT_REST
        assert np.max(np.abs(plant.position() - stopped_at)) < 2e-3
        assert resume() == 0
        wait_until(lambda: all("resume was refused" in detail(node) for node in holders), "the refusals",
                   timeout_s=10.0)
        stop_attack()
        time.sleep(QUIET_BEFORE_RESUME_S + 0.3)
        assert all(detail(node).startswith(HOLD_PREFIX) for node in holders)  # nobody resumed yet
        assert plant.speed() < AT_REST
        assert resume() == 0
        wait_until(lambda: plant.speed() > MOVING, "the mission to go on", timeout_s=20.0)
        wait_until(lambda: not any(detail(node).startswith(HOLD_PREFIX) for node in holders), "the holds to end")

    try:
        wait_until(lambda: plant.base and plant.arm and plant.speed() > MOVING, "the mission to move the robot",
                   timeout_s=120.0)
        start_s = time.monotonic()

        # 1. An intruder on both command keys, its own id, fresh stamps.
        held_then_resumed({"ridgeback": "intruder-1", "ur10": "intruder-1"}, attack(
            Attacker(supervisor, KEYS.cmd_base_twist, "intruder-1",
                     lambda seq: BaseTwistCommand(stamp_ns=time.time_ns(), seq=seq, vx=0.5, vy=0.0, wz=0.0)),
            Attacker(supervisor, KEYS.cmd_arm_joint_velocity, "intruder-1",
                     lambda seq: ArmJointVelocityCommand(stamp_ns=time.time_ns(), seq=seq,
                                                         qd=(0.0, 0.8, 0.0, 0.0, 0.0, 0.0)))))
        assert "ridgeback" in (monitor.controller.last_fallback or "") or \
            "ur10" in (monitor.controller.last_fallback or "")  # the controller shows it as a device fault
        assert any(e.startswith("ridgeback holding the robot") for e in monitor.events), monitor.events

        # 2. The controller's own id, copied: only its sequence numbers give it away.
        (copied,) = {i for i in controller_ids if not i.startswith("intruder")}
        held_then_resumed({"ridgeback": "seq went back"}, attack(
            Attacker(supervisor, KEYS.cmd_base_twist, copied,
                     lambda seq: BaseTwistCommand(stamp_ns=time.time_ns(), seq=seq, vx=0.5, vy=0.0, wz=0.0))))

        # 3. A forged pose beside the bridge's, 1 m off the path.
        held_then_resumed({"htmpc": "state/base/pose"}, attack(
            Attacker(supervisor, KEYS.state_base_pose, "forger-1",
                     lambda seq: BasePose(stamp_ns=time.time_ns(), seq=seq, x=0.0, y=1.0, yaw=0.0))))

        # 4. A forged task window beside the planner's: a base target 2 m to the side.
        forged = (Task(id="forged", kind="base", reference=TaskReference.waypoint((0.0, -2.0)), tolerance_m=0.1,
                       hold_s=0.0),)
        held_then_resumed({"htmpc": "plan/tasks"}, attack(
            Attacker(supervisor, KEYS.plan_tasks, "forger-2",
                     lambda seq: TaskWindow(stamp_ns=time.time_ns(), seq=seq, l_o=0, tasks=forged), period_s=0.05)))
        assert "source: holding the robot" in (monitor.controller.last_fallback or "") or \
            monitor.controller.fallback_count > 0

        # 5. A flood of valid payloads on the arm's state key, 5 MB and 200 kB in turn: the 5 MB ones Zenoh drops at
        # the link (above ZENOH_MAX_MESSAGE_BYTES, which every session of zconfig sets); the 200 kB ones pass
        # Zenoh and are dropped undecoded by each subscriber above the key's cap, counted. The loops keep their
        # rates.
        state = ArmJointState(stamp_ns=1, seq=0, q=(0.0,) * 6, qd=(0.0,) * 6).encode()
        huge, big = (state[:-1] + b" " * size + b"}" for size in (5_000_000, 200_000))
        assert len(huge) > ZENOH_MAX_MESSAGE_BYTES > len(big) > SMALL_PAYLOAD_BYTES
        dropped_before = {n: s.dropped_messages for n, s in monitor.nodes.items()}
        flood_s = attack(Attacker(supervisor, KEYS.state_arm_joints, "flooder-1",
                                  lambda seq: huge if seq % 2 else big, period_s=0.05))
        time.sleep(4.0)
        stop_attack()
        wait_until(lambda: monitor.nodes["htmpc"].dropped_messages >= dropped_before["htmpc"] + 10,
                   "the controller to count the dropped payloads", timeout_s=10.0)
        rates = {n: monitor.nodes[n].rate_hz for n in ("htmpc", "ur10", "ridgeback", "planner", "mocap")}
        assert rates["htmpc"] > 60.0 and rates["ur10"] > 75.0 and rates["ridgeback"] > 30.0, rates
        assert rates["planner"] > 12.0 and rates["mocap"] > 60.0, rates
        wait_until(lambda: "above their key's cap" in detail("recorder") or
                   "above their key's cap" in monitor.details.get("recorder", ""), "the recorder's report")
        assert not detail("htmpc").startswith(HOLD_PREFIX)  # oversized payloads are no second source
        assert time.monotonic() - flood_s < 60

        # The mission completes.
        assert supervisor.run_until(lambda: monitor.done, timeout_s=120), (monitor.summary(), supervisor.reports)
        assert time.monotonic() - start_s < 240
    finally:
        stop_attack()
        id_sub.undeclare()
        plant.close()
        monitor.close()
    supervisor.stop()  # the recorder closes its file
    files = list(recordings.glob("*.mcap"))
    assert files and all(path.stat().st_size < 20_000_000 for path in files), [p.stat().st_size for p in files]
