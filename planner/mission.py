"""Mission types: the ordered task-space tasks a planner hands to the controller, and when each is done.

A :class:`Mission` is a sequence of task specifications (an EE target, a base line, a base pose) with
completion criteria. Specifications carry no time: a task's reference is built when it becomes active,
by :meth:`TaskSpec.activate` from the measurement at that instant, so a straight line starts where the
base is when the controller first sees it. The result, an :class:`ActiveTask`, holds the
:mod:`htmpc.tasks` task the controller tracks and the world-frame goal its completion is judged against.

World frame: x, y on the floor [m], z up [m], yaw about z [rad]. The base frame is at the base's floor
point, rotated by its yaw.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from typing import ClassVar, Literal

import numpy as np

from htmpc.model import RobotModel
from htmpc.params import NQ, NX
from htmpc.references import ConstantReference, PiecewiseLinearReference, Reference, straight_line
from htmpc.tasks import BasePoseTask, BasePositionTask, EEPositionTask, TrackingTask
from htmpc.validation import as_finite_array
from htmpc_stack.messages import HOLD_BASE_SUFFIX
from mm_description.frames import base_to_world, wrap_angle
from mm_description.task_kinds import BASE, EE, TaskKindSpec
from stackbase.checks import finite_vector
from stackbase.errors import ConfigError, InputError

Frame = Literal["world", "base"]


def _finite_tuple(value: object, size: int, name: str) -> tuple[float, ...]:
    return finite_vector(name, np.asarray(value, dtype=float).ravel(), size)


HELD_LEX_SCALE = 0.1
"""Factor on the controller's lexicographic tolerance for an EE task held until an event
(:attr:`htmpc.tasks.TrackingTask.lex_scale`). With the controller's delta (0.01 m) a held EE gives way to the
base task below it by up to delta at every step and settles about 0.043 m off target, past its 0.02 m
tolerance, while the base moves on; at a tenth it stays within about 0.011 m and the base still advances
(measured in process on the delivery scene: docs/PLANNER.md, "Holding until an event")."""


@dataclass(frozen=True)
class Completion:
    """When a task is complete: within ``tolerance`` (and the optional checks) for ``hold_time``.

    Attributes:
        tolerance: bound on the position error |p - goal| [m]; strict (error < tolerance).
        hold_time: how long the checks must hold without interruption [s]; 0 completes at once.
        yaw_tolerance: bound on the wrapped heading error [rad] (pose tasks); None: not checked.
        stop_speed: bound on |(v_x, v_y, ω)| of the base [m/s, m/s, rad/s], the authors' "stopped" test;
            None: not checked.
        event: held until the named event arrives: the checks are not satisfied before the window has been
            told of the event (:meth:`planner.window.WindowTracker.notify_event`); None: no event awaited.
    """

    tolerance: float
    hold_time: float = 0.0
    yaw_tolerance: float | None = None
    stop_speed: float | None = None
    event: str | None = None

    def __post_init__(self) -> None:
        if self.event is not None and not (isinstance(self.event, str) and self.event.strip()):
            raise ConfigError(f"Completion.event must be None or a non-empty name, got {self.event!r}")
        if not (np.isfinite(self.tolerance) and self.tolerance > 0):
            raise ConfigError(f"Completion.tolerance must be a finite number > 0 m, got {self.tolerance}")
        if not (np.isfinite(self.hold_time) and self.hold_time >= 0):
            raise ConfigError(f"Completion.hold_time must be a finite number >= 0 s, got {self.hold_time}")
        for name in ("yaw_tolerance", "stop_speed"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ConfigError(f"Completion.{name} must be None or a finite number > 0, got {value}")


@dataclass(frozen=True)
class Measurement:
    """What task completion is judged on, at one time.

    Attributes:
        t: time [s], on the controller's clock.
        ee_position: end-effector point (3), world [m].
        base_pose: base (x, y, yaw) [m, m, rad].
        base_velocity: base (v_x, v_y, ω), world [m/s, m/s, rad/s].
    """

    t: float
    ee_position: np.ndarray
    base_pose: np.ndarray
    base_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if not np.isfinite(self.t):
            raise InputError(f"Measurement.t must be finite, got {self.t}")
        for name in ("ee_position", "base_pose", "base_velocity"):
            object.__setattr__(self, name, as_finite_array(getattr(self, name), (3,), f"Measurement.{name}"))

    @classmethod
    def from_state(cls, t: float, x: np.ndarray, robot: RobotModel) -> Measurement:
        """From the robot state x = [q, v] (18), the EE by the robot's forward kinematics."""
        x = as_finite_array(x, (NX,), "state x")
        return cls(t, robot.ee_position(x[:NQ]), x[0:3], x[NQ:NQ + 3])


