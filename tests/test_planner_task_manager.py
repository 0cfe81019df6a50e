"""The planner as a task manager, on a fake clock: instructions (as ready orders), pause/resume/abort, a task
held until an event, and targets that follow a moved person (docs/PLANNER.md, "The planner as a task manager")."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import zenoh
from helpers import ARM_HOME, Inbox, ScriptedState, fast_peer, running, wait_until

from htmpc.model import RobotModel
from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    BaseOdometry,
    BasePose,
    Instruction,
    PlanAnnouncement,
    PlanCommand,
    PlanProgress,
    TaskWindow,
    TrackedBody,
)
from htmpc_stack.profile import load_profile, node_config
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.runtime import FakeClock, Input, Now
from htmpc_stack.zconfig import peer_config
from planner.architectures import EEWaypoint, HierarchicalTaskArchitecture
from planner.logic import Binding, MissionOrder, PlannerInputs, PlannerLogic, PlannerOutput
from planner.mission import EETarget, Mission
from planner.node import SCENES_DIR, PlannerNode, PlannerNodeConfig
from planner.tasking import PlannedOrder
from stack_cli.run import SAY_PROFILE, say_profile
from stackbase.errors import ConfigError

ROBOT = RobotModel()
KEYS = Keys("mm1")
REPO = Path(__file__).resolve().parent.parent
TICK_S = 0.05
EE_OFFSET = ROBOT.ee_position(np.array([0.0, 0.0, 0.0, *ARM_HOME]))
"""Where the home arm puts the EE with the base at the origin, yaw 0 [m]."""
ARCH = HierarchicalTaskArchitecture(base_tolerance=10.0, ee_hold_time=0.2)
"""Base tasks that complete at the first update that checks them (the tests move the EE by placing the base)."""
RED, BLUE = (2.0, 1.0, float(EE_OFFSET[2])), (-2.0, 1.5, float(EE_OFFSET[2]))


def order(plan_id: str = "p1", *, event: str | None = None) -> MissionOrder:
    mission = ARCH.mission([EEWaypoint(RED, name="red"), EEWaypoint(BLUE, name="blue")])
    if event is not None:
        red = mission.tasks[1]
        assert isinstance(red, EETarget)
        mission = mission.with_task(1, replace(red, completion=replace(red.completion, event=event)))
    body = (RED[0] + 0.35, RED[1])
    return MissionOrder(mission, plan_id=plan_id, architecture=ARCH,
                        bindings=(Binding("red", "person_1", RED, body),))


class Robot:
    """The planner's logic on a fake clock; the EE goes where :meth:`reach` puts the base."""

    def __init__(self, start: MissionOrder | Mission | None) -> None:
        self.clock = FakeClock()
        self.logic = PlannerLogic(start, ROBOT, epoch_ns=self.clock.wall_ns(), state_timeout_s=0.5)
        self.pose = (0.0, 0.0, 0.0)
        self.bodies: tuple[TrackedBody, ...] = ()
        self.last: PlannerOutput | None = None

    def reach(self, ee: tuple[float, ...]) -> None:
        self.pose = (ee[0] - float(EE_OFFSET[0]), ee[1] - float(EE_OFFSET[1]), 0.0)

    def body(self, name: str, x: float, y: float) -> None:
        self.bodies = (TrackedBody(stamp_ns=self.clock.wall_ns(), seq=0, name=name, position=(x, y, 0.0),
                                   quaternion=(0.0, 0.0, 0.0, 1.0)),)

    def run(self, seconds: float) -> PlannerOutput:
        for _ in range(max(1, round(seconds / TICK_S))):
            stamp = self.clock.wall_ns()
            x, y, yaw = self.pose
            inputs = PlannerInputs(
                Input(BasePose(stamp_ns=stamp, seq=0, x=x, y=y, yaw=yaw), 0.0, 1),
                Input(ArmJointState(stamp_ns=stamp, seq=0, q=ARM_HOME, qd=(0.0,) * 6), 0.0, 1),
                Input(BaseOdometry(stamp_ns=stamp, seq=0, vx=0.0, vy=0.0, wz=0.0, x=None, y=None, yaw=None), 0.0, 1),
                (), self.bodies)
            self.last = self.logic.tick(inputs, Now.of(self.clock))
            self.clock.advance(TICK_S)
        assert self.last is not None
        return self.last

    def ids(self) -> list[str]:
        assert self.last is not None and self.last.window is not None
        return [t.id for t in self.last.window.tasks]

    def target(self, task_id: str) -> tuple[float, ...]:
        assert self.last is not None and self.last.window is not None
        return next(t.reference.points[-1] for t in self.last.window.tasks if t.id == task_id)


