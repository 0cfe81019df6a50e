"""Mission files, the planner's logic on a fake clock, and the planner node over Zenoh (``realtime``)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from helpers import ARM_HOME, Inbox, ScriptedState, fast_peer, running, wait_until

from htmpc.model import RobotModel
from htmpc.node.convert import tasks_from_window
from htmpc.params import RobotLimits
from htmpc_stack.keys import Keys
from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose, NodeStatus, PlanProgress, TaskWindow
from htmpc_stack.runtime import FakeClock, Input, Now
from htmpc_stack.zconfig import peer_config
from planner.architectures import HierarchicalTaskArchitecture
from planner.logic import PlannerInputs, PlannerLogic, PlannerOutput, task_message
from planner.mission import BaseLine, EETarget, Measurement
from planner.mission_file import MissionFileError, load_mission, parse_mission
from planner.node import MISSIONS_DIR, PlannerNode, PlannerNodeConfig, main
from planner.scenarios import DELIVERY_EE_TARGETS
from planner.window import WindowTracker

KEYS = Keys("mm1")
ROBOT = RobotModel()


# --- mission files ---------------------------------------------------------------------------------
def test_the_delivery_mission_is_three_people_one_round_of_ht_arch() -> None:
    mission = load_mission(MISSIONS_DIR / "delivery.yaml")
    assert mission.window_size == 2 and len(mission) == 6 and mission.name == "delivery"
    bases, people = mission.tasks[0::2], mission.tasks[1::2]
    assert all(isinstance(b, BaseLine) for b in bases) and all(isinstance(p, EETarget) for p in people)
    assert [p.position for p in people] == list(DELIVERY_EE_TARGETS)
    assert all((p.completion.tolerance, p.completion.hold_time) == (0.02, 1.0) for p in people)
    assert all((b.speed, b.completion.tolerance) == (0.5, 0.8) for b in bases)
    architecture = HierarchicalTaskArchitecture()
    for base, person in zip(bases, people, strict=True):
        assert base.serves == person.name
        np.testing.assert_allclose(base.position, architecture.base_target(person.position), atol=0.01)
    assert PlannerNodeConfig(session=peer_config()).mission_path() == MISSIONS_DIR / "delivery.yaml"


def test_rounds_repeat_the_tasks_under_new_names() -> None:
    doc = {"rounds": 2, "tasks": [
        {"kind": "base_line", "name": "b", "position": [1, 0], "speed": 0.5, "tolerance": 0.5, "serves": "e"},
        {"kind": "ee_target", "name": "e", "position": [1.5, 0, 0.8], "tolerance": 0.02, "hold": 0.5},
    ]}
    mission = parse_mission(doc)
    assert [t.name for t in mission.tasks] == ["b_r1", "e_r1", "b_r2", "e_r2"]
    assert mission.tasks[2].serves == "e_r2" and mission.window_size == 2


BASE = "{kind: base_line, name: b, position: [1.0, 0.0], speed: 0.5, tolerance: 0.5}"
EE = "{kind: ee_target, name: e, position: [1.5, 0.0, 0.8], tolerance: 0.02, hold: 1.0}"


@pytest.mark.parametrize(("text", "message"), [
    ("[1, 2]", "expected a mapping"),
    ("name: x", "missing tasks"),
    ("tasks: []", "non-empty list"),
    (f"tasks: [{BASE}]\nwindow: 2", r"unknown window; valid: tasks, name, window_size, rounds"),
    (f"tasks: [{BASE}]\nwindow_size: 0", "window_size: expected an integer >= 1"),
    ("tasks: [{name: b, position: [1, 0]}]", r"tasks\[0\]: missing kind; known kinds: base_line, ee_target"),
    ("tasks: [{kind: base_pose, name: b}]", r"tasks\[0\].kind: 'base_pose' is not a task kind"),
    ("tasks: [{kind: base_line, name: b, position: [1, 0], speed: 0.5}]", r"tasks\[0\]: missing tolerance"),
    (f"tasks: [{BASE[:-1]}, colour: red}}]", r":1: tasks\[0\]\.colour: unknown colour; valid: kind, name, position"),
    (f"tasks: [{EE.replace('0.02', '-0.02')}]", r"tasks\[0\].tolerance: expected a finite number > 0, got -0.02"),
    (f"tasks: [{EE.replace('hold: 1.0', 'hold: -1')}]", r"tasks\[0\].hold: expected a finite number >= 0"),
    (f"tasks: [{EE.replace('0.8]', '.nan]')}]", r"tasks\[0\].position: expected 3 finite numbers"),
    (f"tasks: [{BASE.replace('[1.0, 0.0]', '[1.0]')}]", r"tasks\[0\].position: expected 2 finite numbers"),
    (f"tasks: [{BASE.replace('0.5,', 'fast,')}]", r"tasks\[0\].speed: expected a finite number > 0, got 'fast'"),
    (f"tasks: [{BASE.replace('0.5,', 'true,')}]", r"tasks\[0\].speed: expected a finite number > 0, got True"),
    (f"tasks: [{EE.replace('name: e', 'name: Person 1')}]", r"tasks\[0\].name: invalid task name 'Person 1'"),
    (f"tasks: [{EE}, {EE}]", "task names must be unique; repeated: \\['e'\\]"),
    (f"tasks: [{BASE[:-1]}, serves: f}}, {EE}]", r"tasks\[0\].serves: 'f' is not an ee_target"),
    (f"tasks: [{EE[:-1]}, frame: tool}}]", r"tasks\[0\].frame: expected 'world' or 'base', got 'tool'"),
    ("tasks: [unclosed", "not valid YAML"),
])
def test_bad_mission_files_are_rejected_naming_the_file_and_field(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(MissionFileError, match=message) as info:
        load_mission(path)
    assert str(path) in str(info.value)


def test_a_missing_mission_file_fails_the_node_start(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError, match="cannot read mission file"):
        load_mission(tmp_path / "absent.yaml")
    profile = tmp_path / "profile.yaml"
    settings = f"{{mission: {tmp_path / 'absent.yaml'}}}"
    profile.write_text("robot: mm1\nrouter: tcp/127.0.0.1:7447\ngroups: [[planner]]\n"
                       f"processes: {{planner: {{module: planner.node, settings: {settings}}}}}\n")
    assert main(["--profile", str(profile)]) == 2


def test_task_messages_carry_the_reference_on_the_stack_clock() -> None:
    """A base line the planner anchors at its t = 2 s is the same line on the controller's clock."""
    mission = parse_mission({"tasks": [
        {"kind": "base_line", "name": "b", "position": [1.0, 0.0], "speed": 0.5, "tolerance": 0.5},
        {"kind": "ee_target", "name": "e", "position": [1.5, 0.0, 0.8], "tolerance": 0.02, "hold": 0.5},
    ]})
    tracker = WindowTracker(mission, Measurement(2.0, np.zeros(3), np.zeros(3)))
    planner_epoch, controller_epoch = 1_700_000_000_000_000_000, 1_700_000_000_500_000_000
    tasks = tuple(task_message(active, planner_epoch) for active in tracker.active)
    assert [(t.id, t.kind, t.tolerance_m, t.hold_s) for t in tasks] == [("b", "base", 0.5, 0.0), ("e", "ee", 0.02, 0.5)]
    base, ee = tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=tasks), controller_epoch, RobotLimits())
    times = np.array([0.0, 2.0, 3.0, 4.0, 5.0])  # planner clock [s]
    np.testing.assert_allclose(base.reference.sample(times - 0.5), tracker.active[0].task.reference.sample(times))
    np.testing.assert_allclose(ee.reference.at(0.0), [1.5, 0.0, 0.8])


