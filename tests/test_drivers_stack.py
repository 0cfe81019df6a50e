"""The simulated robot as processes over real Zenoh on loopback: simplant, both drivers and the mocap bridge.

One stack per module (``python -m`` each, as the supervisor starts them); the test process runs the
router and an observer that commands the robot like the controller would and reads the plant's truth.
Wall-clock checks (``realtime``): rates and latencies have tolerances that hold on a loaded 2-core machine;
the drivers' decisions themselves are tested on given times in test_drivers_safety.py.
"""

import math
import os
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import zenoh
from helpers import LEASE_MS, free_port, wait_until

from drivers.ur10.limits import UR10_LIMITS
from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    Message,
    NodeStatus,
    PlantBaseState,
    TrackedBody,
    decode,
)
from htmpc_stack.zconfig import loopback_endpoint, open_session, peer_config, router_config
from mm_description.limits import BASE_MAX_ACCELERATION_M_S2 as MAX_ACCELERATION_M_S2
from simplant import CHAIR_NAMES, PERSON_NAMES

pytestmark = pytest.mark.realtime

KEYS = Keys("mm1")
WATCHDOG_S = 0.2
COMMAND_PERIOD_S = 0.02  # the test commands at 50 Hz
REPO = Path(__file__).resolve().parents[1]
NODES = {"simplant": "simplant.node", "ur10": "drivers.ur10", "ridgeback": "drivers.ridgeback", "mocap": "mocap_bridge"}
PROFILE = """\
robot: mm1
router: {router}
lease_ms: {lease_ms}
groups: [[simplant], [ur10, ridgeback, mocap]]
processes:
  simplant: {{module: simplant.node, settings: {{status_period_s: 0.2}}}}
  ur10: {{module: drivers.ur10, settings: {{backend: sim, watchdog_s: {watchdog_s}, status_period_s: 0.2}}}}
  ridgeback: {{module: drivers.ridgeback, settings: {{backend: sim, watchdog_s: {watchdog_s}, status_period_s: 0.2}}}}
  mocap: {{module: mocap_bridge, settings: {{backend: sim, status_period_s: 0.2}}}}
"""


@dataclass(frozen=True)
class Received:
    """A decoded message and when the observer got it: ``at_s`` [s, monotonic], ``wall_ns`` [ns, wall clock]."""

    at_s: float
    wall_ns: int
    message: Message


class Watch:
    """Every valid message on one key (wildcards allowed), with receive times, gathered from Zenoh's thread."""

    def __init__(self, session: zenoh.Session, key: str, msg_type: type[Message]) -> None:
        self.items: list[Received] = []
        self._type = msg_type
        self._subscriber = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        at_s, wall_ns = time.monotonic(), time.time_ns()
        self.items.append(Received(at_s, wall_ns, decode(sample.payload.to_bytes(), self._type)))

    def latest(self) -> Message:
        return self.items[-1].message

    def since(self, start_s: float, end_s: float = math.inf) -> list[Message]:
        return [item.message for item in self.received(start_s, end_s)]

    def received(self, start_s: float, end_s: float = math.inf) -> list[Received]:
        return [item for item in list(self.items) if start_s <= item.at_s < end_s]


@dataclass
class Stack:
    """The running processes and the observer's view of them."""

    session: zenoh.Session
    processes: dict[str, subprocess.Popen]
    watches: dict[str, Watch]
    logs: Path

    def watch(self, name: str) -> Watch:
        return self.watches[name]

    def status(self, node: str) -> NodeStatus:
        reports = [m for m in self.watch("status").since(0.0) if isinstance(m, NodeStatus) and m.node == node]
        return reports[-1]

    def plant_velocity(self) -> np.ndarray:
        """True base twist and joint rates, from the newest plant messages."""
        base, arm = self.watch("plant_base").latest(), self.watch("plant_arm").latest()
        return np.array([base.vx, base.vy, base.wz, *arm.qd])

    def plant_position(self) -> np.ndarray:
        base, arm = self.watch("plant_base").latest(), self.watch("plant_arm").latest()
        return np.array([base.x, base.y, base.yaw, *arm.q])

    def at_rest(self, tolerance: float = 1e-3) -> bool:
        return float(np.max(np.abs(self.plant_velocity()))) < tolerance

    def command(self, key: str, duration_s: float, **fields: object) -> float:
        """Publish a command message built from ``fields`` at 50 Hz for ``duration_s``; returns the last send time."""
        msg_type = ArmJointVelocityCommand if "qd" in fields else BaseTwistCommand
        publisher = self.session.declare_publisher(key, express=True)
        start_s, seq = time.monotonic(), 0
        while True:
            publisher.put(msg_type(stamp_ns=time.time_ns(), seq=seq, **fields).encode())
            last_s = time.monotonic()
            seq += 1
            if last_s - start_s >= duration_s:
                publisher.undeclare()
                return last_s
            time.sleep(max(0.0, start_s + seq * COMMAND_PERIOD_S - time.monotonic()))

    def settle(self) -> None:
        """Wait for the robot to stop (the watchdogs stop it once commands end)."""
        wait_until(self.at_rest, "the robot to come to rest", timeout_s=5.0)