@dataclass(frozen=True)
class ActiveTask:
    """A task the controller currently sees.

    Attributes:
        index: position of the task in the mission.
        spec: its specification.
        task: the :mod:`htmpc.tasks` task, reference anchored at activation (world frame).
        goal: world position completion is judged against: EE (3) or base (x, y) [m].
        activated_at: activation time [s].
        goal_yaw: final heading of a pose task [rad], else None.
        yaw_reference: heading reference of a pose task [rad], else None.
        hold_base_pose: an EE task of an architecture that moves the arm alone: the base pose (x, y, yaw)
            [m, m, rad] measured at activation, which the controller holds while the arm works; else None.
    """

    index: int
    spec: TaskSpec
    task: TrackingTask
    goal: np.ndarray
    activated_at: float
    goal_yaw: float | None = None
    yaw_reference: Reference | None = None
    hold_base_pose: tuple[float, float, float] | None = None

    def error(self, m: Measurement) -> float:
        """Position error to the goal [m]."""
        return float(np.linalg.norm(self.spec.measured_point(m) - self.goal))

    def satisfied(self, m: Measurement, events: frozenset[str] | set[str] = frozenset()) -> bool:
        """Every check of the completion criterion holds at ``m`` (the hold time is the window's job);
        a task awaiting an event is not satisfied until that event is among ``events`` (those arrived)."""
        return self.unmet(m, events) is None

    def unmet(self, m: Measurement, events: frozenset[str] | set[str] = frozenset()) -> str | None:
        """The checks of the completion criterion that fail at ``m``, in words with their values and bounds
        ("heading error 1.570 rad >= 0.050 rad"), joined by "; "; None when every check holds."""
        c = self.spec.completion
        failed = []
        if c.event is not None and c.event not in events:
            failed.append(f"waiting for the event {c.event!r}")
        error = self.error(m)
        if not error < c.tolerance:
            failed.append(f"position error {error:.3f} m >= {c.tolerance:.3f} m")
        if c.yaw_tolerance is not None and self.goal_yaw is not None:
            yaw_error = abs(wrap_angle(m.base_pose[2] - self.goal_yaw))
            if not yaw_error < c.yaw_tolerance:
                failed.append(f"heading error {yaw_error:.3f} rad >= {c.yaw_tolerance:.3f} rad")
        if c.stop_speed is not None:
            speed = float(np.linalg.norm(m.base_velocity))
            if not speed < c.stop_speed:
                failed.append(f"not stopped: base speed {speed:.3f} >= {c.stop_speed:.3f} (|(v_x, v_y, w)| "
                              f"[m/s, rad/s])")
        return "; ".join(failed) if failed else None

    def controller_tasks(self) -> tuple[TrackingTask, ...]:
        """What the controller tracks for this task, highest priority first.

        A pose task (``yaw_reference`` set) is one :class:`~htmpc.tasks.BasePoseTask` on (x, y, yaw): its line
        and its heading side by side, so the heading its completion checks is the controller's to reach. An EE
        task that holds the base (``hold_base_pose`` set: the single-task architecture moves the arm alone) goes
        below a task holding the base at that pose (named :func:`hold_base_name`). Any other: ``task`` alone.
        """
        if self.yaw_reference is not None:
            return (BasePoseTask(pose_reference(self.task.reference, self.yaw_reference), name=self.task.name),)
        if self.hold_base_pose is not None:
            hold = BasePoseTask(ConstantReference(np.array(self.hold_base_pose)), name=hold_base_name(self.spec.name))
            return hold, self.task
        return (self.task,)


