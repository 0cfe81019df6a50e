"""The htmpc node over real Zenoh (router on a free loopback port, scripted state and task windows)."""

from __future__ import annotations

import json
import math
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from helpers import ARM_HOME, LEASE_MS, Inbox, ScriptedState, fast_peer, running, wait_until

from htmpc.errors import InputError
from htmpc.model import RobotModel
from htmpc.node import HTMPCNode, HTMPCNodeConfig
from htmpc.node_convert import body_to_world, command_fields, state_vector, tasks_from_window, world_to_body
from htmpc.params import RobotLimits
from htmpc.references import ConstantReference, PiecewiseLinearReference
from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    NodeStatus,
    Reference,
    Task,
    TaskWindow,
)
from htmpc_stack.profile import load_profile, node_config
from htmpc_stack.zconfig import peer_config

KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parents[1]
ROBOT = RobotModel()


# --- bus helpers -----------------------------------------------------------------------------------


def node_settings(router: str) -> HTMPCNodeConfig:
    return HTMPCNodeConfig(session=fast_peer(router), status_period_s=0.2)


def window(*tasks: Task, l_o: int = 0) -> bytes:
    return TaskWindow(stamp_ns=time.time_ns(), seq=0, l_o=l_o, tasks=tasks).encode()


def ee_up_window(pose: tuple[float, float, float], lift_m: float = 0.1, base_x_m: float = 1.0) -> bytes:
    """EE 0.1 m above where it is at ``pose`` (level 1); base to world x + 1 m (level 2)."""
    ee = ROBOT.ee_position(np.array([*pose, *ARM_HOME])) + np.array([0.0, 0.0, lift_m])
    return window(
        Task(id="ee_up", kind="ee", reference=Reference.waypoint(ee), tolerance_m=0.02, hold_s=1.0),
        Task(id="base_x", kind="base", reference=Reference.waypoint((pose[0] + base_x_m, pose[1])),
             tolerance_m=0.1, hold_s=0.0),
    )


def is_zero(twist: BaseTwistCommand) -> bool:
    return twist.vx == twist.vy == twist.wz == 0.0


def stopped_last(arms: Inbox, twists: Inbox) -> bool:
    """The last commands published (highest seq: arrival order may differ across routes) are zero."""
    arm, twist = (max(inbox.messages(), key=lambda m: m.seq, default=None) for inbox in (arms, twists))
    return arm is not None and twist is not None and not any(arm.qd) and is_zero(twist)


# --- pure conversions ------------------------------------------------------------------------------
LIBRARY_IMPORTS = """
import importlib, pkgutil, sys, htmpc
names = [m.name for m in pkgutil.walk_packages(htmpc.__path__, "htmpc.") if not m.name.startswith("htmpc.node")]
for name in names:
    importlib.import_module(name)
print(len(names), sorted(m for m in ("zenoh", "htmpc_stack", "mujoco") if m in sys.modules))
"""


def test_the_library_core_imports_no_bus() -> None:
    """Only htmpc.node (and its htmpc.node_* helpers) may reach the bus."""
    out = subprocess.run([sys.executable, "-c", LIBRARY_IMPORTS], cwd=REPO, capture_output=True, text=True, check=True)
    count, loaded = out.stdout.split(" ", 1)
    assert int(count) > 10 and loaded.strip() == "[]"


