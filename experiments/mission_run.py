"""Closed-loop runs of a planner mission: the task window feeds HTMPC, one control step at a time.

Two ways to turn the window into the controller's tasks:

* HT-Arch (``decoupled=False``): the window's tasks as they are (L = 2, whole-body HTMPC).
* ST-Arch (``decoupled=True``, L = 1): arm and base controlled separately. A base pose task becomes a
  :class:`~htmpc.tasks.BasePoseTask` on (x, y, yaw) alone, so the arm, which no task involves, stays
  where it is; an EE task is solved one level below a task that holds the base at the pose measured
  when the EE task started, so only the arm moves (up to the box tolerance δ of that level).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from experiments.plant import IDEAL
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.references import ConstantReference, Reference
from htmpc.sim import SimResult, home_state, simulate
from htmpc.tasks import BasePoseTask, EEPositionTask, TrackingTask
from mm_description.task_kinds import BASE
from planner import Measurement, Mission, WindowTracker


@dataclass(frozen=True)
class StackedReference(Reference):
    """Several references side by side: [r_1(t), r_2(t), ...] (e.g. a base line and a heading)."""

    parts: tuple[Reference, ...]

    def __post_init__(self) -> None:
        if not self.parts:
            raise ConfigError("StackedReference needs at least one part")
        object.__setattr__(self, "dim", sum(p.dim for p in self.parts))

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.hstack([p.sample(times) for p in self.parts])


@dataclass
class WindowDriver:
    """The (t, x) -> tasks function of :func:`htmpc.sim.simulate` for a mission; records completions.

    Attributes:
        window: the task window.
        robot_controller: the HTMPC whose robot model evaluates the EE position.
        decoupled: ST-Arch mapping (see the module docstring).
        ee_weights: (Q, P) [1/m²] replacing the default EE task weights, or None.
        completions: (task name, time [s]) of every completed task.
        finished_at: when the last task completed [s], else None.
    """

    window: WindowTracker
    robot_controller: HTMPC
    decoupled: bool
    ee_weights: tuple[float, float] | None = None
    completions: list[tuple[str, float]] = field(default_factory=list)
    finished_at: float | None = None
    _hold_pose: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _head: int = -1

    def __call__(self, t: float, x: np.ndarray) -> Sequence[TrackingTask]:
        status = self.window.update(Measurement.from_state(t, x, self.robot_controller.robot))
        if status.advanced:
            self.completions.append((self.window.mission.tasks[status.completed - 1].name, t))
        if status.finished and self.finished_at is None:
            self.finished_at = t
        if self.window.head != self._head:
            self._head = self.window.head
            self._hold_pose = x[0:3].copy()
        tasks = self._decoupled_tasks(self._hold_pose) if self.decoupled else self.window.tasks
        return [self._weighted(task) for task in tasks]

    def _weighted(self, task: TrackingTask) -> TrackingTask:
        if self.ee_weights is None or not isinstance(task, EEPositionTask):
            return task
        return replace(task, stage_weight=self.ee_weights[0], terminal_weight=self.ee_weights[1])

    def done(self) -> bool:
        return self.finished_at is not None

    def _decoupled_tasks(self, hold_pose: np.ndarray) -> list[TrackingTask]:
        """ST-Arch tasks of the current task; ``hold_pose`` is the base pose (3) when it started [m, m, rad]."""
        head = self.window.active[0]
        if head.spec.kind is BASE:
            if head.yaw_reference is None:
                raise ConfigError(f"ST-Arch: base task {head.spec.name!r} has no heading; use a BasePoseTarget")
            return [BasePoseTask(StackedReference((head.task.reference, head.yaw_reference)), name=head.spec.name)]
        return [BasePoseTask(ConstantReference(hold_pose), name="hold_base"), head.task]


@dataclass(frozen=True)
class MissionRun:
    """Outcome of one mission.

    Attributes:
        name: mission name.
        finished_at: completion time of the last task [s], or None if the time limit came first.
        completions: (task, time [s]) in order.
        result: the closed-loop time series.
    """

    name: str
    finished_at: float | None
    completions: list[tuple[str, float]]
    result: SimResult


YAW_WRAP = 1.5 * np.pi
"""The plant's yaw is shifted by 2π beyond this [rad] (see ``SimConfig.yaw_wrap``): the delivery base turns
a full circle every round, and the authors' ±2π yaw bound would stop it in the second round."""


WindowHook = Callable[[float, np.ndarray, WindowTracker, Sequence[TrackingTask]], Sequence[TrackingTask]]
"""``(t, x, window, tasks) -> tasks``: sees the window after each update and may change the controller's tasks."""


def run_mission(controller: HTMPC, mission: Mission, decoupled: bool, time_limit: float,
                ee_weights: tuple[float, float] | None = None, hook: WindowHook | None = None) -> MissionRun:
    """Run ``mission`` from the home state until it finishes or ``time_limit`` [s] passes (ideal plant);
    ``hook`` (e.g. an experiment sending events) runs at every control step."""
    x0 = home_state(controller)
    window = WindowTracker(mission, Measurement.from_state(0.0, x0, controller.robot))
    driver = WindowDriver(window, controller, decoupled, ee_weights)

    def tasks(t: float, x: np.ndarray) -> Sequence[TrackingTask]:
        chosen = driver(t, x)
        return chosen if hook is None else hook(t, x, window, chosen)

    controller.reset()
    cfg = replace(IDEAL.sim_config(time_limit, controller.config.dt, 0), yaw_wrap=YAW_WRAP)
    result = simulate(controller, tasks, x0, cfg, until=driver.done)
    return MissionRun(mission.name, driver.finished_at, list(driver.completions), result)
