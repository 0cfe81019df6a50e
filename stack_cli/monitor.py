"""The mission monitor: follows a mission on the bus and sums it up as a :class:`MissionSummary`."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Any

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    HOLD_PREFIX,
    ControllerStatus,
    MessageError,
    NodeStatus,
    PlanProgress,
    StateEpoch,
    TaskWindow,
    decode,
    is_hold_task,
)
from htmpc_stack.supervisor import Supervisor


@dataclass(frozen=True)
class TaskResult:
    """One task of the plan at the end of a mission."""

    kind: str | None
    last_error_m: float | None
    """The controller's last report while the task was in the window (10 Hz), to the reference at that instant
    (a base pose task: |(x, y, yaw)| mixed): a task that completed can show a little more than its tolerance."""
    planner_error_m: float | None
    """What the planner's completion check saw last while the task was active (PlanProgress) [m]."""
    tolerance_m: float | None
    done: bool
    blocked_by: str | None
    """The completion checks that failed, for a task not done."""


@dataclass(frozen=True)
class ControllerReport:
    """The controller's last ControllerStatus."""

    fallbacks: int
    last_fallback: str | None
    deadline_misses: int
    last_solve_ms: float


@dataclass(frozen=True)
class Spread:
    """Median, 99th percentile (nearest rank) and count of some figures; None figures if there are none."""

    median: float | None = None
    p99: float | None = None
    n: int = 0

    @classmethod
    def of(cls, values: list[float]) -> Spread:
        ordered = sorted(values)
        n = len(ordered)
        if not n:
            return cls()
        median = ordered[n // 2] if n % 2 else 0.5 * (ordered[n // 2 - 1] + ordered[n // 2])
        return cls(median, ordered[min(n - 1, math.ceil(0.99 * n) - 1)], n)


@dataclass
class MissionSummary:
    """A mission's account: tasks done of the total, each task's result, why the planner stopped it (the fault,
    if any), its time. The demo adds what its supervisor saw. :meth:`to_json` is ``demo --json``'s output."""

    finished: bool = False
    tasks_done: int = 0
    tasks_total: int | None = None
    stopped: str | None = None
    """Why the planner stopped the mission, or None."""
    events: list[str] = field(default_factory=list)
    """Restarts of sources of state and what the planner did about them, holds and resumes, in order."""
    mission_time_s: float | None = None
    """The planner's own account, on the stack clock: simulated time in lockstep."""
    wall_time_s: float | None = None
    task_errors_m: dict[str, float] = field(default_factory=dict)
    tasks: dict[str, TaskResult] = field(default_factory=dict)
    controller: ControllerReport | None = None
    state_delay_ms: Spread = field(default_factory=Spread)
    """The age of the state sample each control step waited for, on its arrival at the controller: the
    transport from the robot (across machines, plus their clocks' offset)."""
    deadline_misses: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Ticks that overran their period since start: "loop" from each node's NodeStatus (its main loop; htmpc's
    is the command loop), "control_thread" from ControllerStatus."""
    node_deadline_misses: dict[str, int] = field(default_factory=dict)
    node_dropped_messages: dict[str, int] = field(default_factory=dict)
    node_last_detail: dict[str, str] = field(default_factory=dict)
    """Each node's last reason for being degraded (a device fault in its own words), if it gave one."""
    supervisor_reports: list[str] = field(default_factory=list)
    interrupted: bool = False
    backends: dict[str, str] = field(default_factory=dict)
    recordings: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