NAME_CHARS = 64
"""Longest task name on the bus (htmpc_stack.keys.NAME_PATTERN)."""


def hold_base_name(ee_name: str) -> str:
    """The name of the task holding the base for the EE task ``ee_name`` (one level above it; no task of the
    mission): ``<ee_name><HOLD_BASE_SUFFIX>``, ``ee_name`` shortened to keep within :data:`NAME_CHARS`."""
    return ee_name[:NAME_CHARS - len(HOLD_BASE_SUFFIX)] + HOLD_BASE_SUFFIX


def pose_reference(line: Reference, heading: Reference) -> PiecewiseLinearReference:
    """One (x, y, yaw) reference [m, m, rad] from a base line (x, y) and a heading (yaw), both piecewise
    linear (:func:`htmpc.references.straight_line`): sampled at the union of their sample times, so it is
    exact between them."""
    if not (isinstance(line, PiecewiseLinearReference) and isinstance(heading, PiecewiseLinearReference)):
        raise ConfigError(f"pose_reference: expected piecewise-linear line and heading, got "
                          f"{type(line).__name__} and {type(heading).__name__}")
    times = np.union1d(line.times, heading.times)
    return PiecewiseLinearReference(times, np.hstack([line.sample(times), heading.sample(times)]))


@dataclass(frozen=True)
class TaskSpec(ABC):
    """A task of a mission: a name (unique in the mission) and a completion criterion."""

    name: str
    completion: Completion

    kind: ClassVar[TaskKindSpec]
    """Task kind of the controller task it becomes (:mod:`mm_description.task_kinds`)."""

    def __post_init__(self) -> None:
        if not self.name:
            raise ConfigError(f"{type(self).__name__}: a task needs a non-empty name")

    @abstractmethod
    def activate(self, index: int, m: Measurement) -> ActiveTask:
        """The task as the controller sees it from ``m.t``, anchored at the measurement ``m``."""

    @abstractmethod
    def measured_point(self, m: Measurement) -> np.ndarray:
        """The point completion is judged on: the EE position (3) or the base position (2), world [m]."""


@dataclass(frozen=True)
class EETarget(TaskSpec):
    """Hold the end effector at ``position`` [m], given in the world frame or in the base frame.

    A base-frame target is placed in the world with the base pose measured at activation (the single-task
    architecture moves the arm relative to a base that has stopped). ``hold_base``: the base is held at that
    pose while the arm works (the single-task architecture's decoupling; :meth:`ActiveTask.controller_tasks`).
    """

    position: tuple[float, float, float]
    frame: Frame = "world"
    hold_base: bool = False

    kind: ClassVar[TaskKindSpec] = EE

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "position", _finite_tuple(self.position, 3, f"EETarget {self.name!r} position"))
        if self.frame not in ("world", "base"):
            raise ConfigError(f"EETarget {self.name!r}: frame must be 'world' or 'base', got {self.frame!r}")

    def world_position(self, base_pose: np.ndarray) -> np.ndarray:
        """The target in the world [m] for a base at ``base_pose`` (x, y, yaw) [m, m, rad]."""
        target = np.array(self.position)
        return target if self.frame == "world" else base_to_world(base_pose, target)

    def measured_point(self, m: Measurement) -> np.ndarray:
        return m.ee_position

    def activate(self, index: int, m: Measurement) -> ActiveTask:
        goal = self.world_position(m.base_pose)
        scale = HELD_LEX_SCALE if self.completion.event is not None else 1.0
        task = EEPositionTask(ConstantReference(goal), name=self.name, lex_scale=scale)
        pose = m.base_pose
        hold = (float(pose[0]), float(pose[1]), float(pose[2])) if self.hold_base else None
        return ActiveTask(index, self, task, goal, m.t, hold_base_pose=hold)


