"""The embedded instruction backend: a deterministic ``lark`` grammar, no network, no model.

What it understands (case-insensitive; "," ";" ":" and a full stop separate steps or list items):

* steps, with their verbs and synonyms:
    - deliver-to: deliver, bring, take, hand, hand over, give, serve -- "deliver the cup to Red", "bring it to
      Blue at 1.1 m", "serve Yellow", "deliver to everyone" (every person, in the scene's order);
    - pick-up-from: pick up, pickup, collect, fetch, get, grab, take ... from -- "pick up the ball from the
      table", "collect from the counter", "fetch the cup" (from the scene's only place);
    - go-to: go, drive, move, head, navigate, travel, return, visit -- "drive to chair 1";
    - hold-at-height: hold, keep, raise, lift -- "hold the ball at 1.2 m at Red until the ball is taken",
      "keep it at 90 cm in front of Blue for 5 seconds" (no place: the previous step's; no height: the
      place's);
    - wait-for-event: wait, pause, stay -- "wait until the door opens", "wait for the go signal";
* sequence words between steps: first, then, next, after that, afterwards, finally, lastly, and, "and then";
* lists of people or places: "Red, Blue, then Yellow", "Red and Blue", "to Red, then to Blue";
* rounds, for the whole instruction, at its start or end: once, twice, thrice, "3 times", "four rounds",
  "for 2 rounds", "in 3 rounds", "repeat twice";
* heights: "at 1.2 m", "at 90 cm", "at a height of 1 m", "1.5 metres high";
* events: "until the ball is taken" -> event "ball taken" (articles and "is/are/be/been/gets" dropped).

Names are resolved by :meth:`planner.language.scene.Scene.lookup`: names and aliases, case-insensitive; the
typo policy accepts one edit (insertion, deletion, substitution, swap of neighbours) of a name or alias of at
least 4 characters when exactly one entity is that close ("Yelow" -> Yellow, "Bleu" -> Blue; "Rde" is
refused: "Red" is too short to guess), and refuses otherwise, naming the closest known names. Verbs and the
other words are not guessed: a misspelt verb is refused, with the verb it is closest to.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from lark import Lark, Token, Transformer, UnexpectedEOF, UnexpectedInput, v_args

from planner.language.errors import InstructionError
from planner.language.plan import (
    DeliverTo,
    GoTo,
    HoldAtHeight,
    InstructionPlan,
    PickUpFrom,
    PlanStep,
    WaitForEvent,
    event_name,
    validate_plan,
)
from planner.language.scene import Scene, SceneEntity, edit_distance

GRAMMAR = r"""
start: (rounds ","*)? sequence (","* rounds)? ","*

sequence: _lead? step (_sep step)*
_lead: "first" | "firstly" | "start" "by"
_sep: ("," | _seq)+
_seq: "then" | "and" | "next" | "finally" | "lastly" | "afterwards" | "after" "that" | "later"

?step: deliver | pickup | goto | hold | wait | wait_time

deliver: _deliver_v item _to targets height?
       | _deliver_v _to? targets height?
_deliver_v: "deliver" | "bring" | "take" | "hand" "over"? | "give" | "serve"
_to: "to" | "for"

pickup: _pickup_v phrase? (_from target)? height?
_pickup_v: "pick" "up" | "pickup" | "collect" | "fetch" | "get" | "grab" | "take"
_from: "from" | "at" | "off"

goto: _go_v _to? target
_go_v: "go" | "drive" | "move" | "head" | "navigate" | "travel" | "return" | "visit"

hold: _hold_v item? (height | _at_place target)* until?
_hold_v: "hold" | "keep" | "raise" | "lift"
_at_place: "at" | "in" "front" "of" | "near" | "next" "to" | "beside" | "by" | "for" | "over"

wait: _wait_v ("until" | "till" | "for") event
wait_time: _wait_v "for"? NUMBER time_unit
_wait_v: "wait" | "pause" | "stay"

until: ("until" | "till") event      -> until_event
     | "for" NUMBER time_unit        -> for_duration
?time_unit: seconds | minutes
seconds: "s" | "sec" | "secs" | "second" | "seconds"
minutes: "min" | "mins" | "minute" | "minutes"

targets: target (_lsep _to? target)*
_lsep: ("," | _seq)+
target: _art? name
      | everyone
      | ("all" | "each" | "every") _art? WORD   -> everyone_of
everyone: "everyone" | "everybody"
name: WORD (WORD | NUMBER | NUMWORD)*
item: _art? (WORD | "of")+
phrase: _art? (WORD | NUMBER | NUMWORD | "of")+
_art: "the" | "a" | "an" | "some" | "my"