def stop_process(process: subprocess.Popen) -> int:
    """SIGTERM by PID, wait; SIGKILL if it does not exit. Returns the exit status of the SIGTERM."""
    if process.poll() is None:
        os.kill(process.pid, signal.SIGTERM)
    try:
        return process.wait(timeout=10.0)
    except subprocess.TimeoutExpired:
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
        return -signal.SIGKILL


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    tmp = tmp_path_factory.mktemp("stack")
    endpoint = loopback_endpoint(free_port())
    profile = tmp / "profile.yaml"
    profile.write_text(PROFILE.format(router=endpoint, lease_ms=LEASE_MS, watchdog_s=WATCHDOG_S))
    router = open_session(router_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    session = open_session(peer_config([endpoint], lease_ms=LEASE_MS, scouting_delay_ms=0))
    watches = {
        "plant_arm": Watch(session, KEYS.plant_state_arm, ArmJointState),
        "plant_base": Watch(session, KEYS.plant_state_base, PlantBaseState),
        "plant_cmd_base": Watch(session, KEYS.plant_cmd_base, BaseTwistCommand),
        "arm": Watch(session, KEYS.state_arm_joints, ArmJointState),
        "odom": Watch(session, KEYS.state_base_odom, BaseOdometry),
        "pose": Watch(session, KEYS.state_base_pose, BasePose),
        "bodies": Watch(session, KEYS.all_bodies, TrackedBody),
        "status": Watch(session, KEYS.all_status, NodeStatus),
    }
    processes: dict[str, subprocess.Popen] = {}
    try:
        for name, module in NODES.items():
            with open(tmp / f"{name}.log", "wb") as log:
                processes[name] = subprocess.Popen(
                    [sys.executable, "-m", module, "--profile", str(profile), "--name", name],
                    cwd=REPO,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
        stack = Stack(session, processes, watches, tmp)
        for name in ("plant_arm", "plant_base", "arm", "odom", "pose", "bodies"):
            wait_until(lambda name=name: stack.watch(name).items, f"messages on {name}", timeout_s=20.0)
        yield stack
    finally:
        statuses = {name: stop_process(process) for name, process in processes.items()}
        session.close()
        router.close()
    assert statuses == dict.fromkeys(NODES, 0), f"exit statuses {statuses}; logs in {tmp}"


def test_state_is_published_at_the_configured_rates(stack: Stack) -> None:
    """At least 60 % of each nominal rate over 2.5 s (a busy machine delays processes, never speeds them up)
    and never faster than nominal."""
    start_s = time.monotonic()
    time.sleep(2.5)
    end_s = time.monotonic()

    def rate(name: str, body: str | None = None) -> float:
        messages = stack.watch(name).since(start_s, end_s)
        return len([m for m in messages if body is None or m.name == body]) / (end_s - start_s)

    def at(nominal_hz: float) -> tuple[float, float]:
        return 0.6 * nominal_hz, 1.05 * nominal_hz + 1.0

    def within(value: float, bounds: tuple[float, float]) -> bool:
        return bounds[0] <= value <= bounds[1]

    assert within(rate("arm"), at(125.0)), rate("arm")  # UR10
    assert within(rate("odom"), at(50.0)), rate("odom")  # Ridgeback
    assert within(rate("pose"), at(100.0)), rate("pose")  # mocap
    for body in CHAIR_NAMES + PERSON_NAMES:
        assert within(rate("bodies", body), at(100.0)), body
    assert within(rate("plant_arm"), at(250.0)), rate("plant_arm")  # plant: 250 Hz ticks of 2 physics steps
    odom = stack.watch("odom").latest()
    assert (odom.x, odom.y, odom.yaw) == (None, None, None)  # twist only: the pose comes from mocap


def test_arm_state_is_published_on_arrival_with_the_plant_stamps(stack: Stack) -> None:
    start_s = time.monotonic()
    time.sleep(2.0)
    end_s = time.monotonic()
    time.sleep(0.1)  # the plant samples behind the last driver messages have arrived too
    arm = stack.watch("arm").received(start_s, end_s)
    plant_at_s = {item.message.stamp_ns: item.at_s for item in stack.watch("plant_arm").received(start_s - 0.5)}
    stamps = [item.message.stamp_ns for item in arm]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))  # each plant sample at most once, in order
    # Stamped as read: the plant's own stamps (the observer may miss a plant sample the driver got).
    assert len([stamp for stamp in stamps if stamp in plant_at_s]) >= 0.98 * len(stamps)
    # One-way delay from the plant's stamp (same host, same clock): transport and decoding only, no driver tick.
    # Forwarding at the driver's 125 Hz tick adds the time since the newest sample, 0-4 ms.
    delays_ms = [(item.wall_ns - item.message.stamp_ns) / 1e6 for item in arm]
    assert statistics.median(delays_ms) < 10.0, statistics.quantiles(delays_ms, n=10)
    # What the driver adds: its output after the plant sample it carries, both as the observer got them.
    added_ms = [(item.at_s - plant_at_s[item.message.stamp_ns]) * 1e3
                for item in arm if item.message.stamp_ns in plant_at_s]
    assert statistics.median(added_ms) < 3.0, statistics.quantiles(added_ms, n=10)  # a tick: ~4 ms median


