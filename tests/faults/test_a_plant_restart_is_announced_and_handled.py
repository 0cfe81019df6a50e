"""Item 9: a plant restart reset the world (the base jumped back to the origin) and the mission carried on
mid-way without a word.

Now the restarted plant announces a new epoch (``StateEpoch`` on ``state/epoch/simplant``), the demo prints
the restart and the planner's decision, and the planner either stops the mission (``on_plant_restart:
stop``, the default: an empty window, so a controller brakes, and the reason in its log and in
``plan/progress``) or holds still until the new plant's state arrives and re-anchors its window there
(``resume``: the base line starts again where the base now is).

The stack runs without the controller (no build, a faster start): the test itself drives the base off the
origin through the Ridgeback driver, SIGKILLs the plant, and the supervisor restarts it (``max_restarts: 2``
in the sim profile). The planner's decision logic on given times is tested in ``tests/test_planner_node.py``.
"""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest
from helpers import Inbox, fast_peer, free_port, wait_until

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    BasePose,
    BaseTwistCommand,
    PlanProgress,
    StateEpoch,
    Task,
    TaskReference,
    TaskWindow,
)
from htmpc_stack.profile import derive_profile
from htmpc_stack.zconfig import open_session
from stack_cli.monitor import MissionMonitor
from stack_cli.report import format_summary

from .stack import SIM_PROFILE, Cli, assert_none_left, run_pids
from .test_the_output_says_what_happens import _Supervisor

NAMES = ("router", "simplant", "ur10", "ridgeback", "mocap", "planner")
FIRST_TASK = "base_to_person_1"
"""The delivery mission's first task: a base line from where the base is."""


class Joystick:
    """Publishes ``twist`` (base frame [m/s, m/s, rad/s]) on ``cmd/base/twist`` at 50 Hz, as the controller
    would: the Ridgeback driver limits and forwards it."""

    def __init__(self, session, keys: Keys) -> None:
        self.twist = (0.0, 0.0, 0.0)
        self._session, self._key = session, keys.cmd_base_twist
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="joystick")

    def __enter__(self) -> Joystick:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        seq = 0
        while not self._stop.wait(0.02):
            vx, vy, wz = self.twist
            self._session.put(self._key, BaseTwistCommand(stamp_ns=time.time_ns(), seq=seq, vx=vx, vy=vy,
                                                          wz=wz).encode())
            seq += 1


def _x(poses: Inbox) -> float:
    """The newest base pose's x [m] (nan before the first)."""
    pose = poses.last()
    return float("nan") if pose is None else pose.x


