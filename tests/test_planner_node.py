"""Mission files, the planner's logic on a fake clock, and the planner node over Zenoh (``realtime``)."""

from __future__ import annotations

import logging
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
from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose, NodeStatus, PlanProgress, StateEpoch, TaskWindow
from htmpc_stack.runtime import FakeClock, Input, Now
from htmpc_stack.zconfig import peer_config
from planner.architectures import HierarchicalTaskArchitecture
from planner.logic import PlannerInputs, PlannerLogic, PlannerOutput, RestartPolicy, task_message
from planner.mission import HELD_LEX_SCALE, BaseLine, Completion, EETarget, Measurement, Mission
from planner.mission_file import MissionFileError, load_mission, parse_mission
from planner.node import MISSIONS_DIR, PlannerNode, PlannerNodeConfig, main
from planner.scenarios import DELIVERY_EE_TARGETS
from planner.window import WindowTracker
from stackbase.errors import ConfigError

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



def test_an_ee_task_held_until_an_event_gives_way_less_and_the_controller_is_told() -> None:
    held = EETarget("held", Completion(0.02, event="ball taken"), position=(1.5, 0.0, 0.8))
    plain = EETarget("plain", Completion(0.02, hold_time=0.5), position=(1.5, 0.0, 0.8))
    tracker = WindowTracker(Mission((held, plain), 2, "m"), Measurement(0.0, np.zeros(3), np.zeros(3)))
    tasks = tuple(task_message(active, 0) for active in tracker.active)
    assert [t.lex_scale for t in tasks] == [HELD_LEX_SCALE, 1.0]
    converted = tasks_from_window(TaskWindow(stamp_ns=0, seq=0, l_o=0, tasks=tasks), 0, RobotLimits())
    assert [t.lex_scale for t in converted] == [HELD_LEX_SCALE, 1.0]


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

    def __init__(self, path: Path, on_restart: RestartPolicy = "stop") -> None:
        self.clock = FakeClock()
        self.logic = PlannerLogic(load_mission(path), ROBOT, epoch_ns=self.clock.wall_ns(), state_timeout_s=0.5,
                                  on_restart=on_restart)
        self.pose = (0.0, 0.0, 0.0)
        self.paused_at: float | None = None
        self.epochs: tuple[StateEpoch, ...] = ()
        self.outputs: list[tuple[float, PlannerOutput]] = []  # (monotonic time [s], output)

    def inputs(self) -> PlannerInputs:
        stamp = self.clock.wall_ns()
        age = 0.0 if self.paused_at is None else self.clock.monotonic_s() - self.paused_at
        x, y, yaw = self.pose
        return PlannerInputs(
            Input(BasePose(stamp_ns=stamp, seq=0, x=x, y=y, yaw=yaw), age, 1),
            Input(ArmJointState(stamp_ns=stamp, seq=0, q=ARM_HOME, qd=(0.0,) * 6), age, 1),
            Input(BaseOdometry(stamp_ns=stamp, seq=0, vx=0.0, vy=0.0, wz=0.0, x=None, y=None, yaw=None), age, 1),
            self.epochs)

    def announce(self, epoch: str, since_ns: int | None = None) -> None:
        """The plant announces ``epoch``, begun at ``since_ns`` [ns] (default: now)."""
        since = self.clock.wall_ns() if since_ns is None else since_ns
        self.epochs = (StateEpoch(stamp_ns=self.clock.wall_ns(), seq=0, source="simplant", epoch=epoch,
                                  since_ns=since, reason="plant started: the simulated world is at its initial state"),)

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


def started_mid_line(tmp_path: Path, on_restart: RestartPolicy) -> Planner:
    """A planner whose plant announced epoch ``e1`` at the start, its base 0.4 m along the first line."""
    planner = Planner(three_task_mission(tmp_path), on_restart)
    planner.announce("e1", since_ns=planner.clock.wall_ns() - 10**9)
    planner.run(TICK_S)
    planner.pose = (0.4, 0.0, 0.0)
    out = planner.run(0.5)
    assert planner.ids() == ["to_a", "serve_a"] and out.progress.restarts == 0 and out.progress.stopped is None
    return planner