# --- the logic, deterministic ------------------------------------------------------------------------
HOLD_S = 0.4
TICK_S = 0.05
"""The planner's period at the default 20 Hz [s]."""


def three_task_mission(tmp_path: Path) -> Path:
    # The EE target is where the home arm puts the EE with the base at (1, 0).
    ee_target = ROBOT.ee_position(np.array([1.0, 0.0, 0.0, *ARM_HOME])).round(4).tolist()
    path = tmp_path / "mission.yaml"
    path.write_text(
        "name: test\ntasks:\n"
        "  - {kind: base_line, name: to_a, position: [1.0, 0.0], speed: 0.5, tolerance: 0.3}\n"
        f"  - {{kind: ee_target, name: serve_a, position: {ee_target}, tolerance: 0.02, hold: {HOLD_S}}}\n"
        "  - {kind: base_line, name: home, position: [0.0, 0.0], speed: 0.5, tolerance: 0.3}\n"
    )
    return path


class Planner:
    """The planner's logic on a fake clock, fed a scripted state at 20 Hz."""

    def __init__(self, path: Path) -> None:
        self.clock = FakeClock()
        self.logic = PlannerLogic(load_mission(path), ROBOT, epoch_ns=self.clock.wall_ns(), state_timeout_s=0.5)
        self.pose = (0.0, 0.0, 0.0)
        self.paused_at: float | None = None
        self.outputs: list[tuple[float, PlannerOutput]] = []  # (monotonic time [s], output)

    def inputs(self) -> PlannerInputs:
        stamp = self.clock.wall_ns()
        age = 0.0 if self.paused_at is None else self.clock.monotonic_s() - self.paused_at
        x, y, yaw = self.pose
        return PlannerInputs(
            Input(BasePose(stamp_ns=stamp, seq=0, x=x, y=y, yaw=yaw), age, 1),
            Input(ArmJointState(stamp_ns=stamp, seq=0, q=ARM_HOME, qd=(0.0,) * 6), age, 1),
            Input(BaseOdometry(stamp_ns=stamp, seq=0, vx=0.0, vy=0.0, wz=0.0, x=None, y=None, yaw=None), age, 1))

    def run(self, seconds: float) -> PlannerOutput:
        for _ in range(round(seconds / TICK_S)):
            self.outputs.append((self.clock.monotonic_s(), self.logic.tick(self.inputs(), Now.of(self.clock))))
            self.clock.advance(TICK_S)
        return self.outputs[-1][1]

    def ids(self) -> list[str]:
        window = self.outputs[-1][1].window
        return [task.id for task in window.tasks] if window is not None else []


