"""The planner node's logic: state in, the controller's task window and the mission progress out.

No bus, no clock, no threads: :meth:`PlannerLogic.tick` gets the newest state (:class:`PlannerInputs`) and
the time (:class:`~htmpc_stack.runtime.Now`); the node's shell (:mod:`planner.node`) publishes what it returns.

The mission starts (its first L tasks are anchored, a base line starting where the base is) at the first
complete state; a task completes once its criterion has held for its hold time (:mod:`planner.window`).
While any state input is missing or older than ``state_timeout_s`` the window is not advanced and the
logic reports ``degraded``; the last window keeps being published. After the last task the window keeps it
(the controller goes on holding it) and the progress reports the plan done.

Restarts: each source of state announces its epoch (``StateEpoch``: the plant at each start; on hardware a
driver or the motion capture after a discontinuity). A new epoch of a known source, or a first one that began
after the mission started, is a restart: the world the window was anchored in is gone. It is announced in
the log and counted in the progress, and ``on_restart`` decides: ``stop`` ends the mission (an empty window,
so the controller brakes, and the reason in the progress' ``stopped``); ``resume`` publishes an empty window
until every state input is stamped in the new epoch (``since_ns``), then re-anchors the window's tasks at
that state (a base line restarts where the base now is) and carries on.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Literal, cast, get_args

from htmpc.errors import ConfigError
from htmpc.model import RobotModel
from htmpc.references import ConstantReference, PiecewiseLinearReference
from htmpc_stack.messages import (
    DURATION_BOUND_S,
    ArmJointState,
    BaseOdometry,
    BasePose,
    StateEpoch,
    Task,
    TaskKind,
    TaskReference,
)
from htmpc_stack.runtime import Input, Now
from htmpc_stack.state_estimate import state_vector
from planner import window as task_window
from planner.mission import ActiveTask, Measurement, Mission

NS_PER_S = 1_000_000_000
REASON_CHARS = 200
"""Longest text of a ``stopped`` reason on the bus."""

RestartPolicy = Literal["stop", "resume"]
"""What the planner does when a source of state restarts (see the module docstring)."""
RESTART_POLICIES: tuple[RestartPolicy, ...] = get_args(RestartPolicy)


def task_message(active: ActiveTask, epoch_ns: int) -> Task:
    """The bus form of an active task; its reference times [s] count from ``epoch_ns`` [ns]."""
    ref = active.task.reference
    if isinstance(ref, ConstantReference):
        reference = TaskReference.waypoint(ref.point)
    elif isinstance(ref, PiecewiseLinearReference):
        start_ns = epoch_ns + round(float(ref.times[0]) * NS_PER_S)
        t_s = tuple((ref.times - ref.times[0]).tolist())
        reference = TaskReference(start_ns=start_ns, t_s=t_s, points=tuple(map(tuple, ref.points.tolist())))
    else:
        raise ConfigError(f"task {active.spec.name!r}: a {type(ref).__name__} cannot be sent as a task reference")
    completion = active.spec.completion
    return Task(id=active.spec.name, kind=cast(TaskKind, active.task.kind), reference=reference,
                tolerance_m=completion.tolerance, hold_s=completion.hold_time)


@dataclass(frozen=True)
class PlannerInputs:
    """The newest state messages at one tick."""

    pose: Input[BasePose]
    arm: Input[ArmJointState]
    odom: Input[BaseOdometry]
    epochs: tuple[StateEpoch, ...] = ()
    """The newest epoch announced by each source of state."""


@dataclass(frozen=True)
class WindowFields:
    """The fields of a TaskWindow message: the head ``l_o`` and the window's tasks."""

    l_o: int
    tasks: tuple[Task, ...]


@dataclass(frozen=True)
class ProgressFields:
    """The fields of a PlanProgress message."""

    l_o: int
    n_tasks: int
    task_id: str | None
    held_s: float
    elapsed_s: float
    stopped: str | None = None
    restarts: int = 0