def test_idle_until_an_order_then_it_runs_to_the_end_and_a_second_order_follows() -> None:
    robot = Robot(None)
    out = robot.run(0.2)
    assert out.window is not None and out.window.tasks == () and out.progress.phase == "idle"
    assert (out.progress.l_o, out.progress.n_tasks, out.progress.task_id) == (0, 0, None)
    assert robot.logic.start(order("p1")) is None
    out = robot.run(TICK_S)
    assert robot.ids() == ["base_to_red", "red"] and out.progress.plan_id == "p1" and out.progress.phase == "running"
    refusal = robot.logic.start(order("p2"))
    assert refusal is not None and refusal.startswith("busy: mission p1 is running")
    robot.reach(RED)
    robot.run(0.5)
    assert robot.ids() == ["blue"]  # red served; the base task to blue completed at once
    robot.reach(BLUE)
    out = robot.run(0.5)
    assert out.progress.phase == "done" and out.progress.l_o == out.progress.n_tasks == 4
    assert robot.logic.start(order("p2")) is None  # done: idle again
    out = robot.run(TICK_S)
    assert out.progress.plan_id == "p2" and out.progress.l_o == 0 and robot.ids() == ["base_to_red", "red"]


def test_pause_holds_an_empty_window_and_resume_reanchors_at_the_state_then() -> None:
    robot = Robot(order())
    robot.run(TICK_S)
    robot.pose = (0.5, 0.0, 0.0)
    robot.run(0.2)
    assert robot.ids() == ["red", "base_to_blue"]
    assert "paused" in robot.logic.command("pause")
    robot.reach(RED)  # even at the target, nothing completes while paused
    out = robot.run(1.0)
    assert out.window is not None and out.window.tasks == () and out.window.l_o == 1
    assert out.progress.phase == "paused" and out.progress.l_o == 1
    assert "resumed" in robot.logic.command("resume")
    robot.pose = (1.0, 0.5, 0.0)
    out = robot.run(TICK_S)
    assert out.progress.phase == "running" and robot.ids() == ["red", "base_to_blue"]
    line = out.window.tasks[1].reference  # type: ignore[union-attr]
    assert line.points[0] == pytest.approx((1.0, 0.5))  # re-anchored where the base stands now
    robot.reach(RED)
    robot.run(0.5)
    assert robot.ids() == ["blue"]
    assert "not paused" in robot.logic.command("resume")


def test_abort_stops_with_an_empty_window_and_the_reason_then_accepts_a_new_order() -> None:
    robot = Robot(order())
    robot.run(0.2)
    said = robot.logic.command("abort")
    out = robot.run(0.2)
    assert "aborted by the operator" in said and out.progress.phase == "stopped"
    assert out.window is not None and out.window.tasks == ()
    assert out.progress.stopped is not None and "aborted by the operator" in out.progress.stopped
    assert "nothing to do" in robot.logic.command("pause")
    assert robot.logic.start(order("p2")) is None
    out = robot.run(TICK_S)
    assert out.progress.phase == "running" and out.progress.stopped is None and robot.ids() == ["base_to_red", "red"]