def test_base_frames_and_the_state_vector() -> None:
    assert body_to_world(math.pi / 2, 1.0, 0.0) == pytest.approx((0.0, 1.0))
    assert world_to_body(math.pi / 2, 1.0, 0.0) == pytest.approx((0.0, -1.0))
    assert world_to_body(0.7, *body_to_world(0.7, 0.3, -0.2)) == pytest.approx((0.3, -0.2))
    pose = BasePose(stamp_ns=0, seq=0, x=1.0, y=-2.0, yaw=math.pi / 2 + 2 * math.pi)
    arm = ArmJointState(stamp_ns=0, seq=0, q=ARM_HOME, qd=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6))
    odom = BaseOdometry(stamp_ns=0, seq=0, vx=0.2, vy=0.0, wz=0.3, x=None, y=None, yaw=None)
    x = state_vector(pose, arm, odom)
    np.testing.assert_allclose(x[:3], [1.0, -2.0, math.pi / 2])  # yaw wrapped to [-π, π)
    np.testing.assert_allclose(x[3:9], ARM_HOME)
    np.testing.assert_allclose(x[9:12], [0.0, 0.2, 0.3], atol=1e-12)  # forward at yaw π/2 is world +y
    np.testing.assert_allclose(x[12:], arm.qd)
    qd, twist = command_fields(np.array([0.3, 0.0, 0.1, 1, 2, 3, 4, 5, 6]), math.pi / 2)
    assert qd == (1, 2, 3, 4, 5, 6) and twist == pytest.approx((0.0, -0.3, 0.1))


def test_task_window_becomes_controller_tasks() -> None:
    epoch_ns = 1_700_000_000_000_000_000
    line = Reference(start_ns=epoch_ns + 2_000_000_000, t_s=(0.0, 4.0), points=((0.0, 0.0), (2.0, 0.0)))
    message = TaskWindow(stamp_ns=0, seq=0, l_o=3, tasks=(
        Task(id="ee1", kind="ee", reference=Reference.waypoint((0.0, 2.0, 0.8)), tolerance_m=0.02, hold_s=1.0),
        Task(id="base2", kind="base", reference=line, tolerance_m=0.8, hold_s=0.0),
    ))
    ee, base = tasks_from_window(message, epoch_ns, RobotLimits())
    assert (ee.kind, ee.name, base.kind, base.name) == ("ee", "ee1", "base", "base2")
    assert isinstance(ee.reference, ConstantReference) and isinstance(base.reference, PiecewiseLinearReference)
    np.testing.assert_allclose(ee.reference.at(123.0), [0.0, 2.0, 0.8])
    # Controller time counts from the epoch: the line starts at 2 s and takes 4 s.
    np.testing.assert_allclose(base.reference.sample(np.array([0.0, 2.0, 4.0, 6.0, 9.0])),
                               [[0, 0], [0, 0], [1, 0], [2, 0], [2, 0]])
    far = Task(id="far", kind="base", reference=Reference.waypoint((50.0, 0.0)), tolerance_m=0.1, hold_s=0.0)
    with pytest.raises(InputError, match="far.*outside the reachable box"):
        tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=(far,)), epoch_ns, RobotLimits())
    reachable = Task(id="reach", kind="ee", reference=Reference.waypoint((11.0, 0.0, 0.8)), tolerance_m=0.1, hold_s=0)
    assert tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=(reachable,)), epoch_ns, RobotLimits())


def test_settings_have_defaults_and_are_checked() -> None:
    profile = load_profile(REPO / "profiles" / "sim.yaml")
    config = node_config(profile, "htmpc", HTMPCNodeConfig, prepare=[["ee"], ["base", "ee"]])
    assert config.prepare == (("ee",), ("base", "ee"))
    assert config.controller_config().limits.v_max[0:2].tolist() == [config.base_speed_limit_m_s] * 2
    defaults = HTMPCNodeConfig(session=peer_config())
    assert (defaults.name, defaults.rate_hz, defaults.control_rate_hz) == ("htmpc", 100.0, 10.0)
    for bad, match in [({"control_rate_hz": 0.0}, "control_rate_hz"), ({"control_rate_hz": 200.0}, "exceeds"),
                       ({"plan_timeout_s": 0.05}, "control period"), ({"prepare": [["ee", "arm"]]}, "prepare"),
                       ({"base_speed_limit_m_s": -0.5}, "base_speed_limit_m_s")]:
        with pytest.raises(ValueError, match=match):
            HTMPCNodeConfig(session=peer_config(), **bad)


