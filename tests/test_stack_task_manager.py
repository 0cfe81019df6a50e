"""The planner as a task manager in the whole lockstep stack (profiles/lockstep.yaml, real processes): an
instruction sent live (``htmpc-stack say``) runs in the order it names and serves a person who moved
mid-mission where they now are; a task held until an event stays in the window with the base task after it,
which moves the base on, and the event (``htmpc-stack event``) lets the mission go on.

The moved person: the sim's motion capture publishes ``mocap/bodies/person_1..3`` from the plant, so a
TrackedBody published beside it would alternate with the plant's. The scene of the first test binds Red to a
body the plant does not have (``red_tag``), and the test plays the motion capture of that body.
"""

from __future__ import annotations

import argparse
import io
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from helpers import free_port

from htmpc_stack.keys import Keys
from htmpc_stack.messages import BasePose, ControllerStatus, MessageError, PlanProgress, TaskWindow, TrackedBody, decode
from htmpc_stack.profile import Profile, derive_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from planner.architectures import HierarchicalTaskArchitecture
from planner.mission import HELD_LEX_SCALE
from stack_cli.operator import cmd_event
from stack_cli.say import say_live

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parent.parent
SCENE = REPO / "planner" / "scenes" / "delivery.yaml"


class Bus:
    """The test's view of the stack: progress, windows, controller status and base pose, as they arrive."""

    def __init__(self, supervisor: Supervisor) -> None:
        self.keys = Keys(supervisor.profile.robot)
        self.session = supervisor.session
        self.lock = threading.Lock()
        self.progress: list[PlanProgress] = []
        self.windows: list[TaskWindow] = []
        self.status: list[ControllerStatus] = []
        self.poses: list[BasePose] = []
        self._subs = [self._follow(self.keys.plan_progress, PlanProgress, self.progress),
                      self._follow(self.keys.plan_tasks, TaskWindow, self.windows),
                      self._follow(self.keys.ctrl_status, ControllerStatus, self.status),
                      self._follow(self.keys.state_base_pose, BasePose, self.poses)]

    def _follow(self, key: str, cls: type, into: list) -> object:
        def on(sample: object) -> None:
            try:
                msg = decode(bytes(sample.payload), cls)  # type: ignore[attr-defined]
            except MessageError:
                return
            with self.lock:
                into.append(msg)
        return self.session.declare_subscriber(key, on)

    def last(self, items: list) -> object | None:
        with self.lock:
            return items[-1] if items else None

    def wait(self, condition, what: str, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out waiting for {what}; last progress {self.last(self.progress)}")
            time.sleep(0.02)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()  # type: ignore[attr-defined]


def start_stack(tmp_path: Path, planner_settings: dict) -> tuple[Profile, Supervisor]:
    profile = derive_profile(packaged_profile("lockstep"), tmp_path / "profile.yaml",
                             router=f"tcp/127.0.0.1:{free_port()}", settings={"planner": planner_settings})
    supervisor = Supervisor(profile, tmp_path / "logs", startup_timeout_s=240)
    supervisor.start()
    return profile, supervisor


def say(profile: Profile, text: str, out: io.StringIO) -> int:
    args = argparse.Namespace(instruction=text, profile=str(profile.path), backend="grammar", arch="ht",
                              timeout=240.0)
    return say_live(args, out)


def test_an_instruction_runs_in_its_order_and_serves_a_moved_person_where_they_are(tmp_path: Path) -> None:
    scene = yaml.safe_load(SCENE.read_text())
    for entity in scene["entities"]:
        if entity["name"] == "Red":
            entity["body"] = "red_tag"  # a body the sim does not track: the test moves it
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene, sort_keys=False))
    profile, supervisor = start_stack(tmp_path, {"mission": "none", "scene": str(tmp_path / "scene.yaml")})
    bus = Bus(supervisor)
    moved_body = (0.6, 2.2)
    scale = 1.0 - 0.35 / float(np.hypot(*moved_body))
    moved_target = (moved_body[0] * scale, moved_body[1] * scale, 0.8)  # the scene's rule: 0.35 m toward the origin
    stop = threading.Event()

    def mocap() -> None:
        """Red's tag where the scene has Red, until the robot serves Yellow; then 0.6 m to the side."""
        publisher = bus.session.declare_publisher(bus.keys.mocap_body("red_tag"))
        seq, moved = 0, False
        try:
            while not stop.is_set():
                p = bus.last(bus.progress)
                serving_yellow = p is not None and p.plan_id is not None and p.task_id == "deliver_yellow"
                moved = moved or serving_yellow
                x, y = moved_body if moved else (0.0, 2.35)
                publisher.put(TrackedBody(stamp_ns=time.time_ns(), seq=seq, name="red_tag", position=(x, y, 1.0),
                                          quaternion=(0.0, 0.0, 0.0, 1.0)).encode())
                seq += 1
                time.sleep(0.05)
        finally:
            publisher.undeclare()

    thread = threading.Thread(target=mocap, daemon=True)
    out = io.StringIO()
    try:
        bus.wait(lambda: bus.last(bus.progress) is not None, "the planner's first progress")
        idle = bus.last(bus.progress)
        assert isinstance(idle, PlanProgress) and idle.phase == "idle" and idle.n_tasks == 0
        thread.start()
        rc = say(profile, "deliver to Yellow, Red, then Blue", out)
    finally:
        stop.set()
        thread.join(timeout=5)
        bus.close()
        supervisor.stop()
    text = out.getvalue()
    assert rc == 0, (text, supervisor.reports)
    assert "1. deliver to Yellow" in text and "2. deliver to Red" in text and "done: 6 tasks" in text
    with bus.lock:
        heads = [p.task_id for p in bus.progress if p.plan_id is not None and p.phase == "running"]
        windows = list(bus.windows)
    order = [t for i, t in enumerate(heads) if t is not None and (i == 0 or heads[i - 1] != t)]
    assert [t for t in order if not t.startswith("base_")] == ["deliver_yellow", "deliver_red", "deliver_blue"]
    assert "deliver_red             EE at (0.000, 2.000, 0.800) m" in text  # planned where the scene had Red
    red_targets = [task.reference.points[-1] for w in windows for task in w.tasks if task.id == "deliver_red"]
    assert red_targets and all(t == pytest.approx(moved_target, abs=1e-6) for t in red_targets)  # served there
    # The base task to Red was in the window (behind Yellow's EE task) when Red moved: replanned live.
    base_targets = [task.reference.points[-1] for w in windows for task in w.tasks if task.id == "base_to_deliver_red"]
    expected_base = HierarchicalTaskArchitecture().base_target(moved_target)
    assert base_targets[0] == pytest.approx((0.0, 1.2), abs=1e-6)
    assert base_targets[-1] == pytest.approx(tuple(expected_base), abs=1e-6)
    assert supervisor.failure is None, supervisor.reports


