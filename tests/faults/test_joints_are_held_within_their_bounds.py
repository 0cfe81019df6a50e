"""Item 8: a joint pushed past its bound (by injected commands) left the controller 'degraded' for good: it
commanded zero and never recovered; the drivers had no position limits.

Now the UR10 driver holds back motion beyond the joint bounds of the robot description (braking within its
acceleration bounds; motion back in is allowed), and the controller plans from a state outside its bounds
(the relaxed barriers lead it back inside), so the node recovers.
"""

from __future__ import annotations

import logging
import time

import pytest
from helpers import ARM_HOME, Inbox, ScriptedState, fast_peer, running, wait_until

from drivers.ur10.limits import UR10_POSITION_BOUNDS
from htmpc.node.config import HTMPCNodeConfig
from htmpc.node.process import HTMPCNode, build_controller
from htmpc_stack.messages import ArmJointVelocityCommand, NodeStatus, Task, TaskReference, TaskWindow
from mm_description.joints import ARM_JOINTS

from .robot_stack import KEYS, robot_stack

pytestmark = pytest.mark.slow

COMMAND_PERIOD_S = 0.02


def inject(observer, qd0: float, seconds: float) -> None:
    """Fresh shoulder-pan commands at 50 Hz for ``seconds``, as a stray publisher would send them."""
    end = time.monotonic() + seconds
    seq = 0
    while time.monotonic() < end:
        observer.put(KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand(
            stamp_ns=time.time_ns(), seq=seq, qd=(qd0, 0.0, 0.0, 0.0, 0.0, 0.0)).encode())
        seq += 1
        time.sleep(COMMAND_PERIOD_S)


def test_the_driver_stops_a_joint_at_its_bound_and_lets_it_back(tmp_path):
    lower = UR10_POSITION_BOUNDS.lower[0]  # the shoulder pan: [0, pi]; it starts at pi/2
    with robot_stack(tmp_path) as stack:
        start = stack.arm.last()
        assert start is not None and start.q[0] > lower + 1.0
        since = time.monotonic()
        inject(stack.observer, -1.0, seconds=3.0)  # unlimited, it would end 1.4 rad below the bound
        states = stack.arm.since(since)
        assert min(s.q[0] for s in states) > lower - 0.03, "the joint was driven past its bound"
        assert states[-1].q[0] < lower + 0.1 and abs(states[-1].qd[0]) < 0.05  # it went there and stopped
        assert f"position limit: {ARM_JOINTS[0]}" in stack.log("ur10")
        since = time.monotonic()
        inject(stack.observer, 0.5, seconds=0.6)  # back toward the range: executed
        assert stack.arm.since(since)[-1].q[0] > states[-1].q[0] + 0.1


def test_the_controller_plans_a_joint_past_its_bound_back_inside_and_recovers(router, observer, caplog):
    """The shoulder pan 0.7 rad below its bound (beyond the old 0.5 rad slack, which left the node degraded for
    good): the node's commands bring it back inside (the scripted arm follows them) and it reports running."""
    caplog.set_level(logging.INFO)
    controller = build_controller(HTMPCNodeConfig(session=fast_peer(router)))
    node = HTMPCNode(HTMPCNodeConfig(session=fast_peer(router), status_period_s=0.2), controller)
    arms = Inbox(observer, KEYS.cmd_arm_joint_velocity, ArmJointVelocityCommand)
    reports = Inbox(observer, KEYS.status("htmpc"), NodeStatus)
    q = list(ARM_HOME)
    q[0] = UR10_POSITION_BOUNDS.lower[0] - 0.7
    hold = Task(id="hold_base", kind="base", reference=TaskReference.waypoint((0.0, 0.0)), tolerance_m=0.1,
                hold_s=0.0)
    with ScriptedState(observer) as state, running(node):
        state.q = tuple(q)
        state.window = TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=(hold,))
        last = time.monotonic()
        deadline = last + 20.0
        while state.q[0] < UR10_POSITION_BOUNDS.lower[0] + 0.01:  # a perfect servo: the arm follows the commands
            assert time.monotonic() < deadline, f"not back inside: q = {state.q}"
            time.sleep(0.01)
            now = time.monotonic()
            command = arms.last()
            if command is not None:
                state.q = tuple(qi + (now - last) * vi for qi, vi in zip(state.q, command.qd, strict=True))
            last = now
        back = time.monotonic()
        wait_until(lambda: any(r.state == "running" for r in reports.messages(back + 0.5)), "a running status",
                   timeout_s=10.0)
    assert node.rejected_inputs == 0
    assert "planning back inside" in caplog.text and "back inside the position bounds" in caplog.text
    arms.close()
    reports.close()
