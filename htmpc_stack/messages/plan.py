"""The plan on the bus: task references, the task window the controller sees, the planner's progress, and the
instructions, commands and events an operator sends the planner (with its announcement of what it will do)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from htmpc_stack.messages.fields import COORDINATE, DURATION, MAX_REFERENCE_SAMPLES, MAX_WINDOW_TASKS, NAME
from htmpc_stack.messages.message import COUNT, STAMP, Message
from htmpc_stack.messages.schema import Array, Float, MessageError, Nested, Opt, Str, Struct, spec
from mm_description.task_kinds import TASK_POINT_DIM, TaskKind


@dataclass(frozen=True, kw_only=True)
class TaskReference(Struct):
    """Piecewise-linear position (or pose) reference in the world frame, held outside its sample times.

    Before its first sample the reference is that sample, after its last the last one, so a
    single sample is a fixed waypoint: see :meth:`waypoint`.
    """

    start_ns: int = spec(STAMP, "stack-clock time at which t_s = 0 [ns]")
    t_s: tuple[float, ...] = spec(
        Array(DURATION, 1, MAX_REFERENCE_SAMPLES), "sample times after start_ns, strictly increasing [s]"
    )
    points: tuple[tuple[float, ...], ...] = spec(
        Array(Array(COORDINATE, 2, 3), 1, MAX_REFERENCE_SAMPLES),
        "sample positions, one per time, (x, y) or (x, y, z) [m], or a pose (x [m], y [m], yaw [rad])",
    )

    @classmethod
    def waypoint(cls, position: Sequence[float] | np.ndarray) -> TaskReference:
        """A fixed target position (x, y) or (x, y, z) [m], or pose (x, y, yaw) [m, m, rad]."""
        return cls(start_ns=0, t_s=(0.0,), points=(tuple(position),))

    @property
    def dim(self) -> int:
        """Dimension of the points: 2 (x, y) or 3 (x, y, z)."""
        return len(self.points[0])

    def _check(self) -> None:
        if len(self.points) != len(self.t_s):
            raise MessageError("points", f"{len(self.points)} points for {len(self.t_s)} times")
        for i, point in enumerate(self.points):
            if len(point) != self.dim:
                raise MessageError(f"points[{i}]", f"has {len(point)} coordinates, points[0] has {self.dim}")
        for i in range(1, len(self.t_s)):
            if self.t_s[i] <= self.t_s[i - 1]:
                raise MessageError(f"t_s[{i}]", f"{self.t_s[i]} is not after t_s[{i - 1}] = {self.t_s[i - 1]}")


@dataclass(frozen=True, kw_only=True)
class Task(Struct):
    """One task of the sequence: drive the end effector or the base along a reference."""

    id: str = spec(NAME, "task id, unique within the plan")
    kind: TaskKind = spec(Str(choices=get_args(TaskKind)), "controlled point: 'ee' (x, y, z), 'base' (x, y) or "
                                                                 "'base_pose' (x, y, yaw)")
    reference: TaskReference = spec(Nested(TaskReference), "position reference of the controlled point")
    tolerance_m: float = spec(Float(0.0, 10.0), "completion tolerance on the position error [m]")
    hold_s: float = spec(DURATION, "time the error must stay within tolerance to complete [s]")
    lex_scale: float = spec(Float(0.0, 1.0), "factor on the controller's lexicographic tolerance for what this task "
                                             "gives way to the tasks below it (1: the controller's; an EE held "
                                             "until an event gets less)", default=1.0)

    def _check(self) -> None:
        if self.reference.dim != TASK_POINT_DIM[self.kind]:
            raise MessageError(
                "reference",
                f"kind {self.kind!r} needs {TASK_POINT_DIM[self.kind]}-D points, got {self.reference.dim}-D",
            )


@dataclass(frozen=True, kw_only=True)
class TaskWindow(Message):
    """The tasks the controller sees: plan tasks l_o .. l_o + L - 1, highest priority first."""

    l_o: int = spec(COUNT, "plan index of tasks[0], the window start")
    tasks: tuple[Task, ...] = spec(
        Array(Nested(Task), 0, MAX_WINDOW_TASKS), "the window, in sequence order; empty: hold still"
    )

    def _check(self) -> None:
        ids = [task.id for task in self.tasks]
        for i, task_id in enumerate(ids):
            if task_id in ids[:i]:
                raise MessageError(f"tasks[{i}].id", f"{task_id!r} is already used by tasks[{ids.index(task_id)}]")


HOLD_BASE_SUFFIX = "--hold-base"
"""Ends the id of a window task that holds the base still while the EE task after it moves the arm alone (the
single-task architecture): it is none of the plan's tasks, ``l_o`` does not count it, and it has no completion."""


def is_hold_task(task_id: str) -> bool:
    """The window task ``task_id`` is a base hold (:data:`HOLD_BASE_SUFFIX`), not a plan task."""
    return task_id.endswith(HOLD_BASE_SUFFIX)


