"""The embedded reader's steps of one clause, by action: what a delivery, a pick-up, a go-to, a hold or a wait
said with its references, height, item and end gives as plan steps (or why it is refused)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from planner.language.clauses import Parsed
from planner.language.lexicon import Action
from planner.language.plan import DeliverTo, GoTo, HoldAtHeight, PickUpFrom, PlanStep, WaitForEvent
from planner.language.resolve import one_place, place_or_item, resolve
from planner.language.scene import Scene
from planner.language.tokens import Height, Ref, Verb, refuse


@dataclass(frozen=True)
class StepParts:
    """What one clause said, read: its verb, references, height, item and end, the clause read before it and the
    clause being read (a hold or a wait records on them whether a hold is open, merged or has its height)."""

    scene: Scene
    verb: Verb
    refs: list[Ref]
    height: Height | None
    item: str | None
    end_event: str | None
    end_time: float | None
    previous: Parsed | None
    parsed: Parsed


def deliver_steps(parts: StepParts) -> list[PlanStep]:
    """Hand-overs to each person named (none named: refused; an end: refused, a list goes on)."""
    verb, refs, height = parts.verb, parts.refs, parts.height
    item, end_event, end_time = parts.item, parts.end_event, parts.end_time
    steps: list[PlanStep] = []
    if not refs:
        people = ", ".join(parts.scene.names("person"))
        raise refuse("incomplete", f"{verb.word} to whom? name a person: {people}")
    if end_event or end_time:
        raise refuse("not_understood", "an end (until/for) on a step that continues a list; say the hold "
                                       "as its own step: \"then hold it there until ...\"")
    for ref in refs:
        for e in resolve(parts.scene, ref, ("person",)):
            steps.append(DeliverTo(e.name, None if height is None else height.at(e), item))
    return steps


def pick_up_steps(parts: StepParts) -> list[PlanStep]:
    """Pick-ups from each place named, or from the phrase's place or the scene's only place."""
    refs, height, item, end_event, end_time = parts.refs, parts.height, parts.item, parts.end_event, parts.end_time
    steps: list[PlanStep] = []
    if end_event or end_time:
        raise refuse("not_understood", "a pick-up does not wait for an event or a time; say \"then hold ...\"")
    if refs:
        for ref in refs:
            for e in resolve(parts.scene, ref, ("place", "object")):
                steps.append(PickUpFrom(e.name, None if height is None else height.at(e), item))
    else:
        place, item2 = place_or_item(parts.scene, item)
        steps.append(PickUpFrom(place.name, None if height is None else height.at(place), item2))
    return steps


def go_steps(parts: StepParts) -> list[PlanStep]:
    """Base moves to each target named (a height or an end: refused, that is a hold)."""
    verb, refs, height, end_event, end_time = parts.verb, parts.refs, parts.height, parts.end_event, parts.end_time
    steps: list[PlanStep] = []
    if height is not None or end_event or end_time:
        raise refuse("not_understood", f"{verb.word}: going somewhere moves the base only; a height or an "
                                       f"end needs a hold (\"hold at 1 m at Red until ...\")")
    if not refs:
        raise refuse("incomplete", f"{verb.word} where? name a person, place or object")
    for ref in refs:
        for e in resolve(parts.scene, ref, ("person", "place", "object")):
            steps.append(GoTo(e.name))
    return steps


def hold_steps(parts: StepParts) -> list[PlanStep]:
    """One hold at the place named or the step before's, at the height said or the one there."""
    verb, refs, height = parts.verb, parts.refs, parts.height
    end_event, end_time, previous, parsed = parts.end_event, parts.end_time, parts.previous, parts.parsed
    steps: list[PlanStep] = []
    entity = one_place(parts.scene, refs, previous, verb)
    parsed.open_hold = end_event is None and end_time is None
    z = entity.height if height is None else height.at(entity)
    before = previous.steps[-1] if previous is not None and previous.steps else None
    if height is None and not refs and isinstance(before, DeliverTo | PickUpFrom | HoldAtHeight) \
            and before.height_m is not None:
        z = before.height_m  # "hold it there": where the end effector is
    steps.append(HoldAtHeight(entity.name, z, end_event, end_time))
    parsed.hold_height_given = height is not None
    return steps


def wait_steps(parts: StepParts) -> list[PlanStep]:
    """A wait: for a time, a hold where the step before handed over; for an event, the end of an open hold
    before it or a wait of its own (after a move to the place named, if one)."""
    verb, refs, height = parts.verb, parts.refs, parts.height
    end_event, end_time, previous, parsed = parts.end_event, parts.end_time, parts.previous, parts.parsed
    steps: list[PlanStep] = []
    if height is not None:
        raise refuse("not_understood", "a wait keeps the previous step's place and height; say the height "
                                       "there")
    if refs:
        entity = one_place(parts.scene, refs, None, verb)
        steps.append(GoTo(entity.name))
    if end_event is None and end_time is None:
        raise refuse("incomplete", "wait until what? \"wait until the ball is taken\"")
    if end_time is not None:
        before = previous.steps[-1] if previous is not None and previous.steps and not refs else None
        if not isinstance(before, DeliverTo | PickUpFrom | HoldAtHeight):
            raise refuse("incomplete", f"a wait needs an event (\"wait until the ball is taken\"), or a "
                                       f"hand-over before it to hold for the time ({end_time:g} s)")
        target = before.person if isinstance(before, DeliverTo) else (
            before.place if isinstance(before, PickUpFrom) else before.target)
        entity = parts.scene.entity(target)
        z = before.height_m if before.height_m is not None else entity.height
        steps.append(HoldAtHeight(entity.name, z, None, end_time))
    else:
        assert end_event is not None
        if previous is not None and previous.open_hold and not refs:
            previous.close_hold(end_event)
            parsed.merged = True
        else:
            steps.append(WaitForEvent(end_event))
    return steps


BUILDERS: dict[Action, Callable[[StepParts], list[PlanStep]]] = {
    "deliver_to": deliver_steps, "pick_up_from": pick_up_steps, "go_to": go_steps, "hold_at_height": hold_steps,
    "wait_for_event": wait_steps,
}
"""The steps of a clause by its action."""