def test_a_task_held_until_an_event_holds_the_ee_while_the_base_moves_on_then_the_event_continues(
    tmp_path: Path,
) -> None:
    profile, supervisor = start_stack(tmp_path, {"mission": "none"})
    bus = Bus(supervisor)
    out = io.StringIO()
    result: dict[str, int] = {}

    def run_say() -> None:
        result["rc"] = say(profile, "deliver to Red, wait until the ball is taken, then deliver to Blue", out)

    thread = threading.Thread(target=run_say, daemon=True)
    try:
        bus.wait(lambda: bus.last(bus.progress) is not None, "the planner's first progress")
        thread.start()

        def waiting() -> bool:
            p = bus.last(bus.progress)
            return isinstance(p, PlanProgress) and p.waiting_for == "ball taken"

        bus.wait(waiting, "the task held until 'ball taken'", timeout_s=180)
        with bus.lock:
            since = len(bus.status), len(bus.poses), len(bus.windows)
        first = bus.last(bus.progress)
        assert isinstance(first, PlanProgress)
        # Three seconds of stack time held: far beyond any hold time, and the task is still there.
        bus.wait(lambda: bus.last(bus.progress).elapsed_s > first.elapsed_s + 3.0, "3 s of held time")  # type: ignore[union-attr]
        held = bus.last(bus.progress)
        assert isinstance(held, PlanProgress) and held.task_id == "wait_ball_taken" and held.waiting_for == "ball taken"
        with bus.lock:
            status, poses, windows = bus.status[since[0]:], bus.poses[since[1]:], bus.windows[since[2]:]
        assert cmd_event(argparse.Namespace(name=["ball", "taken"], profile=str(profile.path), timeout=10.0)) == 0
        thread.join(timeout=180)
    finally:
        bus.close()
        supervisor.stop()
    assert result.get("rc") == 0, (out.getvalue(), supervisor.reports)
    assert windows and all([t.id for t in w.tasks] == ["wait_ball_taken", "base_to_deliver_blue"] for w in windows)
    assert all([t.lex_scale for t in w.tasks] == [HELD_LEX_SCALE, 1.0] for w in windows)
    errors = [s.task_errors_m[s.window_ids.index("wait_ball_taken")] for s in status
              if "wait_ball_taken" in s.window_ids]
    # The EE stays within the task's 0.02 m tolerance the whole time it is held, while the base task below it
    # pulls (the held task gives way at a tenth of the controller's lexicographic tolerance, HELD_LEX_SCALE).
    assert len(errors) > 10 and max(errors) < 0.02, errors
    goal = np.array(HierarchicalTaskArchitecture().base_target((2.5, -1.0, 0.8)))
    start, end = (np.array([p.x, p.y]) for p in (poses[0], poses[-1]))
    assert np.linalg.norm(end - goal) < np.linalg.norm(start - goal) - 0.01, (start, end)  # the base moved on
    assert "done: 5 tasks" in out.getvalue()
    assert supervisor.failure is None, supervisor.reports