PlanPhase = Literal["idle", "running", "paused", "done", "stopped"]
"""Where a plan stands (:attr:`PlanProgress.phase`)."""
ARCHITECTURES = ("ht", "st")
"""The task architectures an instruction may ask for: hierarchical-task (window L = 2) or single-task (L = 1)."""
PLAN_COMMANDS = ("pause", "resume", "abort")
EVENT_NAME = Str(pattern=r"[^\x00-\x1f]{1,100}")
"""A named event, in words ("ball taken")."""
TEXT = Str(pattern=r"[^\x00-\x1f]{1,1000}")
"""An instruction in words, one line."""
LINE = Str(pattern=r"[^\x00-\x1f]{0,400}")
MAX_LINES = 200


@dataclass(frozen=True, kw_only=True)
class PlanProgress(Message):
    """Where the planner is in its task sequence."""

    l_o: int = spec(COUNT, "plan index of the active task; n_tasks once the plan is done")
    n_tasks: int = spec(COUNT, "tasks in the plan")
    task_id: str | None = spec(Opt(NAME), "id of the active task, or null once the plan is done")
    held_s: float = spec(DURATION, "time the active task has been within tolerance [s]")
    elapsed_s: float = spec(DURATION, "time since the plan started; its duration once done [s]", default=0.0)
    stopped: str | None = spec(Opt(Str()), "why the planner stopped the mission (its window is then empty: the "
                                           "controller brakes), or null while it runs", default=None)
    restarts: int = spec(COUNT, "state restarts announced during the mission (StateEpoch); each one stopped it "
                                "or re-anchored its window at the new state", default=0)
    phase: PlanPhase = spec(Str(choices=get_args(PlanPhase)),
                            "idle (no plan: waiting for an instruction), running, paused (empty window: the "
                            "controller brakes), done or stopped", default="running")
    plan_id: str | None = spec(Opt(NAME), "the instruction's plan_id, or null for a mission file", default=None)
    waiting_for: str | None = spec(Opt(EVENT_NAME), "the event the active task is held until (PlanEvent), or null",
                                   default=None)
    error_m: float | None = spec(Opt(Float(0.0, 1000.0)), "the active task's position error to its goal, as its "
                                 "completion measures it [m], or null (not started, or done)", default=None)
    blocked_by: str | None = spec(Opt(Str()), "what keeps the active task from completing, in words: each check of "
                                  "its completion that fails with its value and bound (position, heading, "
                                  "stopped, event), or the hold time still to run; null when not started or done",
                                  default=None)

    @property
    def done(self) -> bool:
        """True once every task of the plan is complete."""
        return self.l_o == self.n_tasks

    def _check(self) -> None:
        if self.l_o > self.n_tasks:
            raise MessageError("l_o", f"{self.l_o} is past the last of {self.n_tasks} tasks")
        if (self.task_id is None) != self.done:
            raise MessageError("task_id", "must be null exactly when the plan is done (l_o == n_tasks)")


@dataclass(frozen=True, kw_only=True)
class Instruction(Message):
    """An instruction in words for the planner: plan it, announce the plan (PlanAnnouncement), run it."""

    plan_id: str = spec(NAME, "chosen by the sender, unique per instruction; the announcement and the progress "
                              "of its plan carry it")
    text: str = spec(TEXT, "the instruction, e.g. 'deliver to Yellow, Red, then Blue'")
    backend: str = spec(NAME, "the planner's language backend that reads it, e.g. 'grammar'")
    architecture: str = spec(Str(choices=ARCHITECTURES), "task architecture: 'ht' (HT-Arch, L = 2) or 'st' (L = 1)")


@dataclass(frozen=True, kw_only=True)
class PlanAnnouncement(Message):
    """The planner's answer to an Instruction: the plan it accepted and now runs, or why it refused."""

    plan_id: str = spec(NAME, "the instruction's plan_id")
    instruction: str = spec(TEXT, "the instruction's text")
    accepted: str = spec(Str(choices=("accepted", "refused")), "'accepted' (the plan runs) or 'refused'")
    plan: tuple[str, ...] = spec(Array(LINE, 0, MAX_LINES), "the plan for people, one line each (empty if refused)")
    tasks: tuple[str, ...] = spec(Array(LINE, 0, MAX_LINES), "the controller tasks, one line each (empty if refused)")
    error: str | None = spec(Opt(Str(pattern=r"[^\x00-\x1f]{1,1000}")), "why it was refused, or null", default=None)

    def _check(self) -> None:
        if (self.error is None) != (self.accepted == "accepted"):
            raise MessageError("error", "must be null exactly when the instruction was accepted")


@dataclass(frozen=True, kw_only=True)
class PlanCommand(Message):
    """Pause (empty window: the controller brakes), resume (re-anchored at the state then) or abort the plan."""

    command: str = spec(Str(choices=PLAN_COMMANDS), "'pause', 'resume' or 'abort'")
    plan_id: str | None = spec(Opt(NAME), "the plan it is meant for; null: whichever runs", default=None)


@dataclass(frozen=True, kw_only=True)
class PlanEvent(Message):
    """A named event ("ball taken"): ends an active EE task held until an event of that name."""

    name: str = spec(EVENT_NAME, "the event, in words")
