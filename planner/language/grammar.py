"""The embedded instruction backend: a deterministic reader of meaning, no network, no model.

It reads what carries meaning and ignores words that carry none, instead of asking for one sentence form
(the words it knows are in :mod:`planner.language.lexicon`):

* the scene's names (names and aliases, longest first, with the typo policy of
  :meth:`planner.language.scene.Scene.lookup`), and "everyone" / "every person";
* the action of each step, from its verb or a synonym (deliver, bring, carry, give, hand, pass, offer, drop
  off, supply...; pick up, collect, fetch, get...; go, drive, visit, head, swing by, approach...; hold, keep,
  raise...; wait, stay, pause...). A step with no verb continues the previous one ("deliver to Red, then
  Blue"); a bare list of people with no verb at all is a delivery to each ("Red, then Blue, then Yellow");
* the item ("the ball"), the height ("at 1.2 m", "at 90 cm", "at head height", "at waist height": body
  parts have documented figures, :data:`~planner.language.lexicon.BODY_HEIGHTS_M`), the end of a hold
  ("until the ball is taken", "for 5 seconds"; "it" in an event is the item said before it);
* order cues: the order said, "then", "after that", "finally"; ordinals and position words on a step or a
  name ("first Blue, second Red", "Blue first", "Red last", "start with", "end with"); backwards order
  ("... but visit Yellow before that", "deliver to Blue after Red", "before you go to Blue, ...");
* repetition for the whole instruction, at its start or its end ("twice", "3 times", "four rounds",
  "repeat twice:", "do two rounds of").

Safety first: what is not certain is refused with the reason (:attr:`InstructionError.reason`), never
guessed: an empty request; a negation in any form ("don't go to Red", "not Blue", "skip Yellow", "except");
orders that contradict each other (two "first", two heights, an event and a time, two round counts, one
name given two places in the order); a name the scene does not have; an unknown action on a known name
("dance with Red"), or an action that does not fit the name ("deliver to the table"); a word it does not
know outside an item or an event. The reader never maps an unknown verb onto a known one (a misspelt verb
is refused with the verb it is closest to).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from planner.language.errors import InstructionError
from planner.language.lexicon import (
    ALL_WORDS,
    APPROXIMATELY,
    ARTICLES,
    BEFORE_THAT,
    BODY_HEIGHTS_M,
    BODY_LEVEL_WORDS,
    END_PHRASES,
    EVERY_ROUND,
    EVERYONE,
    FILLER_PHRASES,
    IRREGULAR,
    LAST_WORDS,
    METRES,
    MULTI_PREPOSITIONS,
    NEGATIONS,
    NEVER_ITEMS,
    NUMBER_WORDS,
    ORDINALS,
    PARTICLES,
    PEOPLE_WORDS,
    PLACE_PRONOUNS,
    PRONOUNS,
    ROUND_ADVERBS,
    ROUND_NOUNS,
    SECONDS,
    SEQUENCE_PHRASES,
    START_PHRASES,
    TARGET_PREPOSITIONS,
    UNTIL,
    VERBS,
    WAIT_IDIOMS,
    Action,
)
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
from planner.language.scene import TYPO_MIN_CHARS, Scene, SceneEntity, edit_distance, normalize

MAX_NAME_WORDS = 3
PARTICIPLES = frozenset({"brought", "taken", "given", "held", "kept", "got", "gotten", "driven", "gone"})
LAST = 1000
"""The rank of a step said to come last."""
_VERB_PHRASES = sorted((tuple(v.split()) for v in VERBS), key=lambda p: -len(p))
_ALL_PREPOSITIONS = frozenset().union(*TARGET_PREPOSITIONS.values())


# --------------------------------------------------------------------------------------------------
# tokens
@dataclass(frozen=True)
class Event:
    words: tuple[str, ...]


@dataclass(frozen=True)
class Duration:
    seconds: float


@dataclass(frozen=True)
class Height:
    """A height as said: in metres, or a body part's (``part``: the person's own figure if the scene has one)."""

    metres: float
    said: str
    part: str | None = None

    def at(self, entity: SceneEntity) -> float:
        return entity.body_height(self.part) if self.part is not None else self.metres


@dataclass(frozen=True)
class Rounds:
    count: int
    said: str


@dataclass(frozen=True)
class Verb:
    action: Action
    word: str
    said: str = ""

    @property
    def participle(self) -> bool:
        """Said as a past participle ("the cup brought to Blue")."""
        return self.said.endswith("ed") or self.said in PARTICIPLES


@dataclass(frozen=True)
class Ref:
    """A reference to the scene as written (resolved with :meth:`Scene.lookup` and the step's kinds)."""

    text: str
    everyone: bool = False
    known: bool = True


@dataclass(frozen=True)
class Relation:
    """A mid-clause "after"/"before": the words that follow are a step done before/after the rest."""

    before_rest: bool
    word: str


Token = str | Event | Duration | Height | Rounds | Verb | Ref | Relation


def refuse(reason: str, message: str) -> InstructionError:
    return InstructionError(message, reason)


# --------------------------------------------------------------------------------------------------
def normalize_text(text: str) -> list[str]:
    """The instruction as words: lowercase, contractions expanded, possessives dropped, separators as ","
    (a full stop that is not a decimal point too), numbers split from their units."""
    text = text.lower().replace("\u2019", "'").replace("`", "'")
    text = re.sub(r"\bwon't\b", "will not", text)
    text = re.sub(r"\bcan't\b", "can not", text)
    text = re.sub(r"n't\b", " not", text)
    text = re.sub(r"\b(it|that|there|what)'s\b", r"\1 is", text)
    text = re.sub(r"\blet's\b", "let us", text)
    text = re.sub(r"'d\b", " would", text)
    text = re.sub(r"'m\b", " am", text)
    text = re.sub(r"'ll\b", " will", text)
    text = re.sub(r"'re\b", " are", text)
    text = re.sub(r"'ve\b", " have", text)
    text = re.sub(r"'s\b", "", text)
    text = re.sub(r"(?<=\w)[_\-](?=\w)", " ", text)
    text = re.sub(r"(?<![\w.])-(?=\d)", " minus", text)  # "-1 m": a sign, not a dash
    text = text.replace("/", " or ")  # "Red/Blue": one or the other
    text = re.sub(r"(?<!\d)\.|\.(?!\d)|[;:!?,]", " , ", text)
    text = re.sub(r"[^\w., ]|_", " ", text)
    text = text.replace(" minus", " -")
    text = re.sub(r"(\d)([a-z])", r"\1 \2", text)
    return text.split()


def _at(words: Sequence[Token], i: int, phrase: Sequence[str]) -> bool:
    return all(i + k < len(words) and words[i + k] == w for k, w in enumerate(phrase))


def _number(word: Token | None) -> float | None:
    if not isinstance(word, str):
        return None
    if word in NUMBER_WORDS:
        return float(NUMBER_WORDS[word])
    return float(word) if re.fullmatch(r"-?\d+(\.\d+)?", word) else None


def lemma(word: str) -> str:
    """The base form of a verb ("delivering" -> "deliver"), if the lexicon knows it; else ``word``."""
    if word in VERBS or word in IRREGULAR:
        return IRREGULAR.get(word, word)
    candidates: list[str] = []
    if word.endswith("ing") and len(word) > 4:
        stem = word[:-3]
        candidates += [stem, stem + "e", stem[:-1] if len(stem) > 2 and stem[-1] == stem[-2] else stem]
    if word.endswith("ed") and len(word) > 3:
        stem = word[:-2]
        candidates += [stem, stem + "e", word[:-1], stem[:-1] if len(stem) > 2 and stem[-1] == stem[-2] else stem]
    if word.endswith("ies"):
        candidates.append(word[:-3] + "y")
    if word.endswith("es"):
        candidates.append(word[:-2])
    if word.endswith("s"):
        candidates.append(word[:-1])
    return next((c for c in candidates if c in VERBS), word)


def _is_verb_start(words: Sequence[Token], i: int) -> bool:
    w = words[i] if i < len(words) else None
    return isinstance(w, str) and (lemma(w) in VERBS or any(_at(words, i, p) for p in _VERB_PHRASES))


# --------------------------------------------------------------------------------------------------
@dataclass
class _Clause:
    tokens: list[Token]
    said: str
    rank: int | None = None
    before_previous: bool = False
    after_next: bool = False
    but: bool = False


@dataclass
class _Block:
    """Steps said together, placed in the order as a unit."""

    steps: list[PlanStep]
    rank: int | None = None
    keys: list[tuple[str, str]] = field(default_factory=list)


class Reader:
    """Reads one instruction over a scene (see the module docstring); :meth:`plan` is the whole job."""

    def __init__(self, text: str, scene: Scene) -> None:
        self.text = text
        self.scene = scene
        self._references = scene.references()
        self._last_item: str | None = None
        self._ordered = False

    # ----------------------------------------------------------------------------------------------
    def plan(self) -> InstructionPlan:
        words: list[Token] = list(normalize_text(self.text))
        if not any(w != "," for w in words):
            raise self._empty()
        words = self._idioms(words)
        self._negation(words)
        words = self._events(words)
        words = self._durations(words)
        words = self._heights(words)
        words = self._fillers(words)
        words, rounds = self._rounds(words)
        if not any(w != "," for w in words):
            raise self._empty()
        words = self._names(words)
        clauses = self._clauses(words)
        blocks = self._blocks(clauses)
        steps = self._order(blocks)
        if not steps:
            raise self._empty()
        return validate_plan(InstructionPlan(tuple(steps), rounds).to_json(), self.scene)

    def _empty(self) -> InstructionError:
        return refuse("empty", "the instruction is empty: say what to do, e.g. \"deliver to Red, then Blue\"")

    # --- whole-instruction passes ------------------------------------------------------------------
    @staticmethod
    def _replace(words: list[Token], phrase: Sequence[str], by: Sequence[Token]) -> list[Token]:
        out: list[Token] = []
        i = 0
        while i < len(words):
            if _at(words, i, phrase):
                out.extend(by)
                i += len(phrase)
            else:
                out.append(words[i])
                i += 1
        return out

    def _idioms(self, words: list[Token]) -> list[Token]:
        for phrase, meaning in WAIT_IDIOMS:
            words = self._replace(words, phrase, meaning)
        return words

    def _negation(self, words: list[Token]) -> None:
        for i in range(len(words)):
            for phrase in NEGATIONS:
                if _at(words, i, phrase):
                    said = " ".join(phrase)
                    raise refuse("negation", f"{said!r}: a negation is not planned (what to leave out or avoid is "
                                             f"never guessed); say only what to do, e.g. \"deliver to Red, then "
                                             f"Yellow\"")

    def _events(self, words: list[Token]) -> list[Token]:
        """"until <event>" (and "wait for <event>") -> Event, up to the end of the step."""
        out: list[Token] = []
        i = 0
        while i < len(words):
            w = words[i]
            waiting = (w == "for" and out and isinstance(out[-1], str) and lemma(str(out[-1])) in
                       ("wait", "pause", "stay", "remain") or (w == "for" and len(out) > 1 and out[-1] in
                                                               PLACE_PRONOUNS and lemma(str(out[-2])) == "wait"))
            if w in UNTIL or (waiting and _number(words[i + 1] if i + 1 < len(words) else None) is None):
                j = i + 1
                while j < len(words) and not self._step_boundary(words, j):
                    j += 1
                event = [str(x) for x in words[i + 1:j]]
                if any(x == "for" and k + 2 < len(event) + 1 and _number(event[k + 1] if k + 1 < len(event) else "")
                       is not None for k, x in enumerate(event)):
                    raise refuse("conflict", f"a hold with two ends: until {' '.join(event)!r}; say one of \"until "
                                             f"<event>\" and \"for <n> seconds\"")
                if not event:
                    raise refuse("incomplete", f"{w!r} what? name the event: \"until the ball is taken\"")
                out.append(Event(tuple(event)))
                i = j
            else:
                out.append(w)
                i += 1
        return out

    @staticmethod
    def _step_boundary(words: Sequence[Token], j: int) -> bool:
        w = words[j]
        if _at(words, j, ("next", "to")):
            return False
        if w == "," or any(_at(words, j, p) for p in SEQUENCE_PHRASES):
            return True
        return w == "and" and j + 1 < len(words) and isinstance(words[j + 1], str) and words[j + 1] in VERBS

    def _durations(self, words: list[Token]) -> list[Token]:
        out: list[Token] = []
        i = 0
        while i < len(words):
            value = _number(words[i])
            unit = words[i + 1] if i + 1 < len(words) else None
            if value is not None and isinstance(unit, str) and unit in SECONDS:
                if out and out[-1] == "for":
                    out.pop()
                out.append(Duration(value * SECONDS[unit]))
                i += 2
            else:
                out.append(words[i])
                i += 1
        return out

    def _heights(self, words: list[Token]) -> list[Token]:
        out: list[Token] = []
        i = 0
        while i < len(words):
            w = words[i]
            value = _number(w)
            unit = words[i + 1] if i + 1 < len(words) else None
            if value is not None and isinstance(unit, str) and unit in METRES:
                while out and out[-1] in ("at", "to", "of", "height", "a", "about", "around", "roughly",
                                          "approximately", "approx"):
                    out.pop()
                said = f"{w} {unit}"
                i += 2
                if i < len(words) and words[i] == "high":
                    i += 1
                if _at(words, i, ("above", "the", "floor")):
                    i += 3
                out.append(Height(value * METRES[unit], said))
                continue
            if isinstance(w, str) and i + 1 < len(words) and words[i + 1] in BODY_LEVEL_WORDS and _number(w) is None \
                    and w not in ARTICLES and self._after_at(out):
                if w not in BODY_HEIGHTS_M:
                    raise refuse("not_understood", f"{w} {words[i + 1]}: no documented height for {w!r} (known: "
                                                   f"{', '.join(sorted(BODY_HEIGHTS_M))}); say it in metres: "
                                                   f"\"at 1.2 m\"")
                if out and (out[-1] in ("his", "her", "their") or self._is_reference(out[-1])):
                    out.pop()
                while out and (out[-1] == "the" or out[-1] in APPROXIMATELY):
                    out.pop()
                out.pop()  # "at" or "to"
                out.append(Height(BODY_HEIGHTS_M[w], f"{w} {words[i + 1]}", w))
                i += 2
                continue
            out.append(w)
            i += 1
        return out

    def _after_at(self, before: list[Token]) -> bool:
        """The words before a body part read "at [about] [the] [<name>'s / her]"."""
        k = len(before) - 1
        if k >= 0 and (before[k] in ("his", "her", "their") or self._is_reference(before[k])):
            k -= 1
        while k >= 0 and (before[k] == "the" or before[k] in APPROXIMATELY):
            k -= 1
        return k >= 0 and before[k] in ("at", "to")

    def _is_reference(self, word: Token) -> bool:
        return isinstance(word, str) and normalize(word) in self._references

    def _rounds(self, words: list[Token]) -> tuple[list[Token], int]:
        out: list[Token] = []
        found: list[Rounds] = []
        every = False
        i = 0
        while i < len(words):
            w = words[i]
            if any(_at(words, i, p) for p in EVERY_ROUND):
                every = True
                i += 2
                continue
            start = i
            if w == "repeat":
                i += 1
                w = words[i] if i < len(words) else ""
            if w in ROUND_ADVERBS:
                found.append(Rounds(ROUND_ADVERBS[str(w)], str(w)))
                out.append(found[-1])
                i += 1
                continue
            lead = w in ("for", "in")
            n = words[i + 1] if lead and i + 1 < len(words) else w
            value = _number(n)
            k = i + (2 if lead else 1)
            noun = words[k] if k < len(words) else None
            if value is not None and isinstance(noun, str) and noun in ROUND_NOUNS:
                if value != int(value) or value < 1:
                    raise refuse("not_understood", f"rounds: {n} is not a whole number >= 1")
                found.append(Rounds(int(value), f"{n} {noun}"))
                out.append(found[-1])
                i += 3 if lead else 2
                if i < len(words) and words[i] == "of":
                    i += 1
                continue
            if words[start] == "repeat":
                raise refuse("incomplete", "repeat how many times? say \"repeat twice\" or \"3 rounds\"")
            out.append(words[start])
            i = start + 1
        if len(found) > 1:
            raise refuse("conflict", f"rounds given twice ({' and '.join(r.said for r in found)}); say it once")
        if every and not found:
            raise refuse("incomplete", "every round: how many rounds? say \"3 rounds\"")
        if found:
            at = out.index(found[0])
            before = [x for x in out[:at] if x not in (",", "and")]
            after = [x for x in out[at + 1:] if x not in (",", "and")]
            if before and after:
                raise refuse("ambiguous", f"{found[0].said!r} in the middle: rounds are for the whole instruction; "
                                          f"say them at its start or its end")
            out.pop(at)
        return out, found[0].count if found else 1

    def _fillers(self, words: list[Token]) -> list[Token]:
        out: list[Token] = []
        i = 0
        while i < len(words):
            phrase = next((p for p in FILLER_PHRASES if _at(words, i, p)), None)
            if phrase is not None:
                i += len(phrase)
                continue
            out.append(words[i])
            i += 1
        return out

    def _names(self, words: list[Token]) -> list[Token]:
        """Scene names (longest first), "everyone", typos of names: Ref tokens."""
        out: list[Token] = []
        i = 0
        while i < len(words):
            w = words[i]
            if not isinstance(w, str) or w == ",":
                out.append(w)
                i += 1
                continue
            if w in EVERYONE:
                out.append(Ref(w, everyone=True))
                i += 1
                continue
            if w in ALL_WORDS:
                j = i + 1 + (1 if i + 1 < len(words) and words[i + 1] in ("the", "of") else 0)
                j += 1 if j < len(words) and words[j] == "the" else 0
                if j < len(words) and words[j] in PEOPLE_WORDS:
                    out.append(Ref(f"{w} {words[j]}", everyone=True))
                    i = j + 1
                    continue
            match = self._longest_name(words, i)
            if match is not None:
                text, n = match
                follower = words[i + n] if i + n < len(words) else None
                if _number(follower) is not None and not (isinstance(follower, str) and follower in NUMBER_WORDS
                                                          and i + n + 1 < len(words)
                                                          and words[i + n + 1] in ROUND_NOUNS):
                    out.append(Ref(f"{text} {follower}", known=False))  # "chair 9": a number it does not have
                    i += n + 1
                    continue
                out.append(Ref(text))
                i += n
                continue
            typo = self._typo(words, i)
            if typo is not None:
                out.append(Ref(typo[0]))
                i += typo[1]
                continue
            out.append(w)
            i += 1
        return out

    def _longest_name(self, words: Sequence[Token], i: int) -> tuple[str, int] | None:
        for n in range(MAX_NAME_WORDS, 0, -1):
            chunk = words[i:i + n]
            if len(chunk) == n and all(isinstance(c, str) and c != "," for c in chunk):
                text = " ".join(str(c) for c in chunk)
                if normalize(text) in self._references and not (n == 1 and text in ARTICLES):
                    return text, n
        return None

    def _typo(self, words: Sequence[Token], i: int) -> tuple[str, int] | None:
        """A word (with the number after it) one edit from a name or alias: the entity it names, if one."""
        w = str(words[i])
        if len(w) < TYPO_MIN_CHARS - 1 or _known_word(w):
            return None
        for n in (2, 1):
            chunk = words[i:i + n]
            if len(chunk) != n or not all(isinstance(c, str) and c != "," for c in chunk):
                continue
            text = " ".join(str(c) for c in chunk)
            if n == 2 and _number(chunk[1]) is None:
                continue
            try:
                entity = self.scene.lookup(text)
            except InstructionError:
                continue
            return entity.name, n
        return None

    # --- clauses ----------------------------------------------------------------------------------
    def _clauses(self, words: list[Token]) -> list[_Clause]:
        clauses: list[_Clause] = []
        current: list[Token] = []
        flags: dict[str, object] = {}

        def close() -> None:  # order words alone ("before that, ...", "First, Blue") go with the next step
            nonlocal current, flags
            if len(current) == 1 and isinstance(current[0], str) and (current[0] in ORDINALS
                                                                     or current[0] in LAST_WORDS):
                flags["rank"] = ORDINALS.get(current[0], LAST)
                current = []
            if current:
                clauses.append(self._clause(current, flags))
                current, flags = [], {}

        i = 0
        while i < len(words):
            w = words[i]
            if w == ",":
                close()
                i += 1
                continue
            phrase = next((p for p in SEQUENCE_PHRASES if _at(words, i, p)), None)
            if phrase is not None and not _at(words, i, ("next", "to")):
                close()
                if phrase == ("but",):
                    flags["but"] = True
                if phrase[-1] in ("finally", "lastly", "last"):
                    flags["rank"] = LAST
                i += len(phrase)
                continue
            if w == "and" and i + 1 < len(words) and (_is_verb_start(words, i + 1) or words[i + 1] in ORDINALS
                                                      or words[i + 1] in LAST_WORDS):
                close()
                i += 1
                continue
            before_that = next((p for p in BEFORE_THAT if _at(words, i, p)), None)
            if before_that is not None:
                flags["before_previous"] = True
                i += len(before_that)
                continue
            if w in ("before", "after") and isinstance(w, str):
                if not current and not [c for c in current if c != "and"]:
                    if w == "before":
                        flags["after_next"] = True
                    i += 1
                    continue
                current.append(Relation(before_rest=(w == "after"), word=w))
                i += 1
                continue
            current.append(w)
            i += 1
        close()
        return [c for c in clauses if c.tokens or c.rank is not None]

    def _clause(self, tokens: list[Token], flags: dict[str, object]) -> _Clause:
        tokens = [t for t in tokens if t not in ("and",)] if all(t == "and" for t in tokens) else tokens
        while tokens and tokens[0] == "and":
            tokens = tokens[1:]
        rank = flags.get("rank")
        return _Clause(tokens, _said(tokens), rank if isinstance(rank, int) else None,
                       bool(flags.get("before_previous")), bool(flags.get("after_next")), bool(flags.get("but")))

    # --- blocks -----------------------------------------------------------------------------------
    def _blocks(self, clauses: list[_Clause]) -> list[_Block]:
        """Each clause read into steps, in the order said, with their ranks; backwards cues applied."""
        blocks: list[_Block] = []
        previous: _Parsed | None = None
        pending_after: _Block | None = None
        previous_block_count = 0
        read: list[tuple[_Clause, list[tuple[bool, _Parsed]]]] = []
        for clause in clauses:  # all clauses first: a later wait may close an earlier hold
            parsed_parts: list[tuple[bool, _Parsed]] = []
            for before_rest, part in self._split_relation(clause.tokens):
                parsed = self._parse(part, previous, clause)
                if parsed is None:
                    continue
                parsed_parts.append((before_rest, parsed))
                previous = parsed
            if parsed_parts:
                read.append((clause, parsed_parts))
        for clause, parsed_parts in read:
            if self._is_constraint(parsed_parts, blocks):
                continue
            if clause.but and all(p.inherited and not p.ranked for _, p in parsed_parts):
                raise refuse("ambiguous", f"'but {clause.said}': an exception or one more step? say each step, and "
                                          f"leave out what is not to be done")
            main = [p for b, p in parsed_parts if not b]
            subs = [p for b, p in parsed_parts if b]
            ordered = subs + main if subs else [p for _, p in parsed_parts]
            new_blocks: list[_Block] = []
            for parsed in ordered:
                new_blocks.extend(parsed.blocks(clause.rank))
            if clause.before_previous:
                self._ordered = True
                if not blocks:
                    raise refuse("not_understood", f"{clause.said!r} before what? \"before that\" needs a step "
                                                   f"before it")
                at = len(blocks) - previous_block_count
                blocks[at:at] = new_blocks
            elif pending_after is not None:
                at = blocks.index(pending_after)
                blocks[at:at] = new_blocks
                pending_after = None
            else:
                blocks.extend(new_blocks)
            previous_block_count = len(new_blocks)
            if clause.after_next:
                self._ordered = True
                pending_after = new_blocks[0]
            if subs:
                self._ordered = True
        return blocks

    @staticmethod
    def _split_relation(tokens: list[Token]) -> list[tuple[bool, list[Token]]]:
        """A clause with a mid-clause "after"/"before" -> (done before the rest?, words) parts."""
        at = next((k for k, t in enumerate(tokens) if isinstance(t, Relation)), None)
        if at is None:
            return [(False, tokens)]
        relation = tokens[at]
        assert isinstance(relation, Relation)
        head, tail = tokens[:at], tokens[at + 1:]
        if any(isinstance(t, Relation) for t in tail):
            raise refuse("conflict", "two \"before\"/\"after\" in one step: say the order once")
        return [(False, head), (relation.before_rest, tail)]

    def _is_constraint(self, parts: list[tuple[bool, _Parsed]], blocks: list[_Block]) -> bool:
        """"..., but Blue first": a step with no verb that only ranks a name said before."""
        if len(parts) != 1:
            return False
        parsed = parts[0][1]
        if not parsed.inherited or not parsed.ranked or parsed.has_more:
            return False
        said = [k for b in blocks for k in b.keys]
        keys = [k for s in parsed.steps for k in [_key(s)]]
        if not keys or not all(said.count(k) == 1 for k in keys):
            return False
        for step, own in zip(parsed.steps, parsed.ranks, strict=True):
            rank = own if own is not None else parsed.clause_rank
            key = _key(step)
            for b in list(blocks):
                if key in b.keys:
                    k = b.keys.index(key)
                    at = blocks.index(b)
                    alone = _Block([b.steps[k]], rank, [key])
                    rest = _Block(b.steps[:k] + b.steps[k + 1:], b.rank, b.keys[:k] + b.keys[k + 1:])
                    blocks[at:at + 1] = [x for x in (rest, alone) if x.steps] if k else [alone] + (
                        [rest] if rest.steps else [])
                    break
        self._ordered = True
        return True

    def _order(self, blocks: list[_Block]) -> list[PlanStep]:
        ranked = [b for b in blocks if b.rank is not None]
        if ranked or self._ordered:
            keys = [k for b in blocks for k in b.keys]
            repeated = sorted({k for k in keys if keys.count(k) > 1})
            if repeated:
                names = ", ".join(f"{a.replace('_', ' ')} {n}" for a, n in repeated)
                raise refuse("conflict", f"{names}: one step given two places in the order; say each step once, "
                                         f"in the order wanted")
        if not ranked:
            return [s for b in blocks for s in b.steps]
        n = len(blocks)
        slots: list[_Block | None] = [None] * n
        for b in ranked:
            assert b.rank is not None
            at = n - 1 if b.rank == LAST else b.rank - 1
            if at >= n:
                raise refuse("conflict", f"step {b.rank} of {n}: there are not that many steps")
            if slots[at] is not None:
                word = "last" if b.rank == LAST else _ordinal(b.rank)
                raise refuse("conflict", f"two steps are said to come {word}; say the order once")
            slots[at] = b
        rest = iter(b for b in blocks if b.rank is None)
        return [s for b in (slot or next(rest) for slot in slots) for s in b.steps]

    # --- one clause -------------------------------------------------------------------------------
    def _parse(self, tokens: list[Token], previous: _Parsed | None, clause: _Clause) -> _Parsed | None:
        tokens = list(tokens)
        ranks: list[tuple[int, int]] = []  # (position, rank)
        i = 0
        out: list[Token] = []
        while i < len(tokens):
            t = tokens[i]
            start = next((p for p in START_PHRASES if _at(tokens, i, p)), None)
            end = next((p for p in END_PHRASES if _at(tokens, i, p)), None)
            if start or end:
                ranks.append((len(out), 1 if start else LAST))
                i += len(start or end or ())
                continue
            if isinstance(t, str) and (t in ORDINALS or t in LAST_WORDS):
                ranks.append((len(out), ORDINALS.get(t, LAST)))
                i += 1
                continue
            out.append(t)
            i += 1
        tokens = [t for t in out]
        if not tokens:
            if ranks:
                raise refuse("not_understood", f"{clause.said!r}: an order word with no step")
            return None
        if previous is not None and all(isinstance(t, Height) or t == "and" for t in tokens):
            previous.set_height(next(t for t in tokens if isinstance(t, Height)))  # "..., at waist height"
            return None
        verb_at, verb = self._verb(tokens)
        for (a, b) in MULTI_PREPOSITIONS:
            tokens = self._replace(tokens, a, (b,))
        if verb is not None and verb.word in ("go", "come") and verb_at > 0 and verb_at == len(tokens) - 1 \
                and all(isinstance(t, Ref) or t == "and" for t in tokens[:verb_at]):
            verb, tokens = None, tokens[:verb_at]  # "Blue goes first": the order of a bare list
        if verb is None:
            return self._verbless(tokens, ranks, previous, clause)
        lead = [t for t in tokens[:verb_at] if t not in ("and", "go", "come")]
        rest = tokens[verb_at + 1:]
        if lead and verb.participle and verb.action == "deliver_to" and all(
                isinstance(t, str) and not _known_word(t) or t in ARTICLES for t in lead):
            rest, lead = lead + rest, []  # "the cup brought to Blue": the item before the verb
        if lead:
            raise self._not_understood(lead[0], tokens)
        if rest and isinstance(rest[0], Verb):  # "go deliver", "come pick up"
            if verb.action == "go_to":
                verb, rest = rest[0], rest[1:]
        parsed = self._step(verb, rest, previous)
        parsed.attach_ranks(ranks, verb_at, tokens)
        return parsed

    def _verb(self, tokens: list[Token]) -> tuple[int, Verb | None]:
        for i, t in enumerate(tokens):
            if not isinstance(t, str):
                continue
            phrase = next((p for p in _VERB_PHRASES if _at(tokens, i, p)), None)
            if phrase is not None and len(phrase) > 1:
                word = " ".join(phrase)
                tokens[i:i + len(phrase)] = [Verb(VERBS[word], word, word)]
                return i, self._verb_after(tokens, i)
            base = lemma(t)
            if base in VERBS:
                tokens[i] = Verb(VERBS[base], base, t)
                return i, self._verb_after(tokens, i)
        return 0, None

    def _verb_after(self, tokens: list[Token], i: int) -> Verb:
        verb = tokens[i]
        assert isinstance(verb, Verb)
        if verb.word in ("go", "come") and i + 1 < len(tokens) and isinstance(tokens[i + 1], str):
            j = i + 1
            while j < len(tokens) and tokens[j] in ("and",):
                j += 1
            if j < len(tokens) and isinstance(tokens[j], str) and lemma(str(tokens[j])) in VERBS \
                    and lemma(str(tokens[j])) not in ("go", "come"):
                base = lemma(str(tokens[j]))
                phrase = next((p for p in _VERB_PHRASES if _at(tokens, j, p) and len(p) > 1), None)
                word = " ".join(phrase) if phrase else base
                tokens[i:j + len(phrase or (base,))] = [Verb(VERBS[word], word)]
                verb = tokens[i]
                assert isinstance(verb, Verb)
        return verb

    def _verbless(self, tokens: list[Token], ranks: list[tuple[int, int]], previous: _Parsed | None,
                  clause: _Clause) -> _Parsed:
        names = [t for t in tokens if isinstance(t, Ref)]
        if previous is not None and previous.action in ("deliver_to", "go_to", "pick_up_from"):
            verb = Verb(previous.action, previous.verb.word if previous.verb else "deliver")
            parsed = self._step(verb, tokens, previous, inherit_item=previous.item, inherited=True)
            parsed.attach_ranks(ranks, -1, tokens)
            return parsed
        if previous is not None:
            raise refuse("unknown_action", f"{_said(tokens)!r} after {previous.verb.word if previous.verb else 'it'!r}"
                                           f": say what to do there (a list continues a delivery, a pick-up or a "
                                           f"go-to, not a {previous.action})")
        for t in tokens:
            if isinstance(t, Ref) or t in ("and", "to", "the"):
                continue
            if isinstance(t, Height) and previous is not None and previous.verb is not None:
                continue
            if isinstance(t, str) and previous is not None and previous.action is not None \
                    and t in TARGET_PREPOSITIONS[previous.action]:
                continue
            raise self._not_understood(t, tokens)
        if not names:
            raise self._not_understood(tokens[0], tokens)
        if previous is not None and previous.action in ("deliver_to", "go_to", "pick_up_from"):
            verb = Verb(previous.action, previous.verb.word if previous.verb else "deliver")
            parsed = self._step(verb, tokens, previous, inherit_item=previous.item, inherited=True)
        else:
            people = self.scene.names("person")
            for n in names:
                entity = self._resolve(n, ("person", "place", "object"))
                if any(e.kind != "person" for e in entity):
                    raise refuse("unknown_action", f"{n.text!r} with no action: say what to do there (\"go to "
                                                   f"{entity[0].name}\", \"pick up from ...\"); a bare list is a "
                                                   f"delivery to people ({', '.join(people)})")
            parsed = self._step(Verb("deliver_to", "deliver"), tokens, previous, inherited=True)
        parsed.attach_ranks(ranks, -1, tokens)
        return parsed

    def _step(self, verb: Verb, rest: list[Token], previous: _Parsed | None, inherit_item: str | None = None,
              inherited: bool = False) -> _Parsed:
        action: Action = verb.action
        events = [t for t in rest if isinstance(t, Event)]
        durations = [t for t in rest if isinstance(t, Duration)]
        heights = [t for t in rest if isinstance(t, Height)]
        if len(heights) > 1:
            raise refuse("conflict", f"two heights ({', '.join(h.said for h in heights)}) for one step; say one")
        if len(events) + len(durations) > 1:
            raise refuse("conflict", "a step with two ends (two events, or an event and a time); say one")
        if verb.word == "take":
            has_from = "from" in rest or "off" in rest and any(isinstance(t, Ref) for t in rest)
            has_to = any(t in ("to", "for") for t in rest) or (rest and isinstance(rest[0], Ref))
            if has_from and not has_to:
                action = "pick_up_from"
            elif not has_to:
                raise refuse("unknown_action", f"take{' ' + _said(rest) if rest else ''}: take to whom, or from "
                                               f"where? say \"take the cup to Red\" or \"take the cup from the "
                                               f"table\"")
        if action == "deliver_to" and (events or durations) and not inherited:
            action = "hold_at_height"
        parsed = _Parsed(self, verb, action, rest, inherited=inherited)
        item_words, refs = self._roles(action, rest, verb, inherited)
        item = _item(item_words)
        if item is None and inherit_item is not None:
            item = inherit_item
        if item is not None:
            self._last_item = item
        parsed.item = item
        height = heights[0] if heights else None
        end_event = event_name(self._event_text(events[0])) if events else None
        end_time = durations[0].seconds if durations else None
        steps: list[PlanStep] = []
        if action == "deliver_to":
            if not refs:
                people = ", ".join(self.scene.names("person"))
                raise refuse("incomplete", f"{verb.word} to whom? name a person: {people}")
            if end_event or end_time:
                raise refuse("not_understood", "an end (until/for) on a step that continues a list; say the hold "
                                               "as its own step: \"then hold it there until ...\"")
            for ref in refs:
                for e in self._resolve(ref, ("person",)):
                    steps.append(DeliverTo(e.name, None if height is None else height.at(e), item))
        elif action == "pick_up_from":
            if end_event or end_time:
                raise refuse("not_understood", "a pick-up does not wait for an event or a time; say \"then hold ...\"")
            if refs:
                for ref in refs:
                    for e in self._resolve(ref, ("place", "object")):
                        steps.append(PickUpFrom(e.name, None if height is None else height.at(e), item))
            else:
                place, item2 = self._place_or_item(item)
                steps.append(PickUpFrom(place.name, None if height is None else height.at(place), item2))
        elif action == "go_to":
            if height is not None or end_event or end_time:
                raise refuse("not_understood", f"{verb.word}: going somewhere moves the base only; a height or an "
                                               f"end needs a hold (\"hold at 1 m at Red until ...\")")
            if not refs:
                raise refuse("incomplete", f"{verb.word} where? name a person, place or object")
            for ref in refs:
                for e in self._resolve(ref, ("person", "place", "object")):
                    steps.append(GoTo(e.name))
        elif action == "hold_at_height":
            entity = self._one_place(refs, previous, verb)
            parsed.open_hold = end_event is None and end_time is None
            z = entity.height if height is None else height.at(entity)
            before = previous.steps[-1] if previous is not None and previous.steps else None
            if height is None and not refs and isinstance(before, DeliverTo | PickUpFrom | HoldAtHeight) \
                    and before.height_m is not None:
                z = before.height_m  # "hold it there": where the end effector is
            steps.append(HoldAtHeight(entity.name, z, end_event, end_time))
            parsed.hold_height_given = height is not None
        else:  # wait
            if height is not None:
                raise refuse("not_understood", "a wait keeps the previous step's place and height; say the height "
                                               "there")
            if refs:
                entity = self._one_place(refs, None, verb)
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
                entity = self.scene.entity(target)
                z = before.height_m if before.height_m is not None else entity.height
                steps.append(HoldAtHeight(entity.name, z, None, end_time))
            else:
                assert end_event is not None
                if previous is not None and previous.open_hold and not refs:
                    previous.close_hold(end_event)
                    parsed.merged = True
                else:
                    steps.append(WaitForEvent(end_event))
        parsed.steps = steps
        return parsed

    def _event_text(self, event: Event) -> str:
        words = [self._last_item if w in ("it", "this", "that", "them") and self._last_item else w
                 for w in event.words]
        return " ".join(words)

    def _roles(self, action: Action, rest: list[Token], verb: Verb, inherited: bool = False
               ) -> tuple[list[str], list[Ref]]:
        """The item words right after the verb, and the references of the step (after their prepositions,
        or right after the verb); a word with no place in the step is not understood."""
        preps = TARGET_PREPOSITIONS[action]
        refs: list[Ref] = []
        item: list[str] = []
        tokens = [t for t in rest if not isinstance(t, Event | Duration | Height)]
        i = 0
        expecting_direct = False
        bad = next((t for t in tokens if isinstance(t, str) and t in NEVER_ITEMS), None)
        if bad is not None:
            raise self._never(str(bad))
        # a direct object: "give Blue the cup", "visit Blue", "serve Yellow"
        direct = False
        if i < len(tokens) and isinstance(tokens[i], Ref):
            refs.append(tokens[i])  # type: ignore[arg-type]
            direct = True
            i += 1
            if action == "deliver_to" and i < len(tokens) and tokens[i] == "with":
                i += 1

        elif i < len(tokens) and tokens[i] in PRONOUNS and action in ("go_to",):
            raise self._pronoun(str(tokens[i]), action)
        elif action == "go_to" and i < len(tokens) and isinstance(tokens[i], str) and not _known_word(str(tokens[i])):
            expecting_direct = True

        # the item: plain words up to a preposition of the step or a name; after a name, only what starts like
        # one ("give Blue the cup", not "Red again")
        item_here = i < len(tokens) and (not (direct or inherited) or tokens[i] in ARTICLES
                                         or _number(tokens[i]) is not None or tokens[i] in PRONOUNS)
        if action in ("deliver_to", "pick_up_from", "hold_at_height") and item_here:
            while i < len(tokens):
                t = tokens[i]
                if isinstance(t, Ref):
                    if not refs or action != "deliver_to":
                        raise refuse("unknown_action", f"{t.text!r} after {_said(item) or verb.word!r}: it is not "
                                                       f"clear what to do with {t.text}; say \"{verb.word} ... to "
                                                       f"{t.text}\"")
                    break
                if not isinstance(t, str) or t == "and":
                    break
                if t in preps and self._ref_follows(tokens, i + 1):
                    break
                if t in PLACE_PRONOUNS:
                    break
                if t in _ALL_PREPOSITIONS and not item and t not in ("of",):
                    break
                if _is_verb_start(tokens, i) and t not in ("present",):
                    raise self._not_understood(t, tokens)
                item.append(t)
                i += 1
        # the references: preposition + name, "and" between them, particles
        prepositions: set[str] = set()
        expecting = action == "go_to" and expecting_direct
        while i < len(tokens):
            t = tokens[i]
            if isinstance(t, Ref):
                refs.append(t)
                expecting = False
                i += 1
                continue
            if t in PARTICLES or t in ("the", "and") or (t in preps):
                expecting = expecting or t in preps or (t == "and" and bool(refs))
                if t in preps:
                    prepositions.add(str(t))
                i += 1
                if t in preps and i >= len(tokens):
                    raise refuse("incomplete", f"cannot plan {self.text!r}: it ends too early (after {t!r}); say "
                                               f"who or where")
                continue
            if t in PLACE_PRONOUNS and action in ("hold_at_height", "wait_for_event"):
                i += 1
                continue
            if isinstance(t, str) and (t in PRONOUNS or t in PLACE_PRONOUNS) and expecting:
                raise self._pronoun(t, action)
            if isinstance(t, str) and expecting:
                j = i
                while j < len(tokens) and isinstance(tokens[j], str) and tokens[j] not in ("and",) \
                        and tokens[j] not in preps:
                    j += 1
                refs.append(Ref(" ".join(str(x) for x in tokens[i:j]), known=False))
                i = j
                expecting = False
                continue
            raise self._not_understood(t, tokens)
        if (direct and prepositions and action in ("deliver_to", "go_to")) or (
                len(prepositions) > 1 and action != "hold_at_height"):
            names = " ... ".join(r.text for r in refs)
            raise refuse("ambiguous", f"{verb.word} {names}: the names have different roles there (which is the "
                                      f"person or the place of the step?); say one per step: \"{verb.word} to "
                                      f"{refs[-1].text}\"")
        return item, refs

    def _ref_follows(self, tokens: Sequence[Token], i: int) -> bool:
        while i < len(tokens) and tokens[i] in ("the", "a", "an"):
            i += 1
        if i >= len(tokens):
            return True
        t = tokens[i]
        return isinstance(t, Ref) or (isinstance(t, str) and (t in PRONOUNS or t in PLACE_PRONOUNS
                                                               or not _known_word(t)))

    def _pronoun(self, word: str, action: Action) -> InstructionError:
        kinds = ("person",) if action == "deliver_to" else ("person", "place", "object")
        fitting = [e.name for e in self.scene if e.kind in kinds]
        return refuse("ambiguous", f"{word!r} is ambiguous: it does not say which; name one of {', '.join(fitting)}")

    def _resolve(self, ref: Ref, kinds: tuple[str, ...]) -> list[SceneEntity]:
        if ref.everyone:
            people = self.scene.of_kind("person")
            if "person" not in kinds or not people:
                raise refuse("unknown_action", f"{ref.text!r} names people, and this step needs a "
                                               f"{' or '.join(kinds)}")
            return people
        if ref.text in PRONOUNS:
            raise self._pronoun(ref.text, "deliver_to" if kinds == ("person",) else "go_to")
        return [self.scene.lookup(ref.text, kinds)]  # type: ignore[arg-type]

    def _one_place(self, refs: list[Ref], previous: _Parsed | None, verb: Verb) -> SceneEntity:
        if len(refs) > 1:
            raise refuse("conflict", f"{verb.word} at {', '.join(r.text for r in refs)}: a hold names one place")
        if refs:
            return self._resolve(refs[0], ("person", "place", "object"))[0]
        before = previous.steps[-1] if previous is not None and previous.steps else None
        if isinstance(before, DeliverTo):
            return self.scene.entity(before.person)
        if isinstance(before, PickUpFrom):
            return self.scene.entity(before.place)
        if isinstance(before, GoTo | HoldAtHeight):
            return self.scene.entity(before.target)
        raise refuse("incomplete", f"{verb.word} where? a hold needs a place: \"hold at 1.2 m at Red ...\" (or "
                                   f"after a step that goes there)")

    def _place_or_item(self, phrase: str | None) -> tuple[SceneEntity, str | None]:
        """A pick-up without "from": the phrase names the place if it can, else it is the item and the place is
        the scene's only place."""
        if phrase is not None:
            try:
                return self.scene.lookup(phrase, ("place", "object")), None
            except InstructionError:
                pass
        places = self.scene.of_kind("place")
        if len(places) != 1:
            raise refuse("incomplete", f"pick up{' ' + phrase if phrase else ''} from where? the scene has "
                                       f"{len(places)} places ({', '.join(p.name for p in places)}); say \"from ...\"")
        return places[0], phrase

    def _never(self, word: str) -> InstructionError:
        return refuse("not_understood", f"cannot plan {self.text!r}: {word!r} is not planned (alternatives, "
                                        f"conditions, repeats of one step, vague heights and sides, the manner of "
                                        f"a move are not read); say each step, with its height in metres")

    def _not_understood(self, token: Token, tokens: Sequence[Token]) -> InstructionError:
        word = token.text if isinstance(token, Ref) else (token.word if isinstance(token, Verb) else str(token))
        if isinstance(token, Height | Duration | Event | Rounds):
            word = _said([token])
            return refuse("not_understood", f"cannot plan {self.text!r}: {word!r} does not fit that step")
        if word in NEVER_ITEMS:
            return self._never(word)
        has_name = any(isinstance(t, Ref) for t in tokens)
        close = sorted((edit_distance(word, v), v) for v in VERBS if " " not in v)
        hint = ""
        if len(word) >= 4 and close and close[0][0] <= 2 and word not in VERBS:
            hint = f"; did you mean {close[0][1]!r}?"
        if has_name and tokens and tokens[0] is token:
            return refuse("unknown_action", f"cannot plan {self.text!r}: {word!r} is not understood: it is not an "
                                            f"action I know (deliver/bring/give/carry, pick up/fetch, go/visit, "
                                            f"hold/keep, wait){hint}")
        return refuse("unknown_action" if has_name else "not_understood",
                      f"cannot plan {self.text!r}: {word!r} is not understood there{hint}")


# --------------------------------------------------------------------------------------------------
@dataclass(eq=False)
class _Parsed:
    """One clause read: its verb (None: inherited), action, steps and where its ranks go."""

    reader: Reader
    verb: Verb | None
    action: Action | None
    tokens: list[Token]
    steps: list[PlanStep] = field(default_factory=list)
    item: str | None = None
    ranks: list[int | None] = field(default_factory=list)
    clause_rank: int | None = None
    ranked: bool = False
    has_more: bool = False
    open_hold: bool = False
    hold_height_given: bool = False
    merged: bool = False
    inherited: bool = False

    def attach_ranks(self, ranks: list[tuple[int, int]], verb_at: int, tokens: list[Token]) -> None:
        """Ranks said next to a name go to its step; others (before the verb) to the whole clause."""
        self.ranks = [None] * len(self.steps)
        self.ranked = bool(ranks)
        names = [k for k, t in enumerate(tokens) if isinstance(t, Ref)]
        for position, rank in ranks:
            near = [k for k in names if k == position - 1] or [k for k in names if k == position]
            if near and len(self.steps) > 1 and len(names) == len(self.steps):
                self.ranks[names.index(near[0])] = rank
            else:
                if self.clause_rank is not None:
                    raise refuse("conflict", "two order words for one step; say the order once")
                self.clause_rank = rank
        self.has_more = False

    def set_height(self, height: Height) -> None:
        """A height said after the step, on its own: it is the height of the step's hand-overs."""
        steps: list[PlanStep] = []
        for step in self.steps:
            scene = self.reader.scene
            if isinstance(step, DeliverTo) and step.height_m is None:
                steps.append(DeliverTo(step.person, height.at(scene.entity(step.person)), step.item))
            elif isinstance(step, PickUpFrom) and step.height_m is None:
                steps.append(PickUpFrom(step.place, height.at(scene.entity(step.place)), step.item))
            elif isinstance(step, HoldAtHeight) and not self.hold_height_given:
                steps.append(HoldAtHeight(step.target, height.at(scene.entity(step.target)), step.until_event,
                                          step.duration_s))
            else:
                raise refuse("conflict" if isinstance(step, DeliverTo | PickUpFrom | HoldAtHeight) else
                             "not_understood", f"{height.said}: the step before it has a height already, or none")
        self.steps = steps
        if self.action == "hold_at_height":
            self.hold_height_given = True

    def close_hold(self, event: str) -> None:
        step = self.steps[-1]
        assert isinstance(step, HoldAtHeight)
        self.steps[-1] = HoldAtHeight(step.target, step.height_m, event, None)
        self.open_hold = False

    def blocks(self, clause_rank: int | None) -> list[_Block]:
        if self.merged or not self.steps:
            return []
        if self.open_hold:
            hold = self.steps[-1]
            assert isinstance(hold, HoldAtHeight)
            raise refuse("incomplete", f"a hold at {hold.target} needs an end: \"until <event>\" or \"for <n> "
                                       f"seconds\"")
        rank = self.clause_rank if self.clause_rank is not None else clause_rank
        if any(r is not None for r in self.ranks):
            return [_Block([s], r, [_key(s)]) for s, r in zip(self.steps, self.ranks, strict=True)]
        return [_Block(list(self.steps), rank, [_key(s) for s in self.steps])]


def _key(step: PlanStep) -> tuple[str, str]:
    if isinstance(step, DeliverTo):
        return (step.action, step.person)
    if isinstance(step, PickUpFrom):
        return (step.action, step.place)
    if isinstance(step, GoTo | HoldAtHeight):
        return (step.action, step.target)
    return (step.action, step.event)


def _item(words: list[str]) -> str | None:
    kept = [w for w in words if w not in PARTICLES]
    while kept and kept[0] in ARTICLES:
        kept = kept[1:]
    if not kept or all(w in PRONOUNS for w in kept):
        return None
    return " ".join(kept)


def _said(tokens: Sequence[Token]) -> str:
    parts = []
    for t in tokens:
        if isinstance(t, Height | Rounds):
            parts.append(t.said)
        elif isinstance(t, Duration):
            parts.append(f"for {t.seconds:g} s")
        elif isinstance(t, Event):
            parts.append("until " + " ".join(t.words))
        elif isinstance(t, Ref):
            parts.append(t.text)
        elif isinstance(t, Verb):
            parts.append(t.word)
        else:
            parts.append(str(t))
    return " ".join(parts)


def _ordinal(rank: int) -> str:
    return next((w for w, r in ORDINALS.items() if r == rank), f"#{rank}")


def _known_word(word: str) -> bool:
    """A word of the lexicon (never read as a misspelt name)."""
    return (lemma(word) in VERBS or word in PARTICLES or word in ARTICLES or word in PRONOUNS
            or word in PLACE_PRONOUNS or word in ORDINALS or word in LAST_WORDS or word in _ALL_PREPOSITIONS
            or word in METRES or word in SECONDS or word in NUMBER_WORDS or word in ROUND_NOUNS
            or word in ROUND_ADVERBS or word in BODY_HEIGHTS_M or word in EVERYONE or word in PEOPLE_WORDS
            or word in ("and", "then", "next", "until", "till", "before", "after", "that"))


# --------------------------------------------------------------------------------------------------
class GrammarBackend:
    """The deterministic backend: :class:`Reader`, then :func:`validate_plan` (the same checks as a language
    model's answer)."""

    name = "grammar"

    def plan(self, text: str, scene: Scene) -> InstructionPlan:
        return Reader(text, scene).plan()
