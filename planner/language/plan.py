"""The typed plan of a verbal instruction: steps over the scene's entities, repeated for some rounds.

Steps: :class:`DeliverTo` (a person), :class:`PickUpFrom` (a place or object), :class:`GoTo` (any entity,
the base only), :class:`HoldAtHeight` (the end effector at a height at an entity, until an event or for a
time), :class:`WaitForEvent` (hold the previous step's target until an event). An
:class:`InstructionPlan` is the steps and the number of rounds they are run.

The JSON form is described once, by :data:`PLAN_SCHEMA` (JSON Schema draft 2020-12, in the subset
OpenAI-compatible structured output accepts: every property required, optional values nullable). The
language-model backend asks for exactly this schema; :func:`validate_plan` checks a JSON plan against it and
against the scene (entity names and kinds, reachable heights) and returns the typed plan.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from mm_description.workspace import arm_reach, check_ee_target
from planner.language.errors import InstructionError
from planner.language.scene import ENTITY_KINDS, EntityKind, Scene
from stackbase.errors import InputError

MAX_ROUNDS = 100
MAX_STEPS = 64
MAX_DURATION_S = 3600.0
EVENT_PATTERN = r"^[a-z0-9]+( [a-z0-9]+)*$"
"""An event name: lowercase words of letters and digits, single spaces ("ball taken")."""
EVENT_MAX_CHARS = 64


def event_name(text: str) -> str:
    """``text`` as an event name: lowercase, articles and the verbs "is/are/be/been/gets" dropped ("the ball
    is taken" -> "ball taken"); an InstructionError if nothing is left or it is too long."""
    words = [w for w in re.split(r"[^a-z0-9]+", text.lower()) if w]
    kept = [w for w in words if w not in {"the", "a", "an", "is", "are", "was", "be", "been", "being", "gets",
                                          "get", "got", "has", "have", "to"}]
    name = " ".join(kept)
    if not name or len(name) > EVENT_MAX_CHARS:
        raise InstructionError(f"{text!r} is not an event name: expected 1-{EVENT_MAX_CHARS} characters of "
                               f"words (\"ball taken\")", "incomplete")
    return name


@dataclass(frozen=True)
class DeliverTo:
    """Hand over to ``person``: the EE at their hand-over point, at ``height_m`` (None: the scene's height)."""

    person: str
    height_m: float | None = None
    item: str | None = None
    action: ClassVar[str] = "deliver_to"


@dataclass(frozen=True)
class PickUpFrom:
    """Pick up at ``place`` (a place or an object): the EE at its point, at ``height_m`` (None: the scene's)."""

    place: str
    height_m: float | None = None
    item: str | None = None
    action: ClassVar[str] = "pick_up_from"


@dataclass(frozen=True)
class GoTo:
    """Drive the base to ``target`` (its stand-off point); the arm is not asked for anything."""

    target: str
    action: ClassVar[str] = "go_to"


@dataclass(frozen=True)
class HoldAtHeight:
    """Hold the EE at ``target``'s point at ``height_m`` [m] until the event ``until_event`` arrives, or for
    ``duration_s`` [s]: exactly one of the two."""

    target: str
    height_m: float
    until_event: str | None = None
    duration_s: float | None = None
    action: ClassVar[str] = "hold_at_height"


@dataclass(frozen=True)
class WaitForEvent:
    """Keep holding the previous step's target until the event ``event`` arrives."""

    event: str
    action: ClassVar[str] = "wait_for_event"


PlanStep = DeliverTo | PickUpFrom | GoTo | HoldAtHeight | WaitForEvent
STEP_TYPES: tuple[type[PlanStep], ...] = (DeliverTo, PickUpFrom, GoTo, HoldAtHeight, WaitForEvent)
_BY_ACTION: dict[str, type[PlanStep]] = {cls.action: cls for cls in STEP_TYPES}
_ENTITY_FIELDS: dict[str, tuple[EntityKind, ...]] = {"person": ("person",), "place": ("place", "object"),
                                                      "target": ENTITY_KINDS}
"""The step fields that name an entity, and the kinds each accepts."""


@dataclass(frozen=True)
class InstructionPlan:
    """The plan of an instruction: ``steps`` in order, the whole list run ``rounds`` times."""

    steps: tuple[PlanStep, ...]
    rounds: int = 1

    def to_json(self) -> dict[str, Any]:
        """The plan's JSON form (as :data:`PLAN_SCHEMA` describes it)."""
        return {"rounds": self.rounds,
                "steps": [{"action": s.action, **{f.name: getattr(s, f.name) for f in fields(s)}} for s in self.steps]}


# --------------------------------------------------------------------------------------------------
def _nullable(kind: str, description: str, **bounds: Any) -> dict[str, Any]:
    return {"type": [kind, "null"], "description": description, **bounds}


_HEIGHT = "height of the end effector above the floor [m]"
_STEP_SCHEMAS: dict[str, dict[str, Any]] = {
    "deliver_to": {
        "person": {"type": "string", "description": "name of the person, as the scene names them"},
        "height_m": _nullable("number", _HEIGHT + "; null: the person's hand-over height", exclusiveMinimum=0),
        "item": _nullable("string", "what is delivered, for people reading the plan; null: not said"),
    },
    "pick_up_from": {
        "place": {"type": "string", "description": "name of the place or object, as the scene names it"},
        "height_m": _nullable("number", _HEIGHT + "; null: the place's height", exclusiveMinimum=0),
        "item": _nullable("string", "what is picked up; null: not said"),
    },
    "go_to": {
        "target": {"type": "string", "description": "name of the person, place or object to drive to"},
    },
    "hold_at_height": {
        "target": {"type": "string", "description": "name of the person, place or object to hold at"},
        "height_m": {"type": "number", "description": _HEIGHT, "exclusiveMinimum": 0},
        "until_event": _nullable("string", "hold until this event (lowercase words: \"ball taken\"); "
                                           "null: for duration_s", pattern=EVENT_PATTERN),
        "duration_s": _nullable("number", "hold this long [s]; null: until until_event", exclusiveMinimum=0),
    },
    "wait_for_event": {
        "event": {"type": "string", "description": "the event awaited (lowercase words: \"door open\")",
                  "pattern": EVENT_PATTERN},
    },
}


def _step_schema(action: str, properties: dict[str, Any]) -> dict[str, Any]:
    props = {"action": {"type": "string", "const": action}, **properties}
    return {"type": "object", "title": _BY_ACTION[action].__name__, "additionalProperties": False,
            "required": list(props), "properties": props}


PLAN_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://htmpc.local/schemas/instruction-plan.json",
    "title": "InstructionPlan",
    "description": "A robot plan: the steps in order, the whole list run `rounds` times.",
    "type": "object",
    "additionalProperties": False,
    "required": ["rounds", "steps"],
    "properties": {
        "rounds": {"type": "integer", "minimum": 1, "maximum": MAX_ROUNDS,
                   "description": "how many times the whole step list is run (1: once)"},
        "steps": {"type": "array", "minItems": 1, "maxItems": MAX_STEPS,
                  "items": {"anyOf": [_step_schema(a, p) for a, p in _STEP_SCHEMAS.items()]}},
    },
}
"""The JSON Schema of a plan, the one the language-model backend asks for."""