def test_a_task_held_until_an_event_waits_for_it_with_the_next_base_task_in_the_window() -> None:
    robot = Robot(order(event="ball taken"))
    robot.run(TICK_S)
    robot.reach(RED)
    out = robot.run(3.0)  # far beyond its hold time: the EE task waits for the event
    assert robot.ids() == ["red", "base_to_blue"]  # HT-Arch L = 2: the base task after it is in the window
    assert out.progress.task_id == "red" and out.progress.waiting_for == "ball taken"
    assert not robot.logic.notify_event("ball dropped")
    assert robot.logic.notify_event("ball taken")
    out = robot.run(0.5)
    assert out.progress.task_id == "blue" and out.progress.waiting_for is None and robot.ids() == ["blue"]


def test_a_person_who_moves_beyond_the_threshold_has_their_tasks_replanned_without_stopping() -> None:
    robot = Robot(order())
    robot.run(TICK_S)
    body_x, body_y = RED[0] + 0.35, RED[1]
    robot.body("person_1", body_x + 0.03, body_y)  # within 0.05 m: nothing changes
    robot.run(0.2)
    assert robot.target("red") == pytest.approx(RED) and robot.logic.retargets == 0
    assert robot.ids() == ["red", "base_to_blue"]  # the base task to red is done
    robot.body("person_1", body_x + 0.3, body_y - 0.4)
    out = robot.run(TICK_S)
    moved = (RED[0] + 0.3, RED[1] - 0.4, RED[2])
    assert robot.target("red") == pytest.approx(moved) and robot.logic.retargets == 1
    assert robot.logic.mission is not None and robot.logic.mission.tasks[0] == order().mission.tasks[0]  # done
    assert out.progress.phase == "running" and out.progress.l_o == 1
    robot.body("person_2", 0.0, 0.0)  # a body no task follows
    robot.run(0.2)
    assert robot.logic.retargets == 1
    robot.reach(RED)
    robot.run(0.5)
    assert robot.ids() == ["red", "base_to_blue"]  # not at the old position
    robot.reach(moved)
    robot.run(0.5)
    assert robot.ids() == ["blue"]  # served at the new position
    robot.body("person_1", body_x, body_y)  # back, but its tasks are done: nothing to replan
    robot.run(0.2)
    assert robot.logic.retargets == 1 and robot.target("blue") == pytest.approx(BLUE)


# --- the node's settings, the demo's profile ----------------------------------------------------------
def test_the_node_starts_idle_from_a_mission_file_or_from_an_instruction() -> None:
    idle = PlannerNodeConfig(session=peer_config(), mission="none")
    assert idle.mission_path() is None and idle.initial()[1] is None
    assert PlannerNodeConfig(session=peer_config()).scene_path() == SCENES_DIR / "delivery.yaml"
    said = PlannerNodeConfig(session=peer_config(), instruction="deliver to Yellow, Red, then Blue")
    scene, planned = said.initial()
    assert isinstance(planned, PlannedOrder) and planned.order.plan_id == "start"
    assert [t.name for t in planned.order.mission.tasks][1::2] == ["deliver_yellow", "deliver_red", "deliver_blue"]
    assert {b.body for b in planned.order.bindings} == {"person_1", "person_2", "person_3"}
    assert planned.plan_lines[0] == "1. deliver to Yellow" and scene.entity("Red").body == "person_1"
    with pytest.raises(ConfigError, match="instruction 'dance with Green'"):
        PlannerNodeConfig(session=peer_config(), instruction="dance with Green").initial()
    with pytest.raises(ConfigError, match="architecture"):
        PlannerNodeConfig(session=peer_config(), architecture="xx")


def test_demo_say_runs_the_profile_with_the_planner_given_the_instruction(tmp_path: Path) -> None:
    profile = say_profile(load_profile(packaged_profile("lockstep")), "deliver to Blue", tmp_path,
                          backend="grammar", architecture="st")
    assert profile.path == tmp_path / SAY_PROFILE
    settings = profile.process("planner").settings
    assert settings == {"mission": "delivery", "lockstep": True, "instruction": "deliver to Blue",
                        "backend": "grammar", "architecture": "st"}
    config = node_config(profile, "planner", PlannerNodeConfig)
    planned = config.initial()[1]
    assert isinstance(planned, PlannedOrder) and planned.order.mission.window_size == 1