def test_arm_joint_velocity_moves_the_joint_within_its_bound(stack: Stack) -> None:
    stack.settle()
    before = stack.plant_position()
    start_s = time.monotonic()
    qd = (0.0, 0.0, 0.0, 0.0, 0.0, -4.0)  # wrist 3 at 4 rad/s: plausible, beyond its 3 rad/s bound
    stack.command(KEYS.cmd_arm_joint_velocity, 1.0, qd=qd)  # 3.2 rad/s^2: at the bound after 0.94 s
    stack.settle()
    moved = stack.plant_position() - before
    assert moved[8] < -2.5  # ramp up, 3 rad/s until the watchdog trips, ramp down: about 3.6 rad
    assert np.max(np.abs(moved[:8])) < 0.01  # nothing else moved
    peak = max(abs(state.qd[5]) for state in stack.watch("arm").since(start_s))
    assert 2.7 < peak <= UR10_LIMITS.max_velocity[5] * 1.01


def test_base_twist_is_executed_in_the_base_frame(stack: Stack) -> None:
    stack.settle()
    # Turn left to about 80 degrees, so that the base and world frames differ.
    publisher = stack.session.declare_publisher(KEYS.cmd_base_twist, express=True)
    seq = 0
    while stack.plant_position()[2] < 1.0:
        publisher.put(BaseTwistCommand(stamp_ns=time.time_ns(), seq=seq, vx=0.0, vy=0.0, wz=1.0).encode())
        seq += 1
        time.sleep(COMMAND_PERIOD_S)
    publisher.undeclare()
    stack.settle()
    for twist, heading in (((0.4, 0.0), 0.0), ((0.0, 0.4), math.pi / 2)):
        before = stack.plant_position()
        start_s = time.monotonic()
        stack.command(KEYS.cmd_base_twist, 1.0, vx=twist[0], vy=twist[1], wz=0.0)
        stack.settle()
        moving = stack.watch("odom").since(start_s)
        dx, dy = (stack.plant_position() - before)[:2]
        yaw = before[2]
        assert math.hypot(dx, dy) > 0.2
        assert abs(math.remainder(math.atan2(dy, dx) - (yaw + heading), 2 * math.pi)) < 0.03
        # Wheel odometry reports the twist in the base frame, mocap the world pose. The fastest sample is the
        # commanded twist (not the last one in a time window: a stalled machine shifts the ramp in time).
        fastest = max(moving, key=lambda odom: math.hypot(odom.vx, odom.vy))
        assert (fastest.vx, fastest.vy) == pytest.approx(twist, abs=0.02)
        pose = stack.watch("pose").since(start_s)[-1]
        assert (pose.x, pose.y, pose.yaw) == pytest.approx(tuple(stack.plant_position()[:3]), abs=2e-3)