# --------------------------------------------------------------------------------------------------
def validate_plan(data: str | bytes | Mapping[str, Any], scene: Scene) -> InstructionPlan:
    """The typed plan of the JSON plan ``data`` (text or parsed), checked against :data:`PLAN_SCHEMA` and the
    scene: entity names (exact or by alias, case-insensitive; the typo policy of :meth:`Scene.lookup`) and
    kinds, heights within the arm's reach, exactly one of until_event and duration_s. An
    :class:`InstructionError` names the field (``steps[1].person``) and what is wrong."""
    if isinstance(data, str | bytes):
        try:
            data = json.loads(data)
        except json.JSONDecodeError as exc:
            raise InstructionError(f"the plan is not JSON: {exc}") from exc
    top = _object(data, "plan", {"rounds", "steps"})
    rounds = top["rounds"]
    if isinstance(rounds, bool) or not isinstance(rounds, int) or not 1 <= rounds <= MAX_ROUNDS:
        raise InstructionError(f"rounds: expected a whole number 1..{MAX_ROUNDS}, got {rounds!r}")
    steps = top["steps"]
    if not isinstance(steps, list) or not 1 <= len(steps) <= MAX_STEPS:
        raise InstructionError(f"steps: expected a list of 1..{MAX_STEPS} steps, got {steps!r}")
    return InstructionPlan(tuple(_step(s, f"steps[{i}]", scene) for i, s in enumerate(steps)), rounds)