# --- the node over Zenoh ---------------------------------------------------------------------------
def test_commands_at_100_hz_move_toward_the_tasks_and_status_at_10_hz(router: str, observer: zenoh.Session) -> None:
    pose = (0.0, 0.0, math.pi / 2)  # facing world +y: world +x is the base's -y
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    statuses = Inbox(observer, KEYS.ctrl_status, ControllerStatus)
    node = HTMPCNode(node_settings(router))
    with ScriptedState(observer) as state, running(node):
        state.pose = pose
        state.window = ee_up_window(pose)
        wait_until(lambda: any(s.window_ids for s in statuses.messages()), "a solved step")
        start = time.monotonic()
        time.sleep(1.0)
        end = time.monotonic()
    arm_times = [t for t, _ in arms.items if start <= t < end]
    status_window = [s for t, s in statuses.items if start <= t < end]
    # The loop's 100 Hz plus each plan's first command, sent as its solve returns (10 per second); never
    # faster than that, slower only by the odd late wake-up of a loaded machine.
    assert 80 <= len(arm_times) <= 102 + 11, len(arm_times)
    assert statistics.median(np.diff(arm_times)) == pytest.approx(0.01, abs=0.001)
    assert 7 <= len(status_window) <= 11, len(status_window)
    # Every step solves the window; a loaded machine may cost one step (a late state or a missed tick).
    solved = [s for s in status_window if s.window_ids == ("ee_up", "base_x")]
    assert len(solved) >= len(status_window) - 1, status_window
    assert status_window[-1].fallback_count + status_window[-1].deadline_misses <= 1, status_window[-1]
    assert status_window[0].task_errors_m[1] == pytest.approx(1.0, abs=0.05)
    # Provenance: each solve names the newest state sample it ran on, and its plan's commands carry it.
    sources = {arm.source_stamp_ns for arm in arms.messages(start)}
    assert all(0 < s.source_stamp_ns < s.stamp_ns for s in status_window)
    assert all(s.source_stamp_ns in sources for s in status_window[:-1])
    assert all(arm.stamp_ns > arm.source_stamp_ns for arm in arms.messages(start))
    assert statistics.median(s.solve_time_ms for s in status_window) < 100.0
    # Signs: the base drives to world +x (body -y), the EE rises.
    q = np.array([*pose, *ARM_HOME])
    jac = ROBOT.frame_jacobian(q, ROBOT.ee_frame_id)
    moving = list(zip(arms.messages(start), twists.messages(start), strict=False))[5:60]
    for arm, twist in moving:
        v = np.array([*body_to_world(pose[2], twist.vx, twist.vy), twist.wz, *arm.qd])
        assert (jac @ v)[2] > 0.0
    assert statistics.median(tw.vy for _, tw in moving) < -0.01
    assert statistics.median(abs(tw.vx) for _, tw in moving) < 0.5 * statistics.median(abs(tw.vy) for _, tw in moving)
    # Shutdown commands zero last.
    wait_until(lambda: stopped_last(arms, twists), "zero commands on shutdown")
    for inbox in (arms, twists, statuses):
        inbox.close()