@dataclass(frozen=True)
class PlannerOutput:
    """What one tick publishes: the window (None before the mission starts) and the progress."""

    window: WindowFields | None
    progress: ProgressFields


class PlannerLogic:
    """Runs ``mission`` on the measured state (see the module docstring); ``epoch_ns`` [ns, stack clock] is
    mission time 0 (the start in real time, 0 in lockstep); ``on_restart`` says what a restart of a source of
    state does to the mission."""

    def __init__(self, mission: Mission, robot: RobotModel, *, epoch_ns: int, state_timeout_s: float,
                 on_restart: RestartPolicy = "stop", log: logging.Logger | None = None) -> None:
        if on_restart not in RESTART_POLICIES:
            raise ConfigError(f"on_restart {on_restart!r}: expected one of {', '.join(map(repr, RESTART_POLICIES))}")
        self.on_restart = on_restart
        self.mission = mission
        self.epoch_ns = epoch_ns
        self.state_timeout_s = state_timeout_s
        self._robot = robot
        self._log = log or logging.getLogger(__name__)
        self._window: task_window.WindowTracker | None = None
        self._held_s = 0.0
        self._started_at = 0.0
        self._finished_at: float | None = None
        self._last_t = 0.0
        self._stale: str | None = None
        self._started_ns = 0  # stack-clock time the mission started [ns]
        self._epochs: dict[str, StateEpoch] = {}  # the epoch of each source of state
        self._restarts = 0
        self._resume_after: StateEpoch | None = None  # resume: the restart whose state is awaited
        self._stopped: str | None = None
        self._stopped_at = 0.0

    def degraded(self) -> bool:
        """A state input is missing or stale."""
        return self._stale is not None

    def tick(self, inputs: PlannerInputs, now: Now) -> PlannerOutput:
        """Measure, advance the mission, and return the window and progress to publish (at ``now.stamp_ns``)."""
        self._last_t = t = max(self._last_t, (now.stamp_ns - self.epoch_ns) / NS_PER_S)
        for announced in inputs.epochs:
            self._watch_epoch(announced)
        m = self._measure(inputs, t)
        if m is not None and self._stopped is None:
            if self._resume_after is not None:
                self._resume(inputs, m)
            else:
                self._advance(m, now.stamp_ns)
        window = None
        if self._window is not None:
            holding = self._stopped is not None or self._resume_after is not None
            window = WindowFields(self._window.head, () if holding else
                                  tuple(task_message(a, self.epoch_ns) for a in self._window.active))
        return PlannerOutput(window, self._progress(t))

    def notify_event(self, name: str) -> bool:
        """The named event arrived (a task held until it can complete): True if an active task awaits it."""
        return self._window is not None and self._window.notify_event(name)

    @property
    def stopped(self) -> str | None:
        """Why the mission was stopped, or None while it runs."""
        return self._stopped

    # ----------------------------------------------------------------------------------------------
    def _measure(self, inputs: PlannerInputs, t: float) -> Measurement | None:
        """The measurement at ``t`` [s] from the newest state, or None if an input is missing or stale."""
        limit = self.state_timeout_s
        named: dict[str, Input[Any]] = {"base pose": inputs.pose, "arm joints": inputs.arm,
                                        "base odometry": inputs.odom}
        stale = [name for name, given in named.items() if not given.fresh(limit)]
        pose, arm, odom = inputs.pose.message, inputs.arm.message, inputs.odom.message
        if stale or pose is None or arm is None or odom is None:
            starting = all(named[name].received == 0 for name in stale)
            names = ", ".join(stale)
            reason = f"waiting for the first {names}" if starting else f"no {names} within {limit} s"
            if reason != self._stale:
                self._log.log(logging.INFO if starting else logging.WARNING, "%s: mission paused", reason)
            self._stale = reason
            return None
        if self._stale is not None:
            self._log.info("state is fresh: mission running")
            self._stale = None
        return Measurement.from_state(t, state_vector(pose, arm, odom), self._robot)

    def _advance(self, m: Measurement, stamp_ns: int) -> None:
        """Start the mission at the first measurement (at ``stamp_ns`` [ns]), then check and advance its window."""
        if self._window is None:
            self._window, self._started_at = task_window.WindowTracker(self.mission, m), m.t
            self._started_ns = stamp_ns
            return
        if self._window.finished:
            return
        status = self._window.update(m)
        self._held_s = status.hold_elapsed
        if status.finished:
            self._finished_at = m.t
            self._log.info("mission %r done in %.2f s", self.mission.name, m.t - self._started_at)

    def _watch_epoch(self, announced: StateEpoch) -> None:
        """Take note of a source's epoch; a restart during the mission stops it or prepares its resumption."""
        known = self._epochs.get(announced.source)
        if known is not None and known.epoch == announced.epoch:
            return
        self._epochs[announced.source] = announced
        started = self._window is not None
        if known is None and not (started and announced.since_ns > self._started_ns):
            self._log.info("%s: epoch %s (%s)", announced.source, announced.epoch, announced.reason)
            return
        what = f"{announced.source} restarted ({announced.reason})"
        if not started:
            self._log.warning("%s before the mission started: it starts from the new state", what)
            return
        self._restarts += 1
        if self._stopped is not None:
            self._log.warning("%s; the mission was already stopped", what)
            return
        task = self._current_task()
        if self.on_restart == "stop":
            self._stopped = f"{what}: mission stopped at {task} (on_plant_restart: stop)"[:REASON_CHARS]
            self._stopped_at = self._last_t
            self._resume_after = None
            self._log.warning("%s; the controller gets an empty window and brakes", self._stopped)
        else:
            self._resume_after = announced
            self._log.warning("%s: holding still at %s until its new state arrives, then resuming from it "
                              "(on_plant_restart: resume)", what, task)

    def _resume(self, inputs: PlannerInputs, m: Measurement) -> None:
        """Resume: once every state input is stamped in the new epoch, re-anchor the window at ``m``."""
        restart, window = self._resume_after, self._window
        if restart is None or window is None:
            return
        stamps = [given.message.stamp_ns for given in (inputs.pose, inputs.arm, inputs.odom)
                  if given.message is not None]
        if len(stamps) < 3 or min(stamps) < restart.since_ns:
            return  # a reading from before the restart: not the new state yet
        window.reanchor(m)
        self._resume_after = None
        self._held_s = 0.0
        base = m.base_pose
        self._log.warning("mission resumed at %s after the restart of %s: window re-anchored at the new state "
                          "(base at x=%.3f m, y=%.3f m)", self._current_task(), restart.source, base[0], base[1])

    def _current_task(self) -> str:
        """The current task for people: "task 'to_a' (1/3)", "(done)" once the mission is."""
        window = self._window
        if window is None:
            return "the start"
        where = "done" if self._finished_at is not None else f"{window.head + 1}/{len(self.mission)}"
        return f"task {window.active[0].spec.name!r} ({where})"

    def _progress(self, t: float) -> ProgressFields:
        window, n = self._window, len(self.mission)
        end = self._stopped_at if self._stopped is not None else t
        if window is None:
            l_o, task_id, elapsed = 0, self.mission.tasks[0].name, 0.0
        elif self._finished_at is not None:
            l_o, task_id, elapsed = n, None, self._finished_at - self._started_at
        else:
            l_o, task_id, elapsed = window.head, window.active[0].spec.name, end - self._started_at
        return ProgressFields(l_o=l_o, n_tasks=n, task_id=task_id, held_s=min(self._held_s, DURATION_BOUND_S),
                              elapsed_s=min(elapsed, DURATION_BOUND_S), stopped=self._stopped,
                              restarts=self._restarts)
