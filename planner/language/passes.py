"""The embedded reader's passes over the whole instruction, in the order :meth:`Reader.plan` runs them: idioms,
negations (refused), events, durations, heights, fillers, rounds, and the scene's names as references."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from planner.language.errors import InstructionError
from planner.language.lexicon import (
    ALL_WORDS,
    APPROXIMATELY,
    ARTICLES,
    BODY_HEIGHTS_M,
    BODY_LEVEL_WORDS,
    EVERY_ROUND,
    EVERYONE,
    FILLER_PHRASES,
    METRES,
    NEGATIONS,
    NUMBER_WORDS,
    PEOPLE_WORDS,
    PLACE_PRONOUNS,
    ROUND_ADVERBS,
    ROUND_NOUNS,
    SECONDS,
    SEQUENCE_PHRASES,
    UNTIL,
    VERBS,
    WAIT_IDIOMS,
)
from planner.language.scene import TYPO_MIN_CHARS, Scene, normalize
from planner.language.tokens import (
    MAX_NAME_WORDS,
    Duration,
    Event,
    Height,
    Ref,
    Rounds,
    Token,
    at_phrase,
    known_word,
    lemma,
    number_value,
    refuse,
    replace_phrase,
)


def idioms(words: list[Token]) -> list[Token]:
    for phrase, meaning in WAIT_IDIOMS:
        words = replace_phrase(words, phrase, meaning)
    return words

def negation(words: list[Token]) -> None:
    for i in range(len(words)):
        for phrase in NEGATIONS:
            if at_phrase(words, i, phrase):
                said = " ".join(phrase)
                raise refuse("negation", f"{said!r}: a negation is not planned (what to leave out or avoid is "
                                         f"never guessed); say only what to do, e.g. \"deliver to Red, then "
                                         f"Yellow\"")

def events(words: list[Token]) -> list[Token]:
    """"until <event>" (and "wait for <event>") -> Event, up to the end of the step."""
    out: list[Token] = []
    i = 0
    while i < len(words):
        w = words[i]
        waiting = (w == "for" and out and isinstance(out[-1], str) and lemma(str(out[-1])) in
                   ("wait", "pause", "stay", "remain") or (w == "for" and len(out) > 1 and out[-1] in
                                                           PLACE_PRONOUNS and lemma(str(out[-2])) == "wait"))
        if w in UNTIL or (waiting and number_value(words[i + 1] if i + 1 < len(words) else None) is None):
            j = i + 1
            while j < len(words) and not _step_boundary(words, j):
                j += 1
            event = [str(x) for x in words[i + 1:j]]
            if any(x == "for" and k + 2 < len(event) + 1 and number_value(event[k + 1] if k + 1 < len(event) else "")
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

def _step_boundary(words: Sequence[Token], j: int) -> bool:
    w = words[j]
    if at_phrase(words, j, ("next", "to")):
        return False
    if w == "," or any(at_phrase(words, j, p) for p in SEQUENCE_PHRASES):
        return True
    return w == "and" and j + 1 < len(words) and isinstance(words[j + 1], str) and words[j + 1] in VERBS

def durations(words: list[Token]) -> list[Token]:
    out: list[Token] = []
    i = 0
    while i < len(words):
        value = number_value(words[i])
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

def heights(words: list[Token], references: Mapping[str, tuple[str, ...]]) -> list[Token]:
    out: list[Token] = []
    i = 0
    while i < len(words):
        w = words[i]
        value = number_value(w)
        unit = words[i + 1] if i + 1 < len(words) else None
        if value is not None and isinstance(unit, str) and unit in METRES:
            while out and out[-1] in ("at", "to", "of", "height", "a", "about", "around", "roughly",
                                      "approximately", "approx"):
                out.pop()
            said = f"{w} {unit}"
            i += 2
            if i < len(words) and words[i] == "high":
                i += 1
            if at_phrase(words, i, ("above", "the", "floor")):
                i += 3
            out.append(Height(value * METRES[unit], said))
            continue
        if isinstance(w, str) and i + 1 < len(words) and words[i + 1] in BODY_LEVEL_WORDS and number_value(w) is None \
                and w not in ARTICLES and _after_at(out, references):
            if w not in BODY_HEIGHTS_M:
                raise refuse("not_understood", f"{w} {words[i + 1]}: no documented height for {w!r} (known: "
                                               f"{', '.join(sorted(BODY_HEIGHTS_M))}); say it in metres: "
                                               f"\"at 1.2 m\"")
            if out and (out[-1] in ("his", "her", "their") or _is_reference(out[-1], references)):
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

def _after_at(before: list[Token], references: Mapping[str, tuple[str, ...]]) -> bool:
    """The words before a body part read "at [about] [the] [<name>'s / her]"."""
    k = len(before) - 1
    if k >= 0 and (before[k] in ("his", "her", "their") or _is_reference(before[k], references)):
        k -= 1
    while k >= 0 and (before[k] == "the" or before[k] in APPROXIMATELY):
        k -= 1
    return k >= 0 and before[k] in ("at", "to")

def _is_reference(word: Token, references: Mapping[str, tuple[str, ...]]) -> bool:
    return isinstance(word, str) and normalize(word) in references

def rounds(words: list[Token]) -> tuple[list[Token], int]:
    out: list[Token] = []
    found: list[Rounds] = []
    every = False
    i = 0
    while i < len(words):
        w = words[i]
        if any(at_phrase(words, i, p) for p in EVERY_ROUND):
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
        value = number_value(n)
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

def fillers(words: list[Token]) -> list[Token]:
    out: list[Token] = []
    i = 0
    while i < len(words):
        phrase = next((p for p in FILLER_PHRASES if at_phrase(words, i, p)), None)
        if phrase is not None:
            i += len(phrase)
            continue
        out.append(words[i])
        i += 1
    return out

def names(words: list[Token], scene: Scene, references: Mapping[str, tuple[str, ...]]) -> list[Token]:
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
        match = _longest_name(words, i, references)
        if match is not None:
            text, n = match
            follower = words[i + n] if i + n < len(words) else None
            if number_value(follower) is not None and not (isinstance(follower, str) and follower in NUMBER_WORDS
                                                      and i + n + 1 < len(words)
                                                      and words[i + n + 1] in ROUND_NOUNS):
                out.append(Ref(f"{text} {follower}", known=False))  # "chair 9": a number it does not have
                i += n + 1
                continue
            out.append(Ref(text))
            i += n
            continue
        typo = _typo(words, i, scene)
        if typo is not None:
            out.append(Ref(typo[0]))
            i += typo[1]
            continue
        out.append(w)
        i += 1
    return out

def _longest_name(words: Sequence[Token], i: int, references: Mapping[str, tuple[str, ...]]) -> tuple[str, int] | None:
    for n in range(MAX_NAME_WORDS, 0, -1):
        chunk = words[i:i + n]
        if len(chunk) == n and all(isinstance(c, str) and c != "," for c in chunk):
            text = " ".join(str(c) for c in chunk)
            if normalize(text) in references and not (n == 1 and text in ARTICLES):
                return text, n
    return None

def _typo(words: Sequence[Token], i: int, scene: Scene) -> tuple[str, int] | None:
    """A word (with the number after it) one edit from a name or alias: the entity it names, if one."""
    w = str(words[i])
    if len(w) < TYPO_MIN_CHARS - 1 or known_word(w):
        return None
    for n in (2, 1):
        chunk = words[i:i + n]
        if len(chunk) != n or not all(isinstance(c, str) and c != "," for c in chunk):
            continue
        text = " ".join(str(c) for c in chunk)
        if n == 2 and number_value(chunk[1]) is None:
            continue
        try:
            entity = scene.lookup(text)
        except InstructionError:
            continue
        return entity.name, n
    return None