def test_watchdog_stops_the_robot_within_limits_when_commands_stop(stack: Stack) -> None:
    stack.settle()
    arm_qd = (0.5, 0.0, 0.0, 0.0, 0.0, 0.0)
    arm = threading.Thread(target=stack.command, args=(KEYS.cmd_arm_joint_velocity, 0.5), kwargs={"qd": arm_qd})
    arm.start()
    stack.command(KEYS.cmd_base_twist, 0.5, vx=0.5, vy=0.0, wz=0.0)
    arm.join()
    last_s = time.monotonic()  # both command streams have ended
    time.sleep(0.1)
    assert stack.plant_velocity()[0] > 0.4  # still moving: the watchdog waits for watchdog_s
    wait_until(lambda: stack.at_rest(0.01), "the watchdog stop", timeout_s=3.0)
    stopped_s = time.monotonic()
    decel_s = max(0.5 / MAX_ACCELERATION_M_S2, 0.5 / UR10_LIMITS.max_acceleration[0])
    assert stopped_s - last_s <= WATCHDOG_S + decel_s + 0.6  # plus servo lag, one tick, transport, load
    ramp = [m.vx for m in stack.watch("plant_cmd_base").since(last_s + WATCHDOG_S - 0.05, stopped_s)]
    assert any(0.05 < vx < 0.45 for vx in ramp), ramp  # a ramp within the limits, not a step to zero
    assert np.all(np.diff(ramp) <= 1e-9) and ramp[-1] == 0.0


BAD_ARM = [
    b'{"type":"ArmJointVelocityCommand","stamp_ns":1,"seq":1,"qd":[NaN,0,0,0,0,0]}',
    b'{"type":"ArmJointVelocityCommand","stamp_ns":1,"seq":1,"qd":[0.5,0,0,0,0]}',  # 5 joints
    b'{"type":"ArmJointVelocityCommand","stamp_ns":1,"seq":1,"qd":[50,0,0,0,0,0]}',  # implausible speed
    b'{"type":"ArmJointVelocityCommand","stamp_ns":1,"seq":1}',  # no qd
    b'{"type":"BaseTwistCommand","stamp_ns":1,"seq":1,"vx":0.5,"vy":0,"wz":0}',  # another type
    b"\x00\xff garbage",
]
BAD_BASE = [
    b'{"type":"BaseTwistCommand","stamp_ns":1,"seq":1,"vx":NaN,"vy":0,"wz":0}',
    b'{"type":"BaseTwistCommand","stamp_ns":1,"seq":1,"vx":1e308,"vy":1e309,"wz":0}',
    b'{"type":"BaseTwistCommand","stamp_ns":1,"seq":1,"vx":10.0,"vy":0,"wz":0}',  # implausible speed
    b'{"type":"BaseTwistCommand","stamp_ns":1,"seq":1,"vx":"0.5","vy":0,"wz":0}',
    b'{"type":"BaseTwistCommand","stamp_ns":1,"seq":1,"vx":[0.5],"vy":0,"wz":0}',
    b"[0.5, 0, 0]",
]


def test_malformed_and_out_of_range_commands_are_rejected_counted_and_nothing_moves(stack: Stack) -> None:
    stack.settle()
    nodes = {"ur10": BAD_ARM, "ridgeback": BAD_BASE, "simplant": BAD_ARM + BAD_BASE}
    wait_until(lambda: all(stack.status(node).state != "starting" for node in nodes), "status reports")
    dropped = {node: stack.status(node).dropped_messages for node in nodes}
    before = stack.plant_position()
    targets = {
        KEYS.cmd_arm_joint_velocity: BAD_ARM,
        KEYS.cmd_base_twist: BAD_BASE,
        KEYS.plant_cmd_arm: BAD_ARM,
        KEYS.plant_cmd_base: BAD_BASE,
    }
    for key, payloads in targets.items():
        for payload in payloads:
            stack.session.put(key, payload)
    expected = {node: dropped[node] + len(bad) for node, bad in nodes.items()}
    wait_until(
        lambda: {node: stack.status(node).dropped_messages for node in nodes} == expected, "the rejections counted"
    )
    assert stack.status("mocap").dropped_messages == 0
    time.sleep(0.3)
    assert stack.at_rest()
    assert np.max(np.abs(stack.plant_position() - before)) < 1e-3


class Stream:
    """A BaseTwistCommand stream at 50 Hz on its own thread, under a publisher id of its choosing (the Zenoh
    attachment), numbered from ``first_seq``: the controller, or an intruder."""

    def __init__(self, session: zenoh.Session, publisher_id: str, vx: float, first_seq: int = 0) -> None:
        self._publisher = session.declare_publisher(KEYS.cmd_base_twist, express=True)
        self._id, self.vx, self._seq = publisher_id.encode(), vx, first_seq
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(COMMAND_PERIOD_S):
            message = BaseTwistCommand(stamp_ns=time.time_ns(), seq=self._seq, vx=self.vx, vy=0.0, wz=0.0)
            self._publisher.put(message.encode(), attachment=self._id)
            self._seq += 1

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()
        self._publisher.undeclare()