@pytest.mark.parametrize("velocity_state", ["commanded", "measured"])
def test_a_new_plan_continues_the_command_when_the_robot_lags(router: str, observer: zenoh.Session,
                                                              velocity_state: str) -> None:
    """The scripted robot does not move at all (the extreme of a lagging velocity servo). Planned from the
    command, successive arm commands change no faster than the acceleration bound; planned from the
    measured (zero) velocity, every re-plan steps the command back by a tenth of a second of acceleration."""
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    statuses = Inbox(observer, KEYS.ctrl_status, ControllerStatus)
    node = HTMPCNode(HTMPCNodeConfig(session=fast_peer(router), status_period_s=0.2, velocity_state=velocity_state))
    with ScriptedState(observer) as state, running(node):
        state.window = ee_up_window(state.pose, lift_m=0.3)
        wait_until(lambda: any(s.window_ids for s in statuses.messages()), "a solved step")
        start = time.monotonic()
        time.sleep(1.0)
        end = time.monotonic()
    commands = sorted((arm for t, arm in arms.items if start <= t < end), key=lambda arm: arm.stamp_ns)
    qd = np.array([arm.qd for arm in commands])
    dt = np.maximum(np.diff([arm.stamp_ns * 1e-9 for arm in commands]), 0.01)  # commands 10 ms apart, or closer
    rate = np.abs(np.diff(qd, axis=0)) / dt[:, None] / RobotLimits().a_max[3:]  # fraction of the bound
    assert len(commands) > 50 and np.abs(qd).max() > 0.05  # the arm is asked to move
    if velocity_state == "commanded":
        assert rate.max() <= 1.05, rate.max()
    else:
        assert rate.max() > 3.0, rate.max()
    for inbox in (arms, statuses):
        inbox.close()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")  # the thread's traceback
def test_a_failing_control_thread_stops_the_node_at_zero(router: str, observer: zenoh.Session) -> None:
    """A bug in the control thread must not leave a node that runs on without a controller."""
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    node = HTMPCNode(node_settings(router))

    def broken(*_args: object) -> None:
        raise ValueError("a bug in the controller")

    node._controller.step = broken  # type: ignore[method-assign]
    with pytest.raises(RuntimeError, match="control thread failed") as failure:
        with ScriptedState(observer) as state, running(node):
            state.window = ee_up_window(state.pose)
            wait_until(lambda: node.stopping, "the node stopping on its own")
    assert isinstance(failure.value.__cause__, ValueError)
    wait_until(lambda: stopped_last(arms, twists), "zero commands on the way out")
    for inbox in (arms, twists):
        inbox.close()


def test_stale_state_commands_zero_and_reports_degraded(router: str, observer: zenoh.Session) -> None:
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    statuses = Inbox(observer, KEYS.ctrl_status, ControllerStatus)
    reports = Inbox(observer, KEYS.status("htmpc"), NodeStatus)
    node = HTMPCNode(node_settings(router))
    with ScriptedState(observer) as state, running(node):
        state.window = ee_up_window(state.pose)
        wait_until(lambda: any(not is_zero(tw) for tw in twists.messages()), "a motion command")
        wait_until(lambda: statuses.last() is not None, "a status")  # it follows a plan's first command
        before = statuses.last().fallback_count
        state.paused.set()
        paused = time.monotonic()
        wait_until(lambda: statuses.last().fallback_count >= before + 2, "two held control periods")
        held = statuses.last()
        assert held.last_fallback.startswith("state: no base pose, arm joints, base odometry") and held.window_ids == ()
        stale_from = paused + node.config.state_timeout_s + 0.05
        wait_until(lambda: len(twists.messages(stale_from)) >= 10, "commands after the state went stale")
        assert all(is_zero(tw) for tw in twists.messages(stale_from))
        wait_until(lambda: any(r.state == "degraded" for r in reports.messages(paused)), "a degraded NodeStatus")
        state.paused.clear()
        resumed = time.monotonic()
        wait_until(lambda: any(not is_zero(tw) for tw in twists.messages(resumed)), "motion after the state returns")
        wait_until(lambda: any(r.state == "running" for r in reports.messages(resumed + 0.5)), "running again")
    for inbox in (twists, statuses, reports):
        inbox.close()


