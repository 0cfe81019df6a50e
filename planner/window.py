"""The task window [T_lo .. T_lo+L-1] the controller sees, advanced as the current task completes.

``WindowTracker(mission, m)`` activates the first L tasks at the measurement ``m``; ``update(m)`` checks the
current task T_lo and, once its completion criterion has held for its hold time, drops it and activates
the task that enters the window, anchored at that measurement (a base line starts where the base is).
At most one task completes per update. After the last task completes, the window keeps it so the
controller goes on holding it. ``replan`` swaps in a mission whose targets moved and re-anchors the
changed tasks that are active; ``retarget`` does so for one moved EE target by an architecture's rule;
``reanchor`` re-anchors every active task at a new state (after a plant restart reset the world).

Events: a task whose completion names an event (``Completion.event``) is not satisfied until
``notify_event`` reports that event while the task is in the window; the event is used up when that task
completes (a later task awaiting the same name needs the event again). An event no active task awaits is
ignored (``notify_event`` returns False).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

from htmpc.tasks import TrackingTask
from planner.architectures import Architecture
from planner.mission import ActiveTask, Measurement, Mission
from stackbase.errors import ConfigError, InputError

log = logging.getLogger(__name__)

TIME_EPSILON = 1e-9
"""Slack on hold-time comparisons [s], against rounding of accumulated clock values."""


@dataclass(frozen=True)
class WindowStatus:
    """Progress after one update.

    Attributes:
        t: time of the update [s].
        head: l_o, mission index of the current task after the update (the last task once finished).
        completed: number of completed tasks.
        n_tasks: number of tasks in the mission.
        advanced: the previous current task completed in this update and ``head`` moved on.
        finished: every task has completed.
        head_error: position error of the current task [m].
        hold_elapsed: time the current task's criterion has held without interruption [s] (0 after advancing).
        window: names of the tasks the controller sees, highest priority first.
        blocked_by: what keeps the current task from completing, in words: the checks of its criterion that
            fail (:meth:`planner.mission.ActiveTask.unmet`), or the hold time still to run; None once finished.
    """

    t: float
    head: int
    completed: int
    n_tasks: int
    advanced: bool
    finished: bool
    head_error: float
    hold_elapsed: float
    window: tuple[str, ...]
    blocked_by: str | None = None


class WindowTracker:
    """Tracks which tasks of a mission the controller sees.

    Args:
        mission: the task sequence and window size L.
        measurement: the robot at the start; the first L tasks are activated from it.
    """

    def __init__(self, mission: Mission, measurement: Measurement) -> None:
        self._mission = mission
        self._completed = 0
        self._inside_since: float | None = None
        self._last_t = measurement.t
        self._events: set[str] = set()
        size = min(mission.window_size, len(mission))
        self._active: list[ActiveTask] = [mission.tasks[i].activate(i, measurement) for i in range(size)]
        log.info("mission %r started: window %s", mission.name, self._names())

    # ----------------------------------------------------------------------------------------------
    @property
    def mission(self) -> Mission:
        return self._mission

    @property
    def active(self) -> tuple[ActiveTask, ...]:
        """The active tasks, highest priority first."""
        return tuple(self._active)

    @property
    def tasks(self) -> list[TrackingTask]:
        """The controller's task window, highest priority first."""
        return [a.task for a in self._active]

    @property
    def finished(self) -> bool:
        return self._completed == len(self._mission)

    @property
    def head(self) -> int:
        """l_o: mission index of the current task."""
        return self._active[0].index

    # ----------------------------------------------------------------------------------------------
    def update(self, m: Measurement) -> WindowStatus:
        """Check the current task at ``m`` and advance the window if it has completed."""
        self._check_time(m)
        head = self._active[0]
        advanced = False
        unmet = None if self.finished else head.unmet(m, self._events)
        if not self.finished and unmet is None:
            if self._inside_since is None:
                self._inside_since = m.t
            if m.t - self._inside_since >= head.spec.completion.hold_time - TIME_EPSILON:
                self._advance(m)
                advanced = True
        else:
            self._inside_since = None
        hold = 0.0 if self._inside_since is None else m.t - self._inside_since
        blocked = None
        if not self.finished:
            current = self._active[0]
            blocked = current.unmet(m, self._events) if advanced else unmet
            if blocked is None:
                blocked = f"held {hold:.2f} s of {current.spec.completion.hold_time:.2f} s"
        return WindowStatus(m.t, self.head, self._completed, len(self._mission), advanced, self.finished,
                            self._active[0].error(m), hold, self._names(), blocked)

    @property
    def awaited_events(self) -> tuple[str, ...]:
        """Names of the events the active tasks wait for and have not been told of, in window order."""
        if self.finished:
            return ()
        names = (a.spec.completion.event for a in self._active)
        return tuple(dict.fromkeys(n for n in names if n is not None and n not in self._events))

    def notify_event(self, name: str) -> bool:
        """The event ``name`` arrived: recorded if an active task awaits it (True), else ignored (False)."""
        if self.finished or name not in {a.spec.completion.event for a in self._active}:
            return False
        if name not in self._events:
            log.info("event %r arrived for mission %r", name, self._mission.name)
        self._events.add(name)
        return True

    def replan(self, mission: Mission, m: Measurement) -> tuple[int, ...]:
        """Swap in ``mission`` (same tasks, some targets moved); return the indices of the changed tasks.

        Changed active tasks are re-activated at ``m`` (a base line restarts from the measured base
        position at ``m.t``); the current task's hold timer restarts if it changed. Completed tasks must
        not change.
        """
        self._check_time(m)
        old = self._mission
        if len(mission) != len(old) or mission.window_size != old.window_size:
            raise ConfigError(f"replan: the new mission has {len(mission)} tasks and window {mission.window_size}; "
                              f"the running one {len(old)} and {old.window_size}")
        renamed = [i for i, (a, b) in enumerate(zip(old.tasks, mission.tasks, strict=True)) if a.name != b.name]
        if renamed:
            raise ConfigError(f"replan: tasks {renamed} were renamed or reordered; only targets may change")
        changed = tuple(i for i, (a, b) in enumerate(zip(old.tasks, mission.tasks, strict=True)) if a != b)
        done = [i for i in changed if i < self._completed]
        if done:
            raise ConfigError(f"replan: tasks {done} have already completed and cannot change")
        self._mission = mission
        for slot, active in enumerate(self._active):
            if active.index in changed:
                self._active[slot] = mission.tasks[active.index].activate(active.index, m)
                if slot == 0:
                    self._inside_since = None
        if changed:
            log.info("mission %r replanned at t=%.3f s: tasks %s changed", mission.name, m.t,
                     [mission.tasks[i].name for i in changed])
        return changed

    def reanchor(self, m: Measurement) -> tuple[int, ...]:
        """Re-activate every active task at ``m`` (a base line restarts from the measured base position at
        ``m.t``) and restart the current task's hold timer: the state jumped (a plant restart reset the world),
        so the anchors and the time held no longer describe it. Returns the indices of the tasks re-anchored."""
        self._check_time(m)
        self._active = [self._mission.tasks[a.index].activate(a.index, m) for a in self._active]
        self._inside_since = None
        log.info("mission %r re-anchored at t=%.3f s: window %s", self._mission.name, m.t, self._names())
        return tuple(a.index for a in self._active)

    def retarget(self, architecture: Architecture, ee_name: str, position: Sequence[float],
                 m: Measurement) -> tuple[int, ...]:
        """EE task ``ee_name`` moved to ``position`` (world) [m]: replan it and its base task(s) by the
        architecture's rule (see :meth:`replan`); returns the indices of the changed tasks."""
        return self.replan(architecture.retarget(self._mission, ee_name, position), m)

    # ----------------------------------------------------------------------------------------------
    def _advance(self, m: Measurement) -> None:
        done = self._active[0]
        if done.spec.completion.event is not None:
            self._events.discard(done.spec.completion.event)
        self._completed += 1
        self._inside_since = None
        log.info("task %r completed at t=%.3f s (%d/%d)", done.spec.name, m.t, self._completed, len(self._mission))
        if self.finished:
            return
        self._active.pop(0)
        entering = done.index + self._mission.window_size
        if entering < len(self._mission):
            self._active.append(self._mission.tasks[entering].activate(entering, m))

    def _check_time(self, m: Measurement) -> None:
        if m.t < self._last_t:
            raise InputError(f"measurement time {m.t} s is before the previous one, {self._last_t} s")
        self._last_t = m.t

    def _names(self) -> tuple[str, ...]:
        return tuple(a.spec.name for a in self._active)
