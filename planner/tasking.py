"""From an instruction in words to a mission the planner's logic runs (:class:`planner.logic.MissionOrder`).

The planner node calls :func:`order_from_instruction` on its worker thread (never in the logic's tick): it
plans the text with the language planner (:func:`planner.language.plan_instruction`) against a copy of the
scene, renders the plan and its tasks for the announcement, and binds each EE task that serves an entity
carried by a mocap body (a person) to that body, so the logic can move the task when the body moves.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from mm_description.frames import base_to_world
from planner.architectures import Architecture, HierarchicalTaskArchitecture, SingleTaskArchitecture
from planner.logic import Binding, MissionOrder
from planner.mission import BasePoseTarget, EETarget, Mission

MATCH_M = 1e-6
"""An EE target serves an entity whose hand-over point it is, to this distance [m]."""


@dataclass(frozen=True)
class PlannedOrder:
    """An instruction planned: the order to run and its account for people (one line each)."""

    order: MissionOrder
    plan_lines: tuple[str, ...]
    task_lines: tuple[str, ...]


def default_architecture(name: str) -> Architecture:
    """The architecture an instruction's ``architecture`` names, with the defaults the language planner uses."""
    return cast(Architecture, SingleTaskArchitecture() if name == "st" else HierarchicalTaskArchitecture())


def ee_world_targets(mission: Mission) -> dict[str, tuple[float, float, float]]:
    """The world position of every EE target [m]; a base-frame one through the base pose that serves it."""
    poses = {t.serves: t.pose for t in mission.tasks if isinstance(t, BasePoseTarget) and t.serves}
    out: dict[str, tuple[float, float, float]] = {}
    for task in mission.tasks:
        if not isinstance(task, EETarget):
            continue
        if task.frame == "world":
            out[task.name] = task.position
        elif task.name in poses:
            p = base_to_world(np.array(poses[task.name]), np.array(task.position))
            out[task.name] = (float(p[0]), float(p[1]), float(p[2]))
    return out


def bind_bodies(mission: Mission, scene: Any) -> tuple[Binding, ...]:
    """Bind each EE target at the hand-over point of an entity that a mocap body carries to that body."""
    bindings = []
    for name, target in ee_world_targets(mission).items():
        for entity in scene:
            body = getattr(entity, "body", None)
            if body is None or entity.kind != "person":
                continue
            ex, ey = entity.position
            if np.hypot(target[0] - ex, target[1] - ey) < MATCH_M:
                standoff = float(getattr(entity, "body_standoff", 0.0))
                distance = float(np.hypot(ex, ey))
                scale = (distance + standoff) / distance if distance > 0 else 1.0
                bindings.append(Binding(name, body, target, (ex * scale, ey * scale)))
                break
    return tuple(bindings)


def scene_locator(scene: Any) -> Callable[[str, tuple[float, float]], tuple[float, float] | None]:
    """The scene's rule for a body's hand-over point (``Scene.update`` on a private copy)."""
    own = copy.deepcopy(scene)

    def locate(body: str, xy: tuple[float, float]) -> tuple[float, float] | None:
        try:
            moved = own.update(body, xy)
        except ValueError:  # an InputError: a body at the origin, not a hand-over point
            return None
        return None if moved is None else (float(moved.position[0]), float(moved.position[1]))

    return locate


def order_from_instruction(text: str, scene: Any, *, backend: str, architecture: str,
                           plan_id: str | None) -> PlannedOrder:
    """Plan ``text`` in ``scene`` (a copy: the caller's scene may move meanwhile); raises what the language
    planner raises for an instruction it cannot plan (an InstructionError, a LanguageModelError)."""
    from planner.language.expand import plan_instruction, render_tasks  # noqa: PLC0415  (lark, openai)
    from planner.language.plan import render_plan  # noqa: PLC0415

    snapshot = copy.deepcopy(scene)
    planned = plan_instruction(text, snapshot, backend=backend, architecture=cast(Any, architecture))
    mission: Mission = planned.mission
    arch = getattr(planned, "architecture", None)
    if arch is None or isinstance(arch, str):
        arch = default_architecture(architecture)
    order = MissionOrder(mission, plan_id=plan_id, architecture=arch, bindings=bind_bodies(mission, snapshot),
                         locate=scene_locator(snapshot))
    return PlannedOrder(order, tuple(_lines(render_plan(planned.plan))), tuple(_lines(render_tasks(mission))))


def _lines(text: str) -> list[str]:
    return [line.rstrip()[:400] for line in str(text).splitlines() if line.strip()][:200]
