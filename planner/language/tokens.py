"""The embedded reader's words and tokens (events, durations, heights, rounds, verbs, references, relations)
and the small readings of words it shares (:mod:`planner.language.grammar`)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from planner.language.errors import InstructionError
from planner.language.lexicon import (
    ARTICLES,
    BODY_HEIGHTS_M,
    EVERYONE,
    IRREGULAR,
    LAST_WORDS,
    METRES,
    NUMBER_WORDS,
    ORDINALS,
    PARTICLES,
    PEOPLE_WORDS,
    PLACE_PRONOUNS,
    PRONOUNS,
    ROUND_ADVERBS,
    ROUND_NOUNS,
    SECONDS,
    TARGET_PREPOSITIONS,
    VERBS,
    Action,
)
from planner.language.plan import (
    DeliverTo,
    GoTo,
    HoldAtHeight,
    PickUpFrom,
    PlanStep,
)
from planner.language.scene import SceneEntity

MAX_NAME_WORDS = 3
PARTICIPLES = frozenset({"brought", "taken", "given", "held", "kept", "got", "gotten", "driven", "gone"})
LAST = 1000
"""The rank of a step said to come last."""
VERB_PHRASES = sorted((tuple(v.split()) for v in VERBS), key=lambda p: -len(p))
ALL_PREPOSITIONS = frozenset().union(*TARGET_PREPOSITIONS.values())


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


def at_phrase(words: Sequence[Token], i: int, phrase: Sequence[str]) -> bool:
    return all(i + k < len(words) and words[i + k] == w for k, w in enumerate(phrase))


def number_value(word: Token | None) -> float | None:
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


def is_verb_start(words: Sequence[Token], i: int) -> bool:
    w = words[i] if i < len(words) else None
    return isinstance(w, str) and (lemma(w) in VERBS or any(at_phrase(words, i, p) for p in VERB_PHRASES))


def replace_phrase(words: list[Token], phrase: Sequence[str], by: Sequence[Token]) -> list[Token]:
    out: list[Token] = []
    i = 0
    while i < len(words):
        if at_phrase(words, i, phrase):
            out.extend(by)
            i += len(phrase)
        else:
            out.append(words[i])
            i += 1
    return out

def find_verb(tokens: list[Token]) -> tuple[int, Verb | None]:
    for i, t in enumerate(tokens):
        if not isinstance(t, str):
            continue
        phrase = next((p for p in VERB_PHRASES if at_phrase(tokens, i, p)), None)
        if phrase is not None and len(phrase) > 1:
            word = " ".join(phrase)
            tokens[i:i + len(phrase)] = [Verb(VERBS[word], word, word)]
            return i, _verb_after(tokens, i)
        base = lemma(t)
        if base in VERBS:
            tokens[i] = Verb(VERBS[base], base, t)
            return i, _verb_after(tokens, i)
    return 0, None

def _verb_after(tokens: list[Token], i: int) -> Verb:
    verb = tokens[i]
    assert isinstance(verb, Verb)
    if verb.word in ("go", "come") and i + 1 < len(tokens) and isinstance(tokens[i + 1], str):
        j = i + 1
        while j < len(tokens) and tokens[j] in ("and",):
            j += 1
        if j < len(tokens) and isinstance(tokens[j], str) and lemma(str(tokens[j])) in VERBS \
                and lemma(str(tokens[j])) not in ("go", "come"):
            base = lemma(str(tokens[j]))
            phrase = next((p for p in VERB_PHRASES if at_phrase(tokens, j, p) and len(p) > 1), None)
            word = " ".join(phrase) if phrase else base
            tokens[i:j + len(phrase or (base,))] = [Verb(VERBS[word], word)]
            verb = tokens[i]
            assert isinstance(verb, Verb)
    return verb

def ref_follows(tokens: Sequence[Token], i: int) -> bool:
    while i < len(tokens) and tokens[i] in ("the", "a", "an"):
        i += 1
    if i >= len(tokens):
        return True
    t = tokens[i]
    return isinstance(t, Ref) or (isinstance(t, str) and (t in PRONOUNS or t in PLACE_PRONOUNS
                                                           or not known_word(t)))

def step_key(step: PlanStep) -> tuple[str, str]:
    if isinstance(step, DeliverTo):
        return (step.action, step.person)
    if isinstance(step, PickUpFrom):
        return (step.action, step.place)
    if isinstance(step, GoTo | HoldAtHeight):
        return (step.action, step.target)
    return (step.action, step.event)


def item_of(words: list[str]) -> str | None:
    kept = [w for w in words if w not in PARTICLES]
    while kept and kept[0] in ARTICLES:
        kept = kept[1:]
    if not kept or all(w in PRONOUNS for w in kept):
        return None
    return " ".join(kept)


def said_of(tokens: Sequence[Token]) -> str:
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


def ordinal_word(rank: int) -> str:
    return next((w for w, r in ORDINALS.items() if r == rank), f"#{rank}")


def known_word(word: str) -> bool:
    """A word of the lexicon (never read as a misspelt name)."""
    return (lemma(word) in VERBS or word in PARTICLES or word in ARTICLES or word in PRONOUNS
            or word in PLACE_PRONOUNS or word in ORDINALS or word in LAST_WORDS or word in ALL_PREPOSITIONS
            or word in METRES or word in SECONDS or word in NUMBER_WORDS or word in ROUND_NOUNS
            or word in ROUND_ADVERBS or word in BODY_HEIGHTS_M or word in EVERYONE or word in PEOPLE_WORDS
            or word in ("and", "then", "next", "until", "till", "before", "after", "that"))