def test_a_second_publisher_holds_the_base_until_an_operator_resumes(stack: Stack) -> None:
    """Issue 21: a foreign session's fresh-stamped twist drove the base (the intruder drove alone once the controller
    commanded zero), and a copied publisher id hid it. Now the driver holds the robot on a second source, with its
    own id or a copied one, and only an operator's resume (with the intruder gone) gives it back."""
    from drivers.logic import QUIET_BEFORE_RESUME_S
    from htmpc_stack.messages import HOLD_PREFIX, PlanCommand
    from htmpc_stack.runtime.publishers import SOURCE_OVERLAP_S

    stack.settle()
    controller = Stream(stack.session, "controller-1", vx=0.15)
    intruder: Stream | None = None
    operator = stack.session.declare_publisher(KEYS.plan_command)
    resumes = 0

    def resume() -> None:
        nonlocal resumes
        operator.put(PlanCommand(stamp_ns=time.time_ns(), seq=resumes, command="resume").encode())
        resumes += 1

    def holding() -> str:
        status = stack.status("ridgeback")
        return status.detail or "" if status.state == "degraded" else ""

    try:
        wait_until(lambda: stack.plant_velocity()[0] > 0.14, "the base to follow the controller")
        for intruder_id, first_seq in (("intruder-9", 0), ("controller-1", 0)):  # its own id, then a copied one
            intruder = Stream(stack.session, intruder_id, vx=0.6, first_seq=first_seq)
            wait_until(lambda: holding().startswith(HOLD_PREFIX), "the driver to hold", timeout_s=5.0)
            assert "second source" in holding() and ("intruder-9" in holding() or "seq went back" in holding())
            wait_until(lambda: stack.at_rest(0.01), "the base to stop", timeout_s=5.0)
            held_s = time.monotonic()
            time.sleep(1.0)  # the intruder keeps publishing 0.6 m/s: the base stays where it stopped
            assert max(m.vx for m in stack.watch("plant_cmd_base").since(held_s)) <= 1e-9
            resume()  # the intruder still publishes: refused, and said
            wait_until(lambda: "resume was refused" in holding(), "the refusal", timeout_s=5.0)
            intruder.stop()
            intruder = None
            time.sleep(QUIET_BEFORE_RESUME_S + 0.3)  # the evidence ages out; the controller's stream alone
            assert holding().startswith(HOLD_PREFIX) and stack.at_rest(0.01)  # still held: nobody resumed
            resume()
            wait_until(lambda: stack.plant_velocity()[0] > 0.14,
                       f"the base to follow the controller again ({intruder_id})", timeout_s=5.0)
            assert stack.plant_velocity()[0] < 0.16  # the controller's 0.15 m/s, not the intruder's 0.6
    finally:
        if intruder is not None:
            intruder.stop()
        controller.stop()
        operator.undeclare()
    stack.settle()
    assert "holds the robot" in (stack.logs / "ridgeback.log").read_text()
    time.sleep(SOURCE_OVERLAP_S)  # the next test's publisher is a newcomer, not a second source beside ours


def test_a_stopped_driver_decelerates_then_commands_zero(stack: Stack) -> None:
    """Runs last: it stops the Ridgeback driver (SIGTERM) while the base moves."""
    stack.settle()
    stack.command(KEYS.cmd_base_twist, 0.4, vx=0.6, vy=0.0, wz=0.0)
    stop_s = time.monotonic()
    assert stop_process(stack.processes["ridgeback"]) == 0
    ramp = [m.vx for m in stack.watch("plant_cmd_base").since(stop_s)]
    # The base was moving when the ramp began (on a loaded machine the watchdog may already have started it).
    assert ramp[-1] == 0.0 and ramp[0] > 0.05
    assert np.all(np.diff(ramp) <= 1e-9)
    assert np.max(np.abs(np.diff(ramp))) <= MAX_ACCELERATION_M_S2 * COMMAND_PERIOD_S * 1.01
    stack.settle()


def test_an_unknown_backend_is_a_clear_configuration_error(tmp_path: Path) -> None:
    profile = tmp_path / "profile.yaml"
    profile.write_text(
        "robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[ur10]]\n"
        "processes:\n  ur10: {module: drivers.ur10, settings: {backend: ros2_control}}\n"
    )
    result = subprocess.run(
        [sys.executable, "-m", "drivers.ur10", "--profile", str(profile)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 2
    assert "unknown UR10 backend 'ros2_control'; known: rtde, sim" in result.stderr
