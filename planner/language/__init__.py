"""Verbal instructions to missions: a scene of named entities, a typed plan (with its JSON Schema), two
backends that produce it (an embedded grammar, an OpenAI-compatible language model), and its expansion into
the task sequence of an architecture. A library: no bus, no clock.

Backends load on use: ``planner.language.grammar`` (the embedded reader) and ``planner.language.llm`` (openai)."""

from planner.language.errors import InstructionError, LanguageModelError, SceneError
from planner.language.expand import PlanBackend, PlannedMission, expand_plan, plan_instruction, render_tasks
from planner.language.plan import (
    PLAN_SCHEMA,
    DeliverTo,
    GoTo,
    HoldAtHeight,
    InstructionPlan,
    PickUpFrom,
    PlanStep,
    WaitForEvent,
    render_plan,
    validate_plan,
)
from planner.language.scene import DEFAULT_SCENE, Scene, SceneEntity, load_scene, parse_scene

__all__ = [
    "DEFAULT_SCENE",
    "PLAN_SCHEMA",
    "DeliverTo",
    "GoTo",
    "HoldAtHeight",
    "InstructionError",
    "InstructionPlan",
    "LanguageModelError",
    "PickUpFrom",
    "PlanBackend",
    "PlanStep",
    "PlannedMission",
    "Scene",
    "SceneEntity",
    "SceneError",
    "WaitForEvent",
    "expand_plan",
    "load_scene",
    "parse_scene",
    "plan_instruction",
    "render_plan",
    "render_tasks",
    "validate_plan",
]
