"""The bus form of the tasks the planner sends (the controller's :class:`htmpc_stack.messages.Task`), from the
mission's active tasks; reference times [s] count from the planner's epoch [ns, stack clock]."""

from __future__ import annotations

from typing import cast

from htmpc.errors import ConfigError
from htmpc.references import ConstantReference, PiecewiseLinearReference
from htmpc.tasks import TrackingTask
from htmpc_stack.messages import Task, TaskKind, TaskReference
from planner.mission import ActiveTask
from stackbase.units import NS_PER_S


def task_message(active: ActiveTask, epoch_ns: int) -> Task:
    """The bus form of an active task's own controller task (of :func:`window_tasks`, the one after its base
    hold if it has one); its reference times [s] count from ``epoch_ns`` [ns]."""
    return window_tasks(active, epoch_ns)[-1 if active.hold_base_pose is not None else 0]


def window_tasks(active: ActiveTask, epoch_ns: int) -> tuple[Task, ...]:
    """The bus form of what the controller tracks for an active task (:meth:`ActiveTask.controller_tasks`:
    a pose task as one ``base_pose`` task, an EE task that holds the base below a ``base_pose`` hold);
    reference times [s] count from ``epoch_ns`` [ns]. A hold carries no completion (tolerance and hold 0)."""
    completion = active.spec.completion
    out = []
    for task in active.controller_tasks():
        own = task.name == active.spec.name
        out.append(Task(id=task.name, kind=cast(TaskKind, task.kind), reference=_reference(task, epoch_ns),
                        tolerance_m=completion.tolerance if own else 0.0,
                        hold_s=completion.hold_time if own else 0.0, lex_scale=task.lex_scale))
    return tuple(out)


def _reference(task: TrackingTask, epoch_ns: int) -> TaskReference:
    ref = task.reference
    if isinstance(ref, ConstantReference):
        return TaskReference.waypoint(ref.point)
    if isinstance(ref, PiecewiseLinearReference):
        start_ns = epoch_ns + round(float(ref.times[0]) * NS_PER_S)
        t_s = tuple((ref.times - ref.times[0]).tolist())
        return TaskReference(start_ns=start_ns, t_s=t_s, points=tuple(map(tuple, ref.points.tolist())))
    raise ConfigError(f"task {task.name!r}: a {type(ref).__name__} cannot be sent as a task reference")


__all__ = ["task_message", "window_tasks"]