class MissionMonitor:
    """Follows plan/progress, ctrl/status, node status and the state epochs during a mission (supervisor's
    session); restarts and the planner's decisions are collected in :attr:`events`."""

    def __init__(self, supervisor: Supervisor) -> None:
        keys = Keys(supervisor.profile.robot)
        self.progress: PlanProgress | None = None
        self.started_at: float | None = None
        self.finished_at: float | None = None
        self.task_errors: dict[str, float] = {}
        self.tasks: dict[str, tuple[str, float, int]] = {}
        """Each task seen in a window: (kind, tolerance [m], plan index); base holds are no plan tasks."""
        self.planner_checks: dict[str, tuple[float | None, str | None]] = {}
        """Each task's last (position error to its goal [m], what kept it from completing) while it was the
        planner's active task (PlanProgress): what its completion checks."""
        self.controller: ControllerStatus | None = None
        self.nodes: dict[str, NodeStatus] = {}
        self.details: dict[str, str] = {}  # each node's last NodeStatus detail
        self.rejected = 0
        self.state_delays_ms: list[float] = []
        """Per control step that waited for a state sample: its arrival at the controller minus its stamp [ms]."""
        self.epochs: dict[str, str] = {}
        """The epoch of each source of state."""
        self.events: list[str] = []
        """Restarts of sources of state and what the planner did about them, in order, for people."""
        self._resuming = False
        self._holding: set[str] = set()  # nodes that hold the robot until an operator resumes
        self._lock = threading.Lock()
        session = supervisor.session
        self._subs = [
            session.declare_subscriber(keys.plan_progress, self._on(PlanProgress, self._progress)),
            session.declare_subscriber(keys.plan_tasks, self._on(TaskWindow, self._window)),
            session.declare_subscriber(keys.ctrl_status, self._on(ControllerStatus, self._status)),
            session.declare_subscriber(keys.all_status, self._on(NodeStatus, self._node)),
            session.declare_subscriber(keys.all_state_epochs, self._on(StateEpoch, self._epoch)),
        ]

    def _on(self, cls, handler):
        def callback(sample) -> None:
            try:
                msg = decode(bytes(sample.payload), cls)
            except MessageError:
                self.rejected += 1
                return
            with self._lock:
                handler(msg)
        return callback

    def _progress(self, msg: PlanProgress) -> None:
        if self.started_at is None:
            self.started_at = time.monotonic()
        before = self.progress
        if msg.stopped is not None and (before is None or before.stopped is None):
            self.events.append(f"planner: {msg.stopped}")
        elif msg.stopped is None and before is not None and msg.restarts > before.restarts:
            self.events.append("planner: holding still until the new state arrives, then resuming from it")
            self._resuming = True
        self.progress = msg
        if msg.task_id is not None and (msg.error_m is not None or msg.blocked_by is not None):
            self.planner_checks[msg.task_id] = (msg.error_m, msg.blocked_by)
        if msg.done and self.finished_at is None:
            self.finished_at = time.monotonic()

    def _window(self, msg: TaskWindow) -> None:
        if self._resuming and msg.tasks:
            self._resuming = False
            self.events.append(f"planner: mission resumed at {msg.tasks[0].id}, window re-anchored at the new state")
        plan_tasks = [task for task in msg.tasks if not is_hold_task(task.id)]
        for i, task in enumerate(plan_tasks):
            self.tasks[task.id] = (task.kind, task.tolerance_m, msg.l_o + i)

    def _status(self, msg: ControllerStatus) -> None:
        self.controller = msg
        if msg.trigger_received_ns and msg.source_stamp_ns:
            self.state_delays_ms.append((msg.trigger_received_ns - msg.source_stamp_ns) / 1e6)
        for task_id, err in zip(msg.window_ids, msg.task_errors_m, strict=False):
            if not is_hold_task(task_id):
                self.task_errors[task_id] = err  # the last error seen while the task was in the window

    def _node(self, msg: NodeStatus) -> None:
        self.nodes[msg.node] = msg
        if msg.detail is not None:
            self.details[msg.node] = msg.detail
        holding = msg.state == "degraded" and msg.detail is not None and msg.detail.startswith(HOLD_PREFIX)
        if holding and msg.node not in self._holding:  # a device fault of the stack's own making: say it now
            self._holding.add(msg.node)
            self.events.append(f"{msg.node} {msg.detail}")
        elif not holding and msg.node in self._holding and msg.state == "running":
            self._holding.discard(msg.node)
            self.events.append(f"{msg.node}: resumed by the operator")

    def _epoch(self, msg: StateEpoch) -> None:
        known = self.epochs.get(msg.source)
        self.epochs[msg.source] = msg.epoch
        if known is not None and known != msg.epoch:
            self.events.append(f"{msg.source} restarted: {msg.reason} (epoch {msg.epoch})")

    @property
    def stopped(self) -> str | None:
        """Why the planner stopped the mission, or None."""
        return None if self.progress is None else self.progress.stopped

    def new_events(self, seen: int) -> list[str]:
        """The events after the first ``seen``."""
        with self._lock:
            return self.events[seen:]

    @property
    def done(self) -> bool:
        """The plan is done (an idle planner, with no plan, is not)."""
        return self.progress is not None and self.progress.done and self.progress.phase != "idle"

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()

    def summary(self) -> MissionSummary:
        with self._lock:
            wall = None
            if self.started_at is not None:
                wall = (self.finished_at or time.monotonic()) - self.started_at
            progress, ctrl, nodes = self.progress, self.controller, sorted(self.nodes.items())
            misses: dict[str, dict[str, Any]] = {n: {"loop": s.deadline_misses, "loop_rate_hz": s.rate_hz}
                                                 for n, s in nodes}
            if ctrl is not None:
                misses.setdefault("htmpc", {})["control_thread"] = ctrl.deadline_misses
            return MissionSummary(
                finished=self.done, tasks_done=progress.l_o if progress else 0,
                tasks_total=progress.n_tasks if progress else None, stopped=self.stopped, events=list(self.events),
                mission_time_s=progress.elapsed_s if progress else None, wall_time_s=wall,
                task_errors_m=dict(self.task_errors), tasks=self._task_results(),
                controller=None if ctrl is None else ControllerReport(
                    fallbacks=ctrl.fallback_count, last_fallback=ctrl.last_fallback,
                    deadline_misses=ctrl.deadline_misses, last_solve_ms=ctrl.solve_time_ms),
                state_delay_ms=Spread.of(self.state_delays_ms), deadline_misses=misses,
                node_deadline_misses={n: s.deadline_misses for n, s in nodes},
                node_dropped_messages={n: s.dropped_messages for n, s in nodes},
                node_last_detail=dict(sorted(self.details.items())))

    def _task_results(self) -> dict[str, TaskResult]:
        """Each task seen, in order: in a window or in the controller's reports (under :attr:`_lock`)."""
        done_before = self.progress.l_o if self.progress else 0
        results = {}
        for task_id in dict.fromkeys([*self.tasks, *self.task_errors]):
            kind, tolerance, index = self.tasks.get(task_id, (None, None, None))
            planner_error, blocked = self.planner_checks.get(task_id, (None, None))
            done = index is not None and index < done_before
            results[task_id] = TaskResult(kind=kind, last_error_m=self.task_errors.get(task_id),
                                          planner_error_m=planner_error, tolerance_m=tolerance, done=done,
                                          blocked_by=None if done else blocked)
        return results