def _line_start(window: TaskWindow) -> tuple[int, tuple[float, ...]]:
    """The first task's reference: its start [ns] and first point [m]."""
    task = window.tasks[0]
    assert task.id == FIRST_TASK and task.kind == "base", window
    return task.reference.start_ns, task.reference.points[0]


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["stop", "resume"])
def test_a_plant_restart_is_announced_and_the_planner_stops_or_resumes(tmp_path, policy):
    profile = derive_profile(SIM_PROFILE, tmp_path / "sim-no-controller.yaml", router=f"tcp/127.0.0.1:{free_port()}",
                             drop=("htmpc",), settings={"planner": {"on_plant_restart": policy}})
    keys = Keys(profile.robot)
    logs = tmp_path / "logs"
    demo = Cli(tmp_path, "demo", "demo", "--profile", str(profile.path), "--log-dir", str(logs), "--timeout", "120")
    pids: dict[str, int] = {}
    session = open_session(fast_peer(profile.router))
    inboxes = [Inbox(session, keys.state_base_pose, BasePose), Inbox(session, keys.plan_tasks, TaskWindow),
               Inbox(session, keys.plan_progress, PlanProgress), Inbox(session, keys.all_state_epochs, StateEpoch)]
    poses, windows, progress, epochs = inboxes
    try:
        demo.wait_output("running the delivery mission", timeout_s=180)
        pids = run_pids(logs, NAMES)
        wait_until(lambda: windows.last() is not None and epochs.last() is not None, "the first window", 30)
        first_start_ns, first_point = _line_start(windows.last())
        assert first_point == pytest.approx((0.0, 0.0), abs=0.01)  # anchored where the base started
        with Joystick(session, keys) as joystick:  # off the origin, away from the first line's target
            joystick.twist = (0.4, 0.0, 0.0)
            wait_until(lambda: _x(poses) > 0.4, "the base to move 0.4 m", 30)
            joystick.twist = (0.0, 0.0, 0.0)
        old_epoch = epochs.last().epoch
        assert _x(poses) > 0.3 and progress.last().restarts == 0

        killed_ns = time.time_ns()
        os.kill(pids["simplant"], signal.SIGKILL)
        demo.wait_output("simplant restarted: plant started", timeout_s=60)  # the demo prints the restart
        new_pid = run_pids(logs, NAMES)["simplant"]
        assert new_pid != pids["simplant"]
        pids["simplant (restarted)"] = new_pid
        wait_until(lambda: epochs.last().epoch != old_epoch, "the new epoch", 10)
        new_epoch = epochs.last()
        assert new_epoch.since_ns > killed_ns and new_epoch.source == "simplant"
        wait_until(lambda: abs(_x(poses)) < 0.01 and poses.last().stamp_ns >= new_epoch.since_ns,
                   "the new plant's base at the origin", 30)

        if policy == "stop":
            demo.wait_output("planner: simplant restarted (plant started", timeout_s=30)
            assert demo.wait(60) == 1, demo.err()  # the demo ends: the mission did not complete
            out = demo.out()
            assert f"mission stopped at task '{FIRST_TASK}' (1/6) (on_plant_restart: stop)" in out, out
            assert "stopped by the planner: simplant restarted" in out and "mission NOT completed" in out, out
            stopped = progress.last()
            assert stopped.restarts == 1 and stopped.stopped is not None and stopped.task_id == FIRST_TASK
            assert windows.last().tasks == ()  # the controller would brake
        else:
            demo.wait_output(f"planner: mission resumed at {FIRST_TASK}, window re-anchored", timeout_s=30)
            assert "planner: holding still until the new state arrives" in demo.out()
            wait_until(lambda: windows.last().tasks, "a re-anchored window", 10)
            start_ns, point = _line_start(windows.last())
            assert start_ns > max(first_start_ns, new_epoch.since_ns)  # re-anchored after the restart ...
            assert point == pytest.approx((0.0, 0.0), abs=0.01)  # ... where the base now is: the origin
            resumed = progress.last()
            assert (resumed.restarts, resumed.stopped, resumed.task_id) == (1, None, FIRST_TASK)
            os.kill(demo.pid, signal.SIGINT)
            assert demo.wait(60) == 1, demo.err()  # interrupted before the mission completed
        planner_log = (logs / "planner.log").read_text()
        assert "simplant restarted (plant started" in planner_log, planner_log
        assert ("mission stopped at task" if policy == "stop" else "window re-anchored") in planner_log, planner_log
        assert_none_left(pids.values())
    finally:
        for inbox in inboxes:
            inbox.close()
        session.close()
        demo.close()
        assert_none_left(pids.values())


def test_the_demo_monitor_reports_the_restart_and_the_decision():
    stamp = {"stamp_ns": time.time_ns(), "seq": 0}
    reason = "plant started: the simulated world is at its initial state"

    def epoch(name: str) -> StateEpoch:
        return StateEpoch(**stamp, source="simplant", epoch=name, since_ns=stamp["stamp_ns"], reason=reason)

    def progress(restarts: int, stopped: str | None = None) -> PlanProgress:
        return PlanProgress(**stamp, l_o=0, n_tasks=6, task_id=FIRST_TASK, held_s=0.0, stopped=stopped,
                            restarts=restarts)

    base = TaskWindow(**stamp, l_o=0, tasks=(Task(id=FIRST_TASK, kind="base", reference=TaskReference.waypoint(
        (0.0, 1.2)), tolerance_m=0.8, hold_s=0.0),))
    resuming = MissionMonitor(_Supervisor())  # type: ignore[arg-type]
    resuming._epoch(epoch("e1"))
    resuming._progress(progress(0))
    resuming._epoch(epoch("e1"))
    assert resuming.events == []  # the same epoch, repeated
    resuming._epoch(epoch("e2"))
    resuming._window(TaskWindow(**stamp, l_o=0, tasks=()))
    resuming._progress(progress(1))
    resuming._window(base)
    assert resuming.events == [f"simplant restarted: {reason} (epoch e2)",
                               "planner: holding still until the new state arrives, then resuming from it",
                               f"planner: mission resumed at {FIRST_TASK}, window re-anchored at the new state"]
    assert resuming.stopped is None and resuming.new_events(2) == resuming.events[2:]

    stopping = MissionMonitor(_Supervisor())  # type: ignore[arg-type]
    stopping._epoch(epoch("e1"))
    stopping._progress(progress(0))
    stopping._epoch(epoch("e2"))
    why = f"simplant restarted ({reason}): mission stopped at task '{FIRST_TASK}' (1/6) (on_plant_restart: stop)"
    stopping._progress(progress(1, why))
    stopping._progress(progress(1, why))
    assert stopping.stopped == why and stopping.events[1:] == [f"planner: {why}"]
    text = format_summary(stopping.summary())
    assert text[0].startswith("mission NOT completed") and text[1] == f"  stopped by the planner: {why}"
    assert text[2] == f"  event: simplant restarted: {reason} (epoch e2)" and why not in "".join(text[2:])
