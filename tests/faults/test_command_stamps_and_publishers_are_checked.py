"""Item 7: commands were judged by arrival time only: commands stamped in 1970 or 2255 were executed; a
second publisher of the task window was followed (158 switches in 6 s) without notice.

Now the drivers refuse commands stamped more than ``max_command_age_s`` (0.5 s) from their clock, and the
controller a new window stamped more than ``max_window_age_s`` from its own; every publisher attaches its
id to its samples, and a key whose messages alternate between two publishers is reported (a warning,
``publisher_switches``, the node's NodeStatus ``degraded``).
"""

from __future__ import annotations

import logging
import time

import pytest
from helpers import ARM_HOME, ScriptedState, fast_peer, running, wait_until

from htmpc.node.config import HTMPCNodeConfig
from htmpc.node.process import HTMPCNode, build_controller
from htmpc_stack.messages import ArmJointVelocityCommand, BaseTwistCommand, Task, TaskReference, TaskWindow
from htmpc_stack.node import Node, NodeConfig
from stackbase.units import NS_PER_S

from .robot_stack import KEYS, robot_stack

pytestmark = pytest.mark.slow

STAMP_1970_NS = 1 * NS_PER_S
STAMP_2255_NS = (2255 - 1970) * 31_557_600 * NS_PER_S
COMMAND_PERIOD_S = 0.02


def inject(observer, stamp_ns_of, seconds: float, qd: float = 0.5) -> None:
    """Arm and base commands at 50 Hz for ``seconds``, stamped ``stamp_ns_of()``, as a stray publisher would."""
    end = time.monotonic() + seconds
    seq = 0
    while time.monotonic() < end:
        stamp = stamp_ns_of()
        observer.put(KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand(
            stamp_ns=stamp, seq=seq, qd=(0.0, qd, 0.0, 0.0, 0.0, 0.0)).encode())
        observer.put(KEYS.cmd_base_twist, BaseTwistCommand(stamp_ns=stamp, seq=seq, vx=0.2, vy=0.0, wz=0.0).encode())
        seq += 1
        time.sleep(COMMAND_PERIOD_S)


def test_commands_stamped_in_1970_or_2255_are_not_executed(tmp_path):
    with robot_stack(tmp_path) as stack:
        start = stack.arm.last()
        assert start is not None
        for stamp in (STAMP_1970_NS, STAMP_2255_NS):
            since = time.monotonic()
            inject(stack.observer, lambda stamp=stamp: stamp, seconds=1.0)
            states = stack.arm.since(since)
            assert states, "no plant state while injecting"
            assert max(abs(s.qd[1]) for s in states) < 0.02, "a command with a bad stamp was executed"
            assert abs(states[-1].q[1] - start.q[1]) < 0.01
        ur10 = stack.log("ur10")
        assert "not executed" in ur10 and "refused so far" in ur10, ur10[-2000:]
        assert "not executed" in stack.log("ridgeback")
        # The same commands stamped now are executed: the injection itself works.
        since = time.monotonic()
        inject(stack.observer, time.time_ns, seconds=1.0)
        assert max(abs(s.qd[1]) for s in stack.arm.since(since)) > 0.3


def test_a_second_publisher_of_the_task_window_is_reported(router, observer, caplog):
    caplog.set_level(logging.WARNING)
    controller = build_controller(HTMPCNodeConfig(session=fast_peer(router)))
    node = HTMPCNode(HTMPCNodeConfig(session=fast_peer(router), status_period_s=0.2), controller)
    planner = Node(NodeConfig(name="planner", rate_hz=20.0, session=fast_peer(router)))
    intruder = Node(NodeConfig(name="intruder", rate_hz=20.0, session=fast_peer(router)))
    windows = [planner.publisher(KEYS.plan_tasks, TaskWindow), intruder.publisher(KEYS.plan_tasks, TaskWindow)]
    tasks = [(Task(id=f"base_{i}", kind="base", reference=TaskReference.waypoint((x, 0.0)), tolerance_m=0.1,
                   hold_s=0.0),) for i, x in enumerate((1.0, -1.0))]
    try:
        with ScriptedState(observer) as state, running(node):
            state.q = ARM_HOME
            wait_until(lambda: node._arm.received, "the state")
            for _ in range(40):  # 2 s: the planner's window and an intruder's, alternating at 20 Hz
                for publisher, window in zip(windows, tasks, strict=True):
                    publisher.publish(l_o=0, tasks=window)
                time.sleep(0.05)
            wait_until(lambda: node.publisher_switches >= 10, "the switches to be counted")
        assert set(node._window_in.publishers()) == {windows[0].id, windows[1].id}
        reports = [r.getMessage() for r in caplog.records if "publishers on" in r.getMessage()]
        assert reports and KEYS.plan_tasks in reports[0], caplog.text
        assert windows[0].id in reports[0] and windows[1].id in reports[0]
        assert len(reports) <= 4  # about one line per second, not one per switch
    finally:
        planner.close()
        intruder.close()