height: ("at" | "to")? ("a" "height" "of")? NUMBER length_unit "high"?
?length_unit: metres | centimetres
metres: "m" | "meter" | "meters" | "metre" | "metres"
centimetres: "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres"

event: _evtok+
_evtok: WORD | NUMBER | NUMWORD | "the" | "a" | "an" | "some" | "my" | "to" | "of" | "up" | "off" | "in" | "on"
      | "over" | "from" | "go" | "get" | "move" | "take" | "hand" | "give" | "start" | "by"

rounds: "repeat"? count
count: "once"                            -> once
     | "twice"                           -> twice
     | "thrice"                          -> thrice
     | _num ("times" | "time" | "rounds" | "round" | "cycles" | "loops")
     | ("for" | "in") _num ("rounds" | "round" | "cycles" | "times")
_num: NUMBER | NUMWORD

NUMWORD.2: /(one|two|three|four|five|six|seven|eight|nine|ten)\b/
NUMBER: /\d+(\.\d+)?/
WORD: /[a-z][a-z0-9_'-]*/
%ignore /\s+/
"""

NUMBER_WORDS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8,
                "nine": 9, "ten": 10}
ARTICLES = ("the", "a", "an", "some", "my")
PRONOUNS = {"him", "her", "them", "it", "there", "here", "this", "that", "someone", "somebody", "anyone"}
PEOPLE_WORDS = {"people", "person", "persons", "guests"}
VERBS = ("deliver", "bring", "take", "hand", "give", "serve", "pick", "pickup", "collect", "fetch", "get", "grab",
         "go", "drive", "move", "head", "navigate", "travel", "return", "visit", "hold", "keep", "raise", "lift",
         "wait", "pause", "stay")
_PARSER = Lark(GRAMMAR, parser="earley", lexer="basic", ambiguity="resolve", start="start",
               propagate_positions=True)


# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Ref:
    """A reference to entities as written: a name, or every person."""

    text: str
    everyone: bool = False


@dataclass(frozen=True)
class _Step:
    """A parsed step before its names are resolved."""

    action: str
    refs: tuple[_Ref, ...] = ()
    item: str | None = None
    height_m: float | None = None
    event: str | None = None
    duration_s: float | None = None


@v_args(inline=True)
class _ToSteps(Transformer[Token, Any]):
    """Parse tree -> steps; free text (items, events) is cut from ``text``, the normalised instruction, so
    that keywords inside it ("wait for the go signal") are kept."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self._text = text

    def _span(self, meta: Any) -> str:
        words = self._text[meta.start_pos:meta.end_pos].split()
        while words and words[0] in ARTICLES:
            words = words[1:]
        return " ".join(words)

    def start(self, *parts: Any) -> tuple[list[_Step], list[int]]:
        sequence = next(p for p in parts if isinstance(p, list))
        return sequence, [p for p in parts if isinstance(p, int)]

    def sequence(self, *steps: _Step) -> list[_Step]:
        return list(steps)

    def deliver(self, *parts: Any) -> _Step:
        item = next((p for p in parts if isinstance(p, str)), None)
        refs = next(p for p in parts if isinstance(p, tuple))
        return _Step("deliver_to", refs, item, _height(parts))

    def pickup(self, *parts: Any) -> _Step:
        phrase = next((p for p in parts if isinstance(p, str)), None)
        ref = next((p for p in parts if isinstance(p, _Ref)), None)
        return _Step("pick_up_from", () if ref is None else (ref,), phrase, _height(parts))

    def goto(self, ref: _Ref) -> _Step:
        return _Step("go_to", (ref,))

    def hold(self, *parts: Any) -> _Step:
        item = next((p for p in parts if isinstance(p, str)), None)
        refs = tuple(p for p in parts if isinstance(p, _Ref))
        heights = [p[1] for p in parts if isinstance(p, tuple) and p and p[0] == "height"]
        until = [p for p in parts if isinstance(p, tuple) and p and p[0] in ("event", "duration")]
        if len(refs) > 1 or len(heights) > 1:
            raise InstructionError("a hold names one place and one height")
        return _Step("hold_at_height", refs, item, heights[0] if heights else None,
                     until[0][1] if until and until[0][0] == "event" else None,
                     until[0][1] if until and until[0][0] == "duration" else None)

    def wait(self, event: str) -> _Step:
        return _Step("wait_for_event", event=event)

    def wait_time(self, number: Token, unit: float) -> _Step:
        raise InstructionError(f"a wait needs an event (\"wait until the ball is taken\"), not a time "
                               f"({float(number) * unit:g} s); to stay put for a time, say \"hold ... for "
                               f"{float(number) * unit:g} s\"")

    def until_event(self, event: str) -> tuple[str, str]:
        return ("event", event)

    def for_duration(self, number: Token, unit: float) -> tuple[str, float]:
        return ("duration", float(number) * unit)

    def seconds(self) -> float:
        return 1.0

    def minutes(self) -> float:
        return 60.0

    def targets(self, *refs: _Ref) -> tuple[_Ref, ...]:
        return refs

    def target(self, name: str | _Ref) -> _Ref:
        return name if isinstance(name, _Ref) else _Ref(name)

    def everyone(self) -> _Ref:
        return _Ref("everyone", everyone=True)

    def everyone_of(self, word: Token) -> _Ref:
        if str(word) not in PEOPLE_WORDS:
            raise InstructionError(f"\"all/each/every {word}\" is not understood; say \"everyone\" or name them")
        return _Ref(f"every {word}", everyone=True)

    def name(self, *words: Token) -> str:
        return " ".join(words)

    @v_args(meta=True)
    def item(self, meta: Any, _children: list[Any]) -> str | None:
        text = self._span(meta)
        return None if text in PRONOUNS else text

    @v_args(meta=True)
    def phrase(self, meta: Any, _children: list[Any]) -> str:
        return self._span(meta)

    def height(self, number: Token, unit: float) -> tuple[str, float]:
        return ("height", float(number) * unit)

    def metres(self) -> float:
        return 1.0

    def centimetres(self) -> float:
        return 0.01

    @v_args(meta=True)
    def event(self, meta: Any, _children: list[Any]) -> str:
        return event_name(self._text[meta.start_pos:meta.end_pos])

    def rounds(self, count: int) -> int:
        return count

    def count(self, number: Token) -> int:
        text = str(number)
        value = NUMBER_WORDS[text] if text in NUMBER_WORDS else float(text)
        if value != int(value) or value < 1:
            raise InstructionError(f"rounds: {text} is not a whole number >= 1")
        return int(value)

    def once(self) -> int:
        return 1

    def twice(self) -> int:
        return 2

    def thrice(self) -> int:
        return 3


def _height(parts: tuple[Any, ...]) -> float | None:
    return next((p[1] for p in parts if isinstance(p, tuple) and p and p[0] == "height"), None)


# --------------------------------------------------------------------------------------------------
def normalize_text(text: str) -> str:
    """The instruction as the grammar reads it: lowercase, separators spaced out, units split from numbers,
    "please" and "could you" dropped."""
    text = text.lower().strip()
    text = re.sub(r"(?<!\d)\.|\.(?!\d)|[;:!?]", " , ", text)  # a full stop (not a decimal point) separates
    text = text.replace(",", " , ")
    text = re.sub(r"(\d)([a-z])", r"\1 \2", text)
    text = re.sub(r"\b(please|kindly|could you|can you|would you|robot)\b", " ", text)
    return " ".join(text.split())


def parse_steps(text: str) -> tuple[list[_Step], int]:
    """The steps and rounds of ``text``, names unresolved; an InstructionError if it is not understood."""
    words = normalize_text(text)
    if not words.replace(",", "").strip():
        raise InstructionError("the instruction is empty: say what to do, e.g. \"deliver to Red, then Blue\"")
    try:
        tree = _PARSER.parse(words)
    except UnexpectedInput as exc:
        raise InstructionError(_not_understood(text, words, exc)) from exc
    try:
        steps, rounds = _ToSteps(words).transform(tree)
    except Exception as exc:  # a transformer callback raised: lark wraps it in VisitError
        inner = getattr(exc, "orig_exc", exc)
        if isinstance(inner, InstructionError):
            raise InstructionError(str(inner)) from inner
        raise
    if len(rounds) > 1:
        raise InstructionError(f"rounds given twice ({' and '.join(map(str, rounds))}); say it once")
    return steps, rounds[0] if rounds else 1


def _not_understood(text: str, words: str, exc: UnexpectedInput) -> str:
    if isinstance(exc, UnexpectedEOF):
        return f"cannot plan {text!r}: it ends too early (after {words!r}); say what, where and when"
    position = min(max(getattr(exc, "pos_in_stream", None) or 0, 0), len(words))
    start = words.rfind(" ", 0, position) + 1  # the word the parser stopped in, whole
    rest = words[start:].split()
    word = rest[0] if rest else ""
    if not word:
        return f"cannot plan {text!r}: it ends too early (after {words!r}); say what, where and when"
    before = words[:start].split()
    step_start = not before or before[-1] in (",", "then", "and", "next", "finally", "lastly", "afterwards")
    hint = ""
    if before and before[-1] in ("once", "twice", "thrice", "times", "rounds", "round"):
        hint = "; rounds are for the whole instruction: say them at its start or its end"
    elif step_start:
        close = sorted((edit_distance(word, v), v) for v in VERBS)
        if close[0][0] <= 2 and word not in VERBS:
            hint = f"; did you mean {close[0][1]!r}?"
        else:
            hint = ("; a step starts with deliver/bring/take/hand, pick up/collect/fetch, go/drive/move, "
                    "hold/keep or wait")
    return f"cannot plan {text!r}: {word!r} is not understood there (at {words[start:start + 30]!r}){hint}"


# --------------------------------------------------------------------------------------------------
class GrammarBackend:
    """The deterministic backend: :func:`parse_steps`, then names resolved in the scene, then
    :func:`validate_plan` (the same checks as a language model's answer)."""

    name = "grammar"

    def plan(self, text: str, scene: Scene) -> InstructionPlan:
        raw, rounds = parse_steps(text)
        steps: list[PlanStep] = []
        for s in raw:
            steps.extend(_resolve(s, scene, steps))
        if len(steps) == 0:
            raise InstructionError(f"cannot plan {text!r}: no step")
        return validate_plan(InstructionPlan(tuple(steps), rounds).to_json(), scene)


def _resolve(s: _Step, scene: Scene, before: list[PlanStep]) -> list[PlanStep]:
    if s.action == "deliver_to":
        people = [p for ref in s.refs for p in _entities(ref, scene, ("person",))]
        return [DeliverTo(p.name, s.height_m, s.item) for p in people]
    if s.action == "pick_up_from":
        if s.refs:
            place, item = _entities(s.refs[0], scene, ("place", "object"))[0], s.item
        else:
            place, item = _place_or_item(s.item, scene)
        return [PickUpFrom(place.name, s.height_m, item)]
    if s.action == "go_to":
        return [GoTo(_entities(s.refs[0], scene, ("person", "place", "object"))[0].name)]
    if s.action == "wait_for_event":
        return [WaitForEvent(s.event or "")]
    # hold_at_height
    if s.refs:
        entity = _entities(s.refs[0], scene, ("person", "place", "object"))[0]
    elif before:
        entity = scene.entity(_where(before[-1]))
    else:
        raise InstructionError("a hold needs a place: \"hold at 1.2 m at Red ...\" (or after a step that goes there)")
    if s.event is None and s.duration_s is None:
        raise InstructionError(f"a hold at {entity.name} needs an end: \"until <event>\" or \"for <n> seconds\"")
    return [HoldAtHeight(entity.name, entity.height if s.height_m is None else s.height_m, s.event, s.duration_s)]


def _entities(ref: _Ref, scene: Scene, kinds: tuple[Any, ...]) -> list[SceneEntity]:
    if ref.everyone:
        people = scene.of_kind("person")
        if "person" not in kinds or not people:
            raise InstructionError(f"{ref.text!r} names people, and this step needs a {' or '.join(kinds)}")
        return people
    if ref.text in PRONOUNS:
        fitting = [e.name for e in scene if e.kind in kinds]
        raise InstructionError(f"{ref.text!r} is ambiguous: it does not say which; name one of {', '.join(fitting)}")
    return [scene.lookup(ref.text, kinds)]


def _place_or_item(phrase: str | None, scene: Scene) -> tuple[SceneEntity, str | None]:
    """A pick-up without "from": the phrase names the place if it can, else it is the item and the place is
    the scene's only place."""
    if phrase is not None:
        try:
            return scene.lookup(phrase, ("place", "object")), None
        except InstructionError:
            pass
    places = scene.of_kind("place")
    if len(places) != 1:
        raise InstructionError(f"pick up{' ' + phrase if phrase else ''} from where? the scene has "
                               f"{len(places)} places ({', '.join(p.name for p in places)}); say \"from ...\"")
    return places[0], phrase


def _where(step: PlanStep) -> str:
    if isinstance(step, DeliverTo):
        return step.person
    if isinstance(step, PickUpFrom):
        return step.place
    if isinstance(step, GoTo | HoldAtHeight):
        return step.target
    raise InstructionError("a hold after a wait needs its place: \"hold at 1.2 m at Red ...\"")