# --- the node over Zenoh: real time ----------------------------------------------------------------------
@pytest.mark.realtime
def test_the_node_plans_instructions_announces_them_and_obeys_commands(router: str, observer: zenoh.Session) -> None:
    announcements = Inbox(observer, KEYS.plan_announcement, PlanAnnouncement)
    windows = Inbox(observer, KEYS.plan_tasks, TaskWindow)
    progress = Inbox(observer, KEYS.plan_progress, PlanProgress)
    node = PlannerNode(PlannerNodeConfig(mission="none", session=fast_peer(router)))

    def say(plan_id: str, text: str) -> PlanAnnouncement:
        message = Instruction(stamp_ns=time.time_ns(), seq=0, plan_id=plan_id, text=text, backend="grammar",
                              architecture="ht")
        observer.put(KEYS.plan_instruction, message.encode())
        wait_until(lambda: any(a.plan_id == plan_id for a in announcements.messages()), f"the answer to {plan_id}")
        return next(a for a in announcements.messages() if a.plan_id == plan_id)

    def command(name: str) -> None:
        observer.put(KEYS.plan_command, PlanCommand(stamp_ns=time.time_ns(), seq=0, command=name).encode())

    def last_progress() -> PlanProgress:
        return progress.last()  # type: ignore[return-value]

    with ScriptedState(observer), running(node):
        wait_until(lambda: progress.last() is not None and last_progress().phase == "idle", "an idle planner")
        # the window is its own key: it may arrive after the progress
        wait_until(lambda: windows.last() is not None and windows.last().tasks == (), "an empty window")  # type: ignore[union-attr]
        refused = say("p1", "dance with Green")
        assert refused.accepted == "refused" and refused.error and refused.plan == ()
        accepted = say("p2", "deliver to Red, then Blue")
        assert accepted.accepted == "accepted" and accepted.plan[0] == "1. deliver to Red"
        assert any("deliver_red" in line for line in accepted.tasks)
        wait_until(lambda: last_progress().plan_id == "p2", "the plan's progress")
        wait_until(lambda: [t.id for t in windows.last().tasks] == ["base_to_deliver_red", "deliver_red"],
                   "the plan's window")
        busy = say("p3", "deliver to Yellow")
        assert busy.accepted == "refused" and busy.error is not None and busy.error.startswith("busy: mission p2")
        command("pause")
        wait_until(lambda: last_progress().phase == "paused" and windows.last().tasks == (), "a paused plan")
        command("resume")
        wait_until(lambda: last_progress().phase == "running" and len(windows.last().tasks) == 2, "resumed")
        command("abort")
        wait_until(lambda: last_progress().phase == "stopped" and windows.last().tasks == (), "an aborted plan")
        assert "aborted by the operator" in str(last_progress().stopped)
        again = say("p4", "deliver to Yellow")
        assert again.accepted == "accepted"
        wait_until(lambda: last_progress().plan_id == "p4" and last_progress().phase == "running", "the next plan")
    for inbox in (announcements, windows, progress):
        inbox.close()


def test_a_person_who_moves_where_the_base_cannot_serve_them_keeps_their_targets(
    caplog: pytest.LogCaptureFixture,
) -> None:
    robot = Robot(order())
    robot.run(0.2)
    body_x, body_y = RED[0] + 0.35, RED[1]
    robot.body("person_1", body_x - 1.7, body_y - 0.8)  # the target would be 0.36 m from the origin: no stand-off
    with caplog.at_level("WARNING"):
        out = robot.run(0.2)
    assert "cannot follow" in caplog.text and robot.logic.retargets == 0
    assert out.progress.phase == "running" and robot.target("red") == pytest.approx(RED)