def test_the_window_advances_on_completion_and_the_plan_finishes(tmp_path: Path) -> None:
    planner = Planner(three_task_mission(tmp_path))
    out = planner.run(TICK_S)
    assert planner.ids() == ["to_a", "serve_a"] and out.window is not None and out.window.l_o == 0
    assert out.progress.task_id == "to_a" and out.progress.l_o == 0
    line = out.window.tasks[0].reference  # anchored where the base is: from (0, 0) at 0.5 m/s
    assert line.points == ((0.0, 0.0), (1.0, 0.0)) and line.t_s == pytest.approx((0.0, 2.0))
    planner.pose = (0.8, 0.0, 0.0)  # base within 0.3 m; the EE 0.2 m short of its target
    out = planner.run(0.1)
    assert planner.ids() == ["serve_a", "home"] and out.window is not None and out.window.l_o == out.progress.l_o == 1
    planner.run(0.3)
    assert planner.ids() == ["serve_a", "home"]  # the EE task waits for its target
    planner.pose = (1.0, 0.0, 0.0)
    reached = planner.clock.monotonic_s()
    planner.run(1.0)
    completed = min(t for t, o in planner.outputs if o.progress.l_o == 2)
    assert completed - reached >= HOLD_S - 1e-9
    assert max(o.progress.held_s for t, o in planner.outputs if t >= reached and o.progress.l_o == 1) >= HOLD_S - TICK_S
    assert planner.ids() == ["home"] and planner.outputs[-1][1].window.l_o == 2  # type: ignore[union-attr]
    planner.pose = (0.1, 0.0, 0.0)
    done = planner.run(0.1).progress
    assert (done.l_o, done.n_tasks, done.task_id) == (3, 3, None) and done.elapsed_s > HOLD_S
    assert planner.run(0.2).progress.elapsed_s == done.elapsed_s  # the mission's duration, frozen
    assert planner.ids() == ["home"]  # the controller goes on holding the last task
    assert not planner.logic.degraded()
    planner.paused_at = planner.clock.monotonic_s()
    planner.run(0.6)
    assert planner.logic.degraded()  # state older than state_timeout_s


def test_without_state_the_mission_waits_and_progress_names_the_first_task(tmp_path: Path) -> None:
    planner = Planner(three_task_mission(tmp_path))
    out = planner.logic.tick(PlannerInputs(Input(), Input(), Input()), Now.of(planner.clock))
    assert out.window is None and (out.progress.l_o, out.progress.task_id) == (0, "to_a")
    assert planner.logic.degraded()


# --- the node over Zenoh: real time --------------------------------------------------------------------
@pytest.mark.realtime
def test_the_node_publishes_the_window_and_reports_stale_state(
    router: str, observer: zenoh.Session, tmp_path: Path
) -> None:
    windows = Inbox(observer, KEYS.plan_tasks, TaskWindow)
    progress = Inbox(observer, KEYS.plan_progress, PlanProgress)
    reports = Inbox(observer, KEYS.status("planner"), NodeStatus)
    path = three_task_mission(tmp_path)
    node = PlannerNode(PlannerNodeConfig(mission=str(path), session=fast_peer(router), status_period_s=0.2))
    with ScriptedState(observer) as state, running(node):
        wait_until(lambda: windows.last() is not None and progress.last() is not None, "the first window")
        assert [task.id for task in windows.last().tasks] == ["to_a", "serve_a"]
        state.pose = (0.8, 0.0, 0.0)
        wait_until(lambda: windows.last().l_o == 1, "the window to advance past the base task")
        state.paused.set()
        paused = time.monotonic()
        wait_until(lambda: any(r.state == "degraded" for r in reports.messages(paused + 0.5)), "a degraded status")
    for inbox in (windows, progress, reports):
        inbox.close()