def test_a_plant_restart_stops_the_mission_with_an_empty_window_and_says_why(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    planner = started_mid_line(tmp_path, "stop")
    planner.announce("e1")  # the same epoch again (the plant repeats it): nothing happens
    assert planner.run(0.2).progress.stopped is None and planner.ids() == ["to_a", "serve_a"]
    caplog.set_level(logging.WARNING)
    planner.announce("e2")  # the plant restarted ...
    planner.pose = (0.0, 0.0, 0.0)  # ... and the world with it: the base is back at the origin
    out = planner.run(TICK_S)
    assert out.window is not None and out.window.tasks == () and out.window.l_o == 0  # the controller brakes
    p = out.progress
    assert p.restarts == 1 and (p.l_o, p.task_id) == (0, "to_a")
    assert p.stopped is not None and "simplant restarted (plant started" in p.stopped
    assert "mission stopped at task 'to_a' (1/3)" in p.stopped and "on_plant_restart: stop" in p.stopped
    assert p.stopped in caplog.text and "brakes" in caplog.text
    planner.pose = (1.0, 0.0, 0.0)  # even a state that would complete tasks advances nothing
    later = planner.run(2.0)
    assert planner.ids() == [] and later.progress.l_o == 0 and later.progress.stopped == p.stopped
    assert later.progress.elapsed_s == p.elapsed_s  # frozen at the stop
    PlanProgress(stamp_ns=0, seq=0, **vars(later.progress))  # a valid message


def test_a_plant_restart_with_resume_holds_still_then_reanchors_the_window_at_the_new_state(tmp_path: Path) -> None:
    planner = started_mid_line(tmp_path, "resume")
    first_line = planner.outputs[-1][1].window.tasks[0].reference  # type: ignore[union-attr]
    planner.announce("e2", since_ns=planner.clock.wall_ns() + 200_000_000)  # the new plant's state: 0.2 s away
    waiting = planner.run(0.15)
    assert waiting.window is not None and waiting.window.tasks == () and waiting.progress.restarts == 1
    assert waiting.progress.stopped is None and waiting.progress.task_id == "to_a"
    planner.pose = (0.0, 0.0, 0.0)  # the new plant's state: the base back at the origin
    resumed_at_ns = planner.clock.wall_ns() + 50_000_000  # the first tick at or after since_ns
    out = planner.run(0.15)
    assert planner.ids() == ["to_a", "serve_a"] and out.progress.restarts == 1 and out.progress.stopped is None
    line = out.window.tasks[0].reference  # type: ignore[union-attr]
    assert line.points == ((0.0, 0.0), (1.0, 0.0)) and line.t_s == pytest.approx((0.0, 2.0))
    assert line.start_ns > first_line.start_ns and abs(line.start_ns - resumed_at_ns) <= TICK_S * 1e9
    planner.pose = (0.8, 0.0, 0.0)  # and the mission carries on
    planner.run(0.1)
    assert planner.ids() == ["serve_a", "home"]


def test_an_epoch_first_seen_is_a_restart_only_if_it_began_after_the_mission_started(tmp_path: Path) -> None:
    late = Planner(three_task_mission(tmp_path))
    late.run(0.5)  # the mission runs before any announcement came in
    late.announce("e1", since_ns=late.clock.wall_ns() - 10**10)  # the plant's epoch, from before the start
    assert late.run(0.1).progress.stopped is None and late.ids() == ["to_a", "serve_a"]
    missed = Planner(three_task_mission(tmp_path))
    missed.run(0.5)
    missed.announce("e2")  # began after the start: the plant restarted before its first epoch was heard
    out = missed.run(TICK_S).progress
    assert out.restarts == 1 and out.stopped is not None
    before = Planner(three_task_mission(tmp_path))
    before.announce("e1")
    before.logic.tick(PlannerInputs(Input(), Input(), Input(), before.epochs), Now.of(before.clock))
    before.announce("e2")  # a restart before the mission started: it starts from the new state
    assert before.run(0.1).progress.restarts == 0 and before.ids() == ["to_a", "serve_a"]


@pytest.mark.parametrize("policy", ["stop", "resume"])
def test_a_plant_restart_after_the_mission_is_done_keeps_it_done(tmp_path: Path, policy: RestartPolicy) -> None:
    planner = Planner(three_task_mission(tmp_path), policy)
    planner.announce("e1", since_ns=planner.clock.wall_ns() - 10**9)
    for pose, seconds in (((0.0, 0.0, 0.0), TICK_S), ((1.0, 0.0, 0.0), 1.0), ((0.1, 0.0, 0.0), 0.1)):
        planner.pose = pose
        done = planner.run(seconds).progress
    assert (done.l_o, done.task_id) == (3, None)
    planner.announce("e2")
    planner.pose = (0.0, 0.0, 0.0)
    out = planner.run(0.2)
    assert (out.progress.l_o, out.progress.task_id, out.progress.restarts) == (3, None, 1)
    PlanProgress(stamp_ns=0, seq=0, **vars(out.progress))  # a valid message
    if policy == "stop":  # the controller stops holding the last task: it meant a world that is gone
        assert planner.ids() == [] and "mission stopped at task 'home' (done)" in str(out.progress.stopped)
    else:  # the last task is held again, anchored at the new state
        assert planner.ids() == ["home"] and out.progress.stopped is None


def test_the_restart_setting_is_a_choice_and_stop_is_the_default() -> None:
    assert PlannerNodeConfig(session=peer_config()).on_plant_restart == "stop"
    assert PlannerNodeConfig(session=peer_config(), on_plant_restart="resume").on_plant_restart == "resume"
    with pytest.raises(ConfigError, match="on_plant_restart 'pause': expected one of 'stop', 'resume'"):
        PlannerNodeConfig(session=peer_config(), on_plant_restart="pause")  # type: ignore[arg-type]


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