@dataclass(frozen=True)
class BaseLine(TaskSpec):
    """Drive the base along a straight line to ``position`` (x, y) [m] at ``speed`` [m/s], then hold.

    The line starts at the base position measured at activation. ``serves`` names the EE task this base
    target was derived from (replanning moves it with that task), or is None.
    """

    position: tuple[float, float]
    speed: float = 0.5
    serves: str | None = None

    kind: ClassVar[TaskKindSpec] = BASE

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "position", _finite_tuple(self.position, 2, f"BaseLine {self.name!r} position"))
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise ConfigError(f"BaseLine {self.name!r}: speed must be a finite number > 0 m/s, got {self.speed}")

    def measured_point(self, m: Measurement) -> np.ndarray:
        return m.base_pose[0:2]

    def activate(self, index: int, m: Measurement) -> ActiveTask:
        goal = np.array(self.position)
        line = straight_line(m.base_pose[0:2], goal, self.speed, start_time=m.t)
        return ActiveTask(index, self, BasePositionTask(line, name=self.name), goal, m.t)


@dataclass(frozen=True)
class BasePoseTarget(TaskSpec):
    """Drive the base to ``pose`` (x, y, yaw) [m, m, rad]: a straight line at ``speed`` [m/s] and, at the
    same time, the heading at ``yaw_rate`` [rad/s] the short way round; both start from the pose measured
    at activation. ``serves`` as in :class:`BaseLine`.
    """

    pose: tuple[float, float, float]
    speed: float = 0.5
    yaw_rate: float = 0.5
    serves: str | None = None

    kind: ClassVar[TaskKindSpec] = BASE

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "pose", _finite_tuple(self.pose, 3, f"BasePoseTarget {self.name!r} pose"))
        for name in ("speed", "yaw_rate"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"BasePoseTarget {self.name!r}: {name} must be a finite number > 0, got {value}")

    def measured_point(self, m: Measurement) -> np.ndarray:
        return m.base_pose[0:2]

    def activate(self, index: int, m: Measurement) -> ActiveTask:
        goal = np.array(self.pose[0:2])
        line = straight_line(m.base_pose[0:2], goal, self.speed, start_time=m.t)
        yaw0 = float(m.base_pose[2])
        turn = wrap_angle(self.pose[2] - yaw0)
        heading = straight_line(np.array([yaw0]), np.array([yaw0 + turn]), self.yaw_rate, start_time=m.t)
        return ActiveTask(index, self, BasePositionTask(line, name=self.name), goal, m.t,
                          goal_yaw=self.pose[2], yaw_reference=heading)


@dataclass(frozen=True)
class Mission:
    """An ordered task sequence and the controller's window size L (tasks it sees at once).

    Attributes:
        tasks: the tasks, in execution order.
        window_size: L: 2 for the hierarchical-task architecture, 1 for the single-task one.
        name: label for logs.
    """

    tasks: tuple[TaskSpec, ...]
    window_size: int
    name: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "tasks", tuple(self.tasks))
        if not self.tasks:
            raise ConfigError(f"Mission {self.name!r}: a mission needs at least one task")
        if not (isinstance(self.window_size, int) and self.window_size >= 1):
            raise ConfigError(f"Mission {self.name!r}: window_size must be an integer >= 1, got {self.window_size!r}")
        names = [task.name for task in self.tasks]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ConfigError(f"Mission {self.name!r}: task names must be unique; repeated: {duplicates}")

    def __len__(self) -> int:
        return len(self.tasks)

    def index(self, name: str) -> int:
        """Position of the task called ``name``; the error lists the known names."""
        for i, task in enumerate(self.tasks):
            if task.name == name:
                return i
        raise ConfigError(f"Mission {self.name!r} has no task {name!r}; tasks: {[t.name for t in self.tasks]}")

    def with_task(self, index: int, spec: TaskSpec) -> Mission:
        """A copy with task ``index`` replaced by ``spec``."""
        if not 0 <= index < len(self.tasks):
            raise ConfigError(f"Mission {self.name!r}: task index {index} out of range 0..{len(self.tasks) - 1}")
        tasks = list(self.tasks)
        tasks[index] = spec
        return replace(self, tasks=tuple(tasks))
