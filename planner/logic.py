"""The planner node's logic: state in, the controller's task window and the mission progress out.

No bus, no clock, no threads: :meth:`PlannerLogic.tick` gets the newest state (:class:`PlannerInputs`) and
the time (:class:`~htmpc_stack.runtime.Now`); the node's shell (:mod:`planner.node`) publishes what it returns.

The mission starts (its first L tasks are anchored, a base line starting where the base is) at the first
complete state; a task completes once its criterion has held for its hold time (:mod:`planner.window`).
While any state input is missing or older than ``state_timeout_s`` the window is not advanced and the
logic reports ``degraded``; the last window keeps being published. After the last task the window keeps it
(the controller goes on holding it) and the progress reports the plan done.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, cast

from htmpc.errors import ConfigError
from htmpc.model import RobotModel
from htmpc.references import ConstantReference, PiecewiseLinearReference
from htmpc_stack.messages import DURATION_BOUND_S, ArmJointState, BaseOdometry, BasePose, Task, TaskKind, TaskReference
from htmpc_stack.runtime import Input, Now
from htmpc_stack.state_estimate import state_vector
from planner import window as task_window
from planner.mission import ActiveTask, Measurement, Mission

NS_PER_S = 1_000_000_000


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


@dataclass(frozen=True)
class PlannerOutput:
    """What one tick publishes: the window (None before the mission starts) and the progress."""

    window: WindowFields | None
    progress: ProgressFields


class PlannerLogic:
    """Runs ``mission`` on the measured state (see the module docstring); ``epoch_ns`` [ns, stack clock] is
    mission time 0 (the start in real time, 0 in lockstep)."""

    def __init__(self, mission: Mission, robot: RobotModel, *, epoch_ns: int, state_timeout_s: float,
                 log: logging.Logger | None = None) -> None:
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

    def degraded(self) -> bool:
        """A state input is missing or stale."""
        return self._stale is not None

    def tick(self, inputs: PlannerInputs, now: Now) -> PlannerOutput:
        """Measure, advance the mission, and return the window and progress to publish (at ``now.stamp_ns``)."""
        self._last_t = t = max(self._last_t, (now.stamp_ns - self.epoch_ns) / NS_PER_S)
        m = self._measure(inputs, t)
        if m is not None:
            self._advance(m)
        window = None
        if self._window is not None:
            window = WindowFields(self._window.head,
                                  tuple(task_message(a, self.epoch_ns) for a in self._window.active))
        return PlannerOutput(window, self._progress(t))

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

    def _advance(self, m: Measurement) -> None:
        """Start the mission at the first measurement, then check and advance its window."""
        if self._window is None:
            self._window, self._started_at = task_window.WindowTracker(self.mission, m), m.t
            return
        if self._window.finished:
            return
        status = self._window.update(m)
        self._held_s = status.hold_elapsed
        if status.finished:
            self._finished_at = m.t
            self._log.info("mission %r done in %.2f s", self.mission.name, m.t - self._started_at)

    def _progress(self, t: float) -> ProgressFields:
        window, n = self._window, len(self.mission)
        if window is None:
            l_o, task_id, elapsed = 0, self.mission.tasks[0].name, 0.0
        elif self._finished_at is not None:
            l_o, task_id, elapsed = n, None, self._finished_at - self._started_at
        else:
            l_o, task_id, elapsed = window.head, window.active[0].spec.name, t - self._started_at
        return ProgressFields(l_o=l_o, n_tasks=n, task_id=task_id, held_s=min(self._held_s, DURATION_BOUND_S),
                              elapsed_s=min(elapsed, DURATION_BOUND_S))
