"""The embedded reader's references resolved on the scene: names, "everyone", pronouns (refused), the one
place of a hold, the place of a pick-up."""

from __future__ import annotations

from planner.language.clauses import Parsed
from planner.language.errors import InstructionError
from planner.language.lexicon import (
    PRONOUNS,
    Action,
)
from planner.language.plan import (
    DeliverTo,
    GoTo,
    HoldAtHeight,
    PickUpFrom,
)
from planner.language.scene import Scene, SceneEntity
from planner.language.tokens import (
    Ref,
    Verb,
    refuse,
)


def pronoun(scene: Scene, word: str, action: Action) -> InstructionError:
    kinds = ("person",) if action == "deliver_to" else ("person", "place", "object")
    fitting = [e.name for e in scene if e.kind in kinds]
    return refuse("ambiguous", f"{word!r} is ambiguous: it does not say which; name one of {', '.join(fitting)}")

def resolve(scene: Scene, ref: Ref, kinds: tuple[str, ...]) -> list[SceneEntity]:
    if ref.everyone:
        people = scene.of_kind("person")
        if "person" not in kinds or not people:
            raise refuse("unknown_action", f"{ref.text!r} names people, and this step needs a "
                                           f"{' or '.join(kinds)}")
        return people
    if ref.text in PRONOUNS:
        raise pronoun(scene, ref.text, "deliver_to" if kinds == ("person",) else "go_to")
    return [scene.lookup(ref.text, kinds)]  # type: ignore[arg-type]

def one_place(scene: Scene, refs: list[Ref], previous: Parsed | None, verb: Verb) -> SceneEntity:
    if len(refs) > 1:
        raise refuse("conflict", f"{verb.word} at {', '.join(r.text for r in refs)}: a hold names one place")
    if refs:
        return resolve(scene, refs[0], ("person", "place", "object"))[0]
    before = previous.steps[-1] if previous is not None and previous.steps else None
    if isinstance(before, DeliverTo):
        return scene.entity(before.person)
    if isinstance(before, PickUpFrom):
        return scene.entity(before.place)
    if isinstance(before, GoTo | HoldAtHeight):
        return scene.entity(before.target)
    raise refuse("incomplete", f"{verb.word} where? a hold needs a place: \"hold at 1.2 m at Red ...\" (or "
                               f"after a step that goes there)")

def place_or_item(scene: Scene, phrase: str | None) -> tuple[SceneEntity, str | None]:
    """A pick-up without "from": the phrase names the place if it can, else it is the item and the place is
    the scene's only place."""
    if phrase is not None:
        try:
            return scene.lookup(phrase, ("place", "object")), None
        except InstructionError:
            pass
    places = scene.of_kind("place")
    if len(places) != 1:
        raise refuse("incomplete", f"pick up{' ' + phrase if phrase else ''} from where? the scene has "
                                   f"{len(places)} places ({', '.join(p.name for p in places)}); say \"from ...\"")
    return places[0], phrase