def _object(value: object, where: str, keys: set[str]) -> Mapping[str, Any]:
    if not isinstance(value, dict):
        raise InstructionError(f"{where}: expected an object, got {value!r}")
    missing, unknown = sorted(keys - set(value)), sorted(set(value) - keys)
    if missing:
        raise InstructionError(f"{where}: missing {', '.join(missing)}")
    if unknown:
        raise InstructionError(f"{where}: unknown {', '.join(unknown)}; expected {', '.join(sorted(keys))}")
    return value


def _step(value: object, where: str, scene: Scene) -> PlanStep:
    action = value.get("action") if isinstance(value, dict) else None
    if action not in _BY_ACTION:
        raise InstructionError(f"{where}.action: expected one of {', '.join(_BY_ACTION)}, got {action!r}")
    cls = _BY_ACTION[action]
    raw = _object(value, where, {"action", *_STEP_SCHEMAS[action]})
    args: dict[str, Any] = {}
    entity = None
    for name, spec in _STEP_SCHEMAS[action].items():
        item, at = raw[name], f"{where}.{name}"
        nullable = isinstance(spec["type"], list)
        if item is None:
            if not nullable:
                raise InstructionError(f"{at}: required, got null")
            args[name] = None
        elif "string" in spec["type"]:
            if not isinstance(item, str) or not item.strip():
                raise InstructionError(f"{at}: expected a non-empty string, got {item!r}")
            if name in _ENTITY_FIELDS:
                try:
                    entity = scene.lookup(item, _ENTITY_FIELDS[name])
                except InstructionError as exc:
                    raise InstructionError(f"{at}: {exc}", exc.reason) from exc
                item = entity.name
            elif "pattern" in spec:
                item = event_name(item)
            args[name] = item.strip()
        else:
            if isinstance(item, bool) or not isinstance(item, int | float) or not math.isfinite(item):
                raise InstructionError(f"{at}: expected a finite number, got {item!r}")
            if not item > 0:
                raise InstructionError(f"{at}: expected a number > 0, got {item!r}")
            args[name] = float(item)
    if action == "hold_at_height" and (args["until_event"] is None) == (args["duration_s"] is None):
        raise InstructionError(f"{where}: a hold needs exactly one of until_event and duration_s")
    if args.get("duration_s") is not None and args["duration_s"] > MAX_DURATION_S:
        raise InstructionError(f"{where}.duration_s: {args['duration_s']:g} s is longer than {MAX_DURATION_S:g} s")
    if entity is not None and args.get("height_m") is not None:
        check_height(entity.position, args["height_m"], f"{where}.height_m")
    return cls(**args)


def check_height(xy: tuple[float, float], height: float, where: str) -> None:
    """Refuse an EE height [m] at ``xy`` the arm cannot reach; the message names the height and the reach."""
    try:
        check_ee_target((xy[0], xy[1], height), "world", "EE target")
    except InputError as exc:
        raise InstructionError(f"{where}: a height of {height:g} m is out of reach: the arm reaches "
                               f"0..{arm_reach().max_height_m:.2f} m above the floor ({exc})", "out_of_reach") from exc


def render_plan(plan: InstructionPlan) -> str:
    """The plan for people: one numbered line per step, then the rounds."""
    lines = []
    for i, s in enumerate(plan.steps, 1):
        if isinstance(s, DeliverTo):
            text = f"deliver{' ' + s.item if s.item else ''} to {s.person}" + _at(s.height_m)
        elif isinstance(s, PickUpFrom):
            text = f"pick up{' ' + s.item if s.item else ''} from {s.place}" + _at(s.height_m)
        elif isinstance(s, GoTo):
            text = f"go to {s.target}"
        elif isinstance(s, HoldAtHeight):
            until = f"until event {s.until_event!r}" if s.until_event else f"for {s.duration_s:g} s"
            text = f"hold at {s.target} at {s.height_m:g} m {until}"
        else:
            text = f"wait for event {s.event!r}"
        lines.append(f"{i}. {text}")
    lines.append(f"rounds: {plan.rounds}")
    return "\n".join(lines)


def _at(height: float | None) -> str:
    return "" if height is None else f" at {height:g} m"
