"""The planner node's logic: state in, the controller's task window and the mission progress out.

No bus, no clock, no threads: :meth:`PlannerLogic.tick` gets the newest state (:class:`PlannerInputs`) and
the time (:class:`~htmpc_stack.runtime.Now`); the node's shell (:mod:`planner.node`) publishes what it returns.

The mission starts (its first L tasks are anchored, a base line starting where the base is) at the first
complete state; a task completes once its criterion has held for its hold time (:mod:`planner.window`).
While any state input is missing or older than ``state_timeout_s`` the window is not advanced and the
logic reports ``degraded``; the last window keeps being published. After the last task the window keeps it
(the controller goes on holding it) and the progress reports the plan done. The window carries, per active
task, what the controller tracks (:func:`window_tasks`): a base pose as one ``base_pose`` task (line and heading),
a single-task architecture's EE task below a hold of the base; the progress names what keeps the current task
from completing (``blocked_by``: each failing check with its value and bound) and its position error.

Restarts: each source of state announces its epoch (``StateEpoch``: the plant at each start; on hardware a
driver or the motion capture after a discontinuity). A new epoch of a known source, or a first one that began
after the mission started, is a restart: the world the window was anchored in is gone. It is announced in
the log and counted in the progress, and ``on_restart`` decides: ``stop`` ends the mission (an empty window,
so the controller brakes, and the reason in the progress' ``stopped``); ``resume`` publishes an empty window
until every state input is stamped in the new epoch (``since_ns``), then re-anchors the window's tasks at
that state (a base line restarts where the base now is) and carries on.

Task manager (``docs/PLANNER.md``, "The planner as a task manager"): the logic may start with no mission
(``mission=None``: idle, an empty window) and takes a new one with :meth:`PlannerLogic.start` whenever it is
idle (no mission, the last one done, or stopped); planning an instruction happens outside (the node's worker),
so a :class:`MissionOrder` arrives ready. :meth:`PlannerLogic.command`: ``pause`` publishes an empty window
(the controller brakes; the hold timer restarts) until ``resume``, which re-anchors the window's tasks at the
state then (a base line restarts where the base stands); ``abort`` stops the mission (an empty window, the
reason in the progress). :meth:`PlannerLogic.notify_event` ends the wait of an active task held until an event.
Moved bodies: ``PlannerInputs.bodies`` carries the tracked bodies; when a body bound to tasks that are pending
or active (:class:`Binding`) has moved more than ``body_threshold_m`` from where those tasks were last planned,
their EE targets move by the same horizontal offset and the architecture's rule replans them and their base
tasks (:meth:`planner.window.WindowTracker.retarget`) without stopping.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, get_args

import numpy as np

from htmpc.errors import ConfigError
from htmpc.model import RobotModel
from htmpc_stack.messages import (
    DURATION_BOUND_S,
    ArmJointState,
    BaseOdometry,
    BasePose,
    PlanPhase,
    StateEpoch,
    Task,
    TrackedBody,
)
from htmpc_stack.runtime import Input, Now
from htmpc_stack.state_estimate import state_vector
from planner import window as task_window
from planner.architectures import Architecture
from planner.mission import Measurement, Mission
from planner.task_messages import task_message as task_message  # re-exported: planner.node, the tests
from planner.task_messages import window_tasks
from stackbase.errors import InputError
from stackbase.units import NS_PER_S

REASON_CHARS = 200
"""Longest text of a ``stopped`` or ``blocked_by`` reason on the bus."""
ERROR_BOUND_M = 1000.0
"""Largest position error a PlanProgress carries [m]; a larger one is reported as this."""

RestartPolicy = Literal["stop", "resume"]
"""What the planner does when a source of state restarts (see the module docstring)."""
RESTART_POLICIES: tuple[RestartPolicy, ...] = get_args(RestartPolicy)
BODY_THRESHOLD_M = 0.05
"""A bound body that moves farther than this (horizontally) from where its tasks were planned replans them [m]."""


@dataclass(frozen=True)
class Binding:
    """An EE task that serves a tracked body (a person): it moves with the body.

    Attributes:
        task: the EE task's name.
        body: the body's motion-capture name.
        ee_world: the EE target in the world when the body was at ``body_xy`` [m].
        body_xy: the body's (x, y) the target was planned for [m].
    """

    task: str
    body: str
    ee_world: tuple[float, float, float]
    body_xy: tuple[float, float]


@dataclass(frozen=True)
class MissionOrder:
    """A mission to run, ready: from a mission file (no ``plan_id``) or planned from an instruction.

    Attributes:
        mission: the tasks and the window size L.
        plan_id: the instruction's id (in the progress), or None for a mission file.
        architecture: the replanning rule of moved targets; None: targets never move.
        bindings: the EE tasks that move with a tracked body.
        locate: the hand-over point (x, y) [m] of a body at (x, y) [m] (the scene's rule), or None if the body
            carries no entity; without it a bound target moves by the body's horizontal offset.
    """

    mission: Mission
    plan_id: str | None = None
    architecture: Architecture | None = None
    bindings: tuple[Binding, ...] = field(default_factory=tuple)
    locate: Callable[[str, tuple[float, float]], tuple[float, float] | None] | None = field(default=None,
                                                                                        compare=False)


@dataclass(frozen=True)
class PlannerInputs:
    """The newest state messages at one tick."""

    pose: Input[BasePose]
    arm: Input[ArmJointState]
    odom: Input[BaseOdometry]
    epochs: tuple[StateEpoch, ...] = ()
    """The newest epoch announced by each source of state."""
    bodies: tuple[TrackedBody, ...] = ()
    """The newest pose of each tracked body (people, objects), if the node follows them."""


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
    phase: PlanPhase = "running"
    plan_id: str | None = None
    waiting_for: str | None = None
    error_m: float | None = None
    blocked_by: str | None = None


@dataclass(frozen=True)
class PlannerOutput:
    """What one tick publishes: the window (None before the mission starts) and the progress."""

    window: WindowFields | None
    progress: ProgressFields


class PlannerLogic:
    """Runs ``mission`` on the measured state (see the module docstring); ``epoch_ns`` [ns, stack clock] is
    mission time 0 (the start in real time, 0 in lockstep); ``on_restart`` says what a restart of a source of
    state does to the mission. ``mission`` None (or a :class:`MissionOrder` with no mission) starts idle."""

    def __init__(self, mission: Mission | MissionOrder | None, robot: RobotModel, *, epoch_ns: int,
                 state_timeout_s: float, on_restart: RestartPolicy = "stop", log: logging.Logger | None = None,
                 body_threshold_m: float = BODY_THRESHOLD_M) -> None:
        if on_restart not in RESTART_POLICIES:
            raise ConfigError(f"on_restart {on_restart!r}: expected one of {', '.join(map(repr, RESTART_POLICIES))}")
        self.on_restart = on_restart
        order = MissionOrder(mission) if isinstance(mission, Mission) else mission
        self.order: MissionOrder | None = order
        self.mission: Mission | None = None if order is None else order.mission
        self.body_threshold_m = body_threshold_m
        self._paused = False
        self._resume_pending = False  # resume: re-anchor at the next measurement
        self._bodies_xy: dict[str, tuple[float, float]] = {}  # each bound body where its tasks were planned
        self._retargets = 0
        if order is not None:
            self._bind(order)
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
        self._head_error: float | None = None  # the current task's position error at the last update [m]
        self._blocked_by: str | None = None  # what kept the current task from completing then

    def degraded(self) -> bool:
        """A state input is missing or stale."""
        return self._stale is not None

    def tick(self, inputs: PlannerInputs, now: Now) -> PlannerOutput:
        """Measure, advance the mission, and return the window and progress to publish (at ``now.stamp_ns``)."""
        self._last_t = t = max(self._last_t, (now.stamp_ns - self.epoch_ns) / NS_PER_S)
        for announced in inputs.epochs:
            self._watch_epoch(announced)
        m = self._measure(inputs, t)
        if m is not None and self._stopped is None and self.mission is not None:
            if self._resume_after is not None:
                self._resume(inputs, m)
            elif self._paused:
                pass  # the controller brakes on the empty window; nothing advances
            else:
                if self._resume_pending and self._window is not None:
                    self._window.reanchor(m)
                    self._held_s = 0.0
                    self._log.info("plan resumed at %s: window re-anchored at the state now", self._current_task())
                self._resume_pending = False
                self._watch_bodies(inputs.bodies, m)
                self._advance(m, now.stamp_ns)
        window = None
        if self.mission is None:
            window = WindowFields(0, ())  # idle: hold still (published, so a lockstep controller can step)
        elif self._window is not None:
            holding = self._stopped is not None or self._resume_after is not None or self._paused
            window = WindowFields(self._window.head, () if holding else
                                  tuple(t for a in self._window.active for t in window_tasks(a, self.epoch_ns)))
        return PlannerOutput(window, self._progress(t))

    # --- the task manager's inputs (called between ticks, by the node's loop) ------------------------
    @property
    def idle(self) -> bool:
        """No mission, or the last one is done or stopped: a new one may start."""
        return self.mission is None or self._stopped is not None or self._finished_at is not None

    @property
    def phase(self) -> PlanPhase:
        if self.mission is None:
            return "idle"
        if self._stopped is not None:
            return "stopped"
        if self._finished_at is not None:
            return "done"
        return "paused" if self._paused else "running"

    def start(self, order: MissionOrder) -> str | None:
        """Run ``order`` from the next complete state if idle; else return why not (it is refused)."""
        if not self.idle:
            running = self.order.plan_id if self.order is not None and self.order.plan_id else "from its file"
            return (f"busy: mission {running} is {self.phase} at {self._current_task()}; abort it first "
                    f"(htmpc-stack plan abort)")
        self.order, self.mission = order, order.mission
        self._window = None
        self._held_s = 0.0
        self._head_error = self._blocked_by = None
        self._finished_at = None
        self._stopped = None
        self._resume_after = None
        self._paused = self._resume_pending = False
        self._bodies_xy = {}
        self._bind(order)
        self._log.info("mission %r (%s): %d tasks, window L=%d", order.mission.name, order.plan_id or "file",
                       len(order.mission), order.mission.window_size)
        return None

    def command(self, command: str) -> str:
        """``pause``, ``resume`` or ``abort`` the running mission; returns what it did, for the log."""
        if self.mission is None or self._stopped is not None or self._finished_at is not None:
            return f"{command}: no mission runs ({self.phase}); nothing to do"
        task = self._current_task()
        if command == "pause":
            if self._paused:
                return f"pause: already paused at {task}"
            self._paused = True
            self._held_s = 0.0
            return f"paused at {task}: empty window, the controller brakes"
        if command == "resume":
            if not self._paused:
                return f"resume: not paused (at {task})"
            self._paused, self._resume_pending = False, True
            return f"resumed at {task}: the window is re-anchored at the state now"
        if command == "abort":
            self._stopped = f"aborted by the operator (plan/command abort) at {task}"[:REASON_CHARS]
            self._stopped_at = self._last_t
            self._paused = self._resume_pending = False
            return f"{self._stopped}: empty window, the controller brakes"
        raise ConfigError(f"plan command {command!r}: expected pause, resume or abort")

    @property
    def retargets(self) -> int:
        """How many times moved bodies replanned the mission's targets."""
        return self._retargets

    def notify_event(self, name: str) -> bool:
        """The named event arrived (a task held until it can complete): True if an active task awaits it."""
        if self._stopped is not None:
            return False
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
        if self.mission is None:
            return
        if self._window is None:
            self._window, self._started_at = task_window.WindowTracker(self.mission, m), m.t
            self._started_ns = stamp_ns
            return
        if self._window.finished:
            return
        status = self._window.update(m)
        self._held_s = status.hold_elapsed
        self._head_error, self._blocked_by = status.head_error, status.blocked_by
        if status.finished and self.mission is not None:
            self._finished_at = m.t
            self._log.info("mission %r done in %.2f s", self.mission.name, m.t - self._started_at)

    def _bind(self, order: MissionOrder) -> None:
        for binding in order.bindings:
            self._bodies_xy.setdefault(binding.body, binding.body_xy)

    def _watch_bodies(self, bodies: Sequence[TrackedBody], m: Measurement) -> None:
        """Replan the pending and active EE tasks of each bound body that moved beyond the threshold."""
        order, window = self.order, self._window
        if order is None or window is None or window.finished or order.architecture is None or not bodies:
            return
        pending = {spec.name for spec in order.mission.tasks[window.head:]}
        for body in bodies:
            planned = self._bodies_xy.get(body.name)
            if planned is None:
                continue
            xy = (float(body.position[0]), float(body.position[1]))
            if float(np.hypot(xy[0] - planned[0], xy[1] - planned[1])) <= self.body_threshold_m:
                continue
            moved = [b for b in order.bindings if b.body == body.name and b.task in pending]
            self._bodies_xy[body.name] = xy
            if not moved:
                continue
            mission = window.mission
            located = None if order.locate is None else order.locate(body.name, xy)
            try:
                for b in moved:
                    if located is not None:
                        target = (located[0], located[1], b.ee_world[2])
                    else:
                        target = (b.ee_world[0] + xy[0] - b.body_xy[0], b.ee_world[1] + xy[1] - b.body_xy[1],
                                  b.ee_world[2])
                    mission = order.architecture.retarget(mission, b.task, target)
                for i in range(window.head):  # a completed task (the base task that brought the robot here) stays
                    if mission.tasks[i] != window.mission.tasks[i]:
                        mission = mission.with_task(i, window.mission.tasks[i])
                changed = window.replan(mission, m)
            except (ConfigError, InputError) as exc:  # e.g. no stand-off point short of where the person went
                self._log.warning("%s moved to x=%.3f m, y=%.3f m but its tasks cannot follow (%s): they keep "
                                  "their targets", body.name, xy[0], xy[1], exc)
                continue
            self.mission = mission
            self.order = replace(order, mission=mission)
            order = self.order
            self._retargets += 1
            self._log.info("%s moved to x=%.3f m, y=%.3f m (%.3f m from where its tasks were planned): "
                           "replanned %s without stopping", body.name, xy[0], xy[1],
                           float(np.hypot(xy[0] - planned[0], xy[1] - planned[1])),
                           [mission.tasks[i].name for i in changed])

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
        n = 0 if self.mission is None else len(self.mission)
        where = "done" if self._finished_at is not None else f"{window.head + 1}/{n}"
        return f"task {window.active[0].spec.name!r} ({where})"

    def _progress(self, t: float) -> ProgressFields:
        plan_id = None if self.order is None else self.order.plan_id
        if self.mission is None:
            return ProgressFields(l_o=0, n_tasks=0, task_id=None, held_s=0.0, elapsed_s=0.0, restarts=self._restarts,
                                  phase="idle")
        window, n = self._window, len(self.mission)
        end = self._stopped_at if self._stopped is not None else t
        waiting = None
        if window is None:
            l_o, task_id, elapsed = 0, self.mission.tasks[0].name, 0.0
        elif self._finished_at is not None:
            l_o, task_id, elapsed = n, None, self._finished_at - self._started_at
        else:
            l_o, task_id, elapsed = window.head, window.active[0].spec.name, end - self._started_at
            event = window.active[0].spec.completion.event
            waiting = event if event is not None and event in window.awaited_events else None
        error = blocked = None
        if window is not None and self._finished_at is None:
            error, blocked = self._head_error, self._blocked_by
        return ProgressFields(l_o=l_o, n_tasks=n, task_id=task_id, held_s=min(self._held_s, DURATION_BOUND_S),
                              elapsed_s=min(elapsed, DURATION_BOUND_S), stopped=self._stopped,
                              restarts=self._restarts, phase=self.phase, plan_id=plan_id, waiting_for=waiting,
                              error_m=None if error is None else min(error, ERROR_BOUND_M),
                              blocked_by=None if blocked is None else blocked[:REASON_CHARS])
