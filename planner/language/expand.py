"""From an instruction to a mission: plan it (a backend), then expand the plan into the task sequence of
one of the paper's architectures.

Expansion, per step (the EE point of an entity is its ``position`` at its ``height``, or the step's height):

* deliver-to / pick-up-from: what the architecture builds for an EE waypoint. HT-Arch: a base line toward
  the stand-off point 0.8 m short of the EE point toward the origin (tolerance 0.8 m, 0.5 m/s), then the EE
  target (tolerance 0.02 m, hold 1.0 s), as planner/missions/delivery.yaml. ST-Arch: a base pose there
  (heading: the entity's ``heading``, else the base's left side toward the point), stopped, then the EE
  target in the base frame (0.05 m, 0.75 s).
* hold-at-height: as deliver-to at the given height; held for ``duration_s`` (the hold time), or until the
  event (``Completion.event``, hold time 0).
* go-to: the base task alone (a base line, or a base pose under ST-Arch) to the entity's stand-off point.
* wait-for-event: the previous task again, held until the event (the robot stays where it is); it cannot
  be the first step.

Rounds repeat the whole step list; task names are ``<action>_<entity>`` (``deliver_red``,
``base_to_deliver_red``), ``_2``... for a repeat within a round, ``_r<k>`` per round when there are several.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal, Protocol

from htmpc_stack.keys import check_name
from mm_description.frames import wrap_angle
from mm_description.workspace import check_base_target
from planner.architectures import EEWaypoint, HierarchicalTaskArchitecture, SingleTaskArchitecture
from planner.language.errors import InstructionError
from planner.language.plan import (
    DeliverTo,
    GoTo,
    HoldAtHeight,
    InstructionPlan,
    PickUpFrom,
    PlanStep,
    WaitForEvent,
    check_height,
    render_plan,
)
from planner.language.scene import Scene, SceneEntity
from planner.mission import BaseLine, BasePoseTarget, Completion, EETarget, Mission, TaskSpec
from stackbase.errors import ConfigError, InputError

ArchitectureName = Literal["ht", "st"]
ARCHITECTURES: tuple[ArchitectureName, ...] = ("ht", "st")
BACKENDS = ("grammar", "llm", "checked")
"""grammar: the embedded reader; llm: an OpenAI-compatible server; checked: both, and a disagreement refused."""
NAME_CHARS = 64


class PlanBackend(Protocol):
    """Turns an instruction into a validated plan over ``scene`` (or raises an InstructionError)."""

    name: str

    def plan(self, text: str, scene: Scene) -> InstructionPlan:
        ...


@dataclass(frozen=True)
class PlannedMission:
    """An instruction, its plan, and the mission (task sequence) it expands into."""

    text: str
    plan: InstructionPlan
    mission: Mission
    architecture: ArchitectureName

    def render(self) -> str:
        """The plan and the task sequence, for people."""
        return f"plan:\n{_indent(render_plan(self.plan))}\ntasks:\n{_indent(render_tasks(self.mission))}"


def plan_instruction(text: str, scene: Scene, *, backend: str | PlanBackend = "grammar",
                     architecture: ArchitectureName = "ht", name: str = "instruction") -> PlannedMission:
    """Plan the verbal instruction ``text`` over ``scene`` with ``backend`` ("grammar", the embedded
    deterministic reader; "llm", the OpenAI-compatible server of :class:`~planner.language.llm.LLMSettings`'
    defaults; "checked", both compared; or a backend object) and expand it for ``architecture`` ("ht" or "st")."""
    if architecture not in ARCHITECTURES:
        raise ConfigError(f"architecture {architecture!r}: expected one of {', '.join(ARCHITECTURES)}")
    chosen = make_backend(backend)
    plan = chosen.plan(text, scene)
    return PlannedMission(text, plan, expand_plan(plan, scene, architecture, name), architecture)


def make_backend(backend: str | PlanBackend) -> PlanBackend:
    """The backend called ``backend`` ("grammar"; "llm"; "checked": both, compared, see
    :mod:`planner.language.checked`), or ``backend`` itself."""
    if not isinstance(backend, str):
        return backend
    if backend == "grammar":
        from planner.language.grammar import GrammarBackend  # noqa: PLC0415  (only when used)

        return GrammarBackend()
    if backend == "llm":
        from planner.language.llm import LLMBackend  # noqa: PLC0415  (openai only when used)

        return LLMBackend()
    if backend == "checked":
        from planner.language.checked import CheckedBackend  # noqa: PLC0415
        from planner.language.grammar import GrammarBackend  # noqa: PLC0415
        from planner.language.llm import LLMBackend  # noqa: PLC0415

        return CheckedBackend(GrammarBackend(), LLMBackend())
    raise ConfigError(f"backend {backend!r}: expected {', '.join(BACKENDS)}")


# --------------------------------------------------------------------------------------------------
def expand_plan(plan: InstructionPlan, scene: Scene, architecture: ArchitectureName = "ht",
                name: str = "instruction") -> Mission:
    """The task sequence of ``plan`` for ``architecture`` (see the module docstring)."""
    arch: HierarchicalTaskArchitecture | SingleTaskArchitecture = (
        HierarchicalTaskArchitecture() if architecture == "ht" else SingleTaskArchitecture())
    if isinstance(plan.steps[0], WaitForEvent):
        raise InstructionError("a wait cannot be the first step: it keeps holding the previous step's target; "
                               "say where first (deliver to ..., hold at ...)", "incomplete")
    tasks: list[TaskSpec] = []
    for k in range(1, plan.rounds + 1):
        suffix = f"_r{k}" if plan.rounds > 1 else ""
        used: dict[str, int] = {}
        for i, step in enumerate(plan.steps):
            base = _base_name(step, scene)
            used[base] = used.get(base, 0) + 1
            task_name = _task_name(base + (f"_{used[base]}" if used[base] > 1 else "") + suffix, i)
            tasks.extend(_expand_step(step, i, task_name, scene, arch, tasks))
    try:
        return Mission(tuple(tasks), arch.window_size, name)
    except ConfigError as exc:
        raise InstructionError(f"the plan does not make a mission: {exc}") from exc


def _base_name(step: PlanStep, scene: Scene) -> str:
    if isinstance(step, DeliverTo):
        return f"deliver_{scene.entity(step.person).slug}"
    if isinstance(step, PickUpFrom):
        return f"pickup_{scene.entity(step.place).slug}"
    if isinstance(step, GoTo):
        return f"goto_{scene.entity(step.target).slug}"
    if isinstance(step, HoldAtHeight):
        return f"hold_{scene.entity(step.target).slug}"
    return "wait_" + "_".join(step.event.split())


def _task_name(text: str, i: int) -> str:
    text = text[:NAME_CHARS - len("base_to_")]
    try:
        return check_name(text, "task")
    except ValueError as exc:
        raise InstructionError(f"step {i + 1}: no task name can be made from {text!r}: {exc}") from exc


def _expand_step(step: PlanStep, i: int, name: str, scene: Scene,
                 arch: HierarchicalTaskArchitecture | SingleTaskArchitecture,
                 done: Sequence[TaskSpec]) -> list[TaskSpec]:
    where = f"step {i + 1}"
    if isinstance(step, WaitForEvent):
        previous = done[-1]
        completion = replace(previous.completion, hold_time=0.0, event=step.event)
        changes: dict[str, object] = {"name": name, "completion": completion}
        if isinstance(previous, BaseLine | BasePoseTarget):
            changes["serves"] = None
        return [replace(previous, **changes)]  # type: ignore[arg-type]
    if isinstance(step, GoTo):
        entity = scene.entity(step.target)
        return [_base_only(entity, name, arch, where)]
    if isinstance(step, DeliverTo):
        entity, height, hold, event = scene.entity(step.person), step.height_m, None, None
    elif isinstance(step, PickUpFrom):
        entity, height, hold, event = scene.entity(step.place), step.height_m, None, None
    else:
        entity, height, hold, event = scene.entity(step.target), step.height_m, step.duration_s, step.until_event
    z = entity.height if height is None else height
    check_height(entity.position, z, where)
    waypoint = EEWaypoint((entity.position[0], entity.position[1], z), hold_time=0.0 if event else hold, name=name)
    try:
        _check_standoff(entity, arch, where)
        if isinstance(arch, HierarchicalTaskArchitecture):
            pair = arch.mission([waypoint]).tasks
        else:
            pair = arch.mission([waypoint], [heading(entity)]).tasks
    except ConfigError as exc:
        raise InstructionError(f"{where}: {entity.name} cannot be reached: {exc}", "out_of_reach") from exc
    base, ee = pair
    if event is not None:
        ee = replace(ee, completion=replace(ee.completion, event=event))
    return [base, ee]


def _base_only(entity: SceneEntity, name: str, arch: HierarchicalTaskArchitecture | SingleTaskArchitecture,
               where: str) -> TaskSpec:
    try:
        _check_standoff(entity, arch, where)
        if isinstance(arch, HierarchicalTaskArchitecture):
            return BaseLine(name, Completion(arch.base_tolerance), tuple(arch.base_target(entity.target)),
                            arch.cruise_speed)
        pose = arch.base_pose(entity.target, heading(entity))
        return BasePoseTarget(name, Completion(arch.base_tolerance, yaw_tolerance=arch.yaw_tolerance,
                                               stop_speed=arch.stop_speed), tuple(pose), arch.cruise_speed,
                              arch.yaw_rate)
    except ConfigError as exc:
        raise InstructionError(f"{where}: {entity.name} cannot be reached: {exc}", "out_of_reach") from exc


def _check_standoff(entity: SceneEntity, arch: HierarchicalTaskArchitecture | SingleTaskArchitecture,
                    where: str) -> None:
    """The base target of ``entity`` exists (the entity is farther than the stand-off from the anchor) and
    lies in the base workspace."""
    xy = entity.position
    anchor = arch.standoff_anchor
    if not math.hypot(xy[0] - anchor[0], xy[1] - anchor[1]) > arch.standoff:
        raise InstructionError(f"{where}: {entity.name} at ({xy[0]:g}, {xy[1]:g}) m is within the stand-off "
                               f"{arch.standoff:g} m of {anchor}: the base has nowhere to stand short of it",
                               "out_of_reach")
    base_xy = (arch.base_target(entity.target) if isinstance(arch, HierarchicalTaskArchitecture)
               else arch.base_pose(entity.target, 0.0)[0:2])
    try:
        check_base_target(tuple(base_xy), f"the base target for {entity.name}")
    except InputError as exc:
        raise InstructionError(f"{where}: {exc}", "out_of_reach") from exc


def heading(entity: SceneEntity) -> float:
    """Single-task base heading at ``entity`` [rad]: its own, else the base's left side (+y of the base)
    toward the entity as seen from the origin."""
    if entity.heading is not None:
        return entity.heading
    return wrap_angle(math.atan2(entity.position[1], entity.position[0]) - math.pi / 2)


# --------------------------------------------------------------------------------------------------
def render_tasks(mission: Mission) -> str:
    """The task sequence for people: one numbered line per task."""
    lines = [f"{len(mission)} tasks, window L = {mission.window_size}"]
    width = max(len(t.name) for t in mission.tasks)
    for i, t in enumerate(mission.tasks, 1):
        c = t.completion
        if isinstance(t, EETarget):
            x, y, z = t.position
            what = f"EE at ({x:.3f}, {y:.3f}, {z:.3f}) m {t.frame}"
        elif isinstance(t, BaseLine):
            what = f"base line to ({t.position[0]:.3f}, {t.position[1]:.3f}) m at {t.speed:g} m/s"
        elif isinstance(t, BasePoseTarget):
            x, y, yaw = t.pose
            what = f"base pose ({x:.3f}, {y:.3f}) m, yaw {yaw:.2f} rad at {t.speed:g} m/s, {t.yaw_rate:g} rad/s"
        else:
            what = type(t).__name__
        done = f"within {c.tolerance:g} m"
        if c.yaw_tolerance is not None:
            done += f", {c.yaw_tolerance:g} rad"
        if c.stop_speed is not None:
            done += ", stopped"
        if c.event is not None:
            done += f", until event {c.event!r}"
        elif c.hold_time > 0:
            done += f" for {c.hold_time:g} s"
        serves = getattr(t, "serves", None)
        lines.append(f"{i:>3}. {t.name:<{width}}  {what}; done {done}" + (f" [serves {serves}]" if serves else ""))
    return "\n".join(lines)


def _indent(text: str) -> str:
    return "\n".join("  " + line for line in text.splitlines())