def test_bad_state_and_task_messages_are_rejected_and_counted(router: str, observer: zenoh.Session) -> None:
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    statuses = Inbox(observer, KEYS.ctrl_status, ControllerStatus)
    good = json.loads(ee_up_window((0.0, 0.0, 0.0)))
    malformed = [
        (KEYS.state_arm_joints, b"\x00\xff garbage"),
        (KEYS.state_base_pose, json.dumps({"type": "BasePose", "stamp_ns": 1, "seq": 1, "x": math.nan, "y": 0,
                                           "yaw": 0}).encode()),
        (KEYS.state_base_odom, b'{"type":"BaseOdometry","stamp_ns":1,"seq":1,"vx":50,"vy":0,"wz":0,"x":null,'
                               b'"y":null,"yaw":null}'),  # 50 m/s: beyond the plausibility bound
        (KEYS.plan_tasks, json.dumps({**good, "tasks": [{**good["tasks"][0], "kind": "arm"}]}).encode()),
        (KEYS.plan_tasks, json.dumps({**good, "l_o": -1}).encode()),
    ]
    node = HTMPCNode(node_settings(router))
    with ScriptedState(observer) as state, running(node):
        state.window = ee_up_window(state.pose)
        wait_until(lambda: any(not is_zero(tw) for tw in twists.messages()), "a motion command")
        for key, payload in malformed:
            observer.put(key, payload)
        wait_until(lambda: node.dropped_messages == len(malformed), "the malformed payloads to be dropped")
        # Valid messages the controller cannot use: an unreachable task, a base 50 m away.
        far = Task(id="far", kind="base", reference=Reference.waypoint((50.0, 0.0)), tolerance_m=0.1, hold_s=0.0)
        state.window = None  # stop re-sending the good window, or it may replace this one before the node reads it
        observer.put(KEYS.plan_tasks, window(far, l_o=1))
        wait_until(lambda: node.rejected_inputs == 1, "the unreachable window to be rejected")
        wait_until(lambda: "rejected task window" in (statuses.last().last_fallback or ""), "status of the window")
        assert statuses.last().window_ids in ((), ("ee_up", "base_x"))  # the previous window is kept
        state.pose = (50.0, 0.0, 0.0)
        wait_until(lambda: node.rejected_inputs >= 2, "the out-of-range state to be rejected")
        wait_until(lambda: "rejected input" in (statuses.last().last_fallback or ""), "status of the state")
        outside = time.monotonic()
        time.sleep(0.2)
        assert all(is_zero(tw) for tw in twists.messages(outside))
        state.pose = (0.0, 0.0, 0.0)
        back = time.monotonic()
        wait_until(lambda: any(not is_zero(tw) for tw in twists.messages(back)), "motion with a good state again")
        # A plan's first command goes out as its solve returns, its status on the next loop tick.
        wait_until(lambda: statuses.last().window_ids == ("ee_up", "base_x"), "the status of a solved step")
    for inbox in (twists, statuses):
        inbox.close()


def test_the_entry_point_runs_with_empty_settings_and_stops_at_zero(
    router: str, observer: zenoh.Session, tmp_path: Path
) -> None:
    profile = tmp_path / "profile.yaml"
    profile.write_text(f"robot: mm1\nrouter: {router}\nlease_ms: {LEASE_MS}\ngroups: [[htmpc]]\n"
                       "processes: {htmpc: {module: htmpc.node, settings: {}}}\n")
    twists = Inbox(observer, KEYS.cmd_base_twist, BaseTwistCommand)
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    with ScriptedState(observer) as state:
        process = subprocess.Popen([sys.executable, "-m", "htmpc.node", "--profile", str(profile)], cwd=REPO)
        try:
            wait_until(lambda: twists.messages(), "commands from the process", timeout_s=20.0)
            state.window = ee_up_window(state.pose)
            wait_until(lambda: any(not is_zero(tw) for tw in twists.messages()), "a motion command")
            process.send_signal(signal.SIGTERM)
            assert process.wait(timeout=10.0) == 0
        finally:
            process.kill()
            process.wait()
    wait_until(lambda: stopped_last(arms, twists), "zero commands last")
    for inbox in (twists, arms):
        inbox.close()
