"""The embedded reader's clauses (the instruction cut at its separators and sequence words), the blocks of
steps read from them and their order (ranks, backwards cues)."""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.language.lexicon import (
    BEFORE_THAT,
    LAST_WORDS,
    ORDINALS,
    SEQUENCE_PHRASES,
    Action,
)
from planner.language.plan import (
    DeliverTo,
    HoldAtHeight,
    PickUpFrom,
    PlanStep,
)
from planner.language.scene import Scene
from planner.language.tokens import (
    LAST,
    Height,
    Ref,
    Relation,
    Token,
    Verb,
    at_phrase,
    is_verb_start,
    ordinal_word,
    refuse,
    said_of,
    step_key,
)


@dataclass
class Clause:
    tokens: list[Token]
    said: str
    rank: int | None = None
    before_previous: bool = False
    after_next: bool = False
    but: bool = False


@dataclass
class Block:
    """Steps said together, placed in the order as a unit."""

    steps: list[PlanStep]
    rank: int | None = None
    keys: list[tuple[str, str]] = field(default_factory=list)


def read_clauses(words: list[Token]) -> list[Clause]:
    clauses: list[Clause] = []
    current: list[Token] = []
    flags: dict[str, object] = {}

    def close() -> None:  # order words alone ("before that, ...", "First, Blue") go with the next step
        nonlocal current, flags
        if len(current) == 1 and isinstance(current[0], str) and (current[0] in ORDINALS
                                                                 or current[0] in LAST_WORDS):
            flags["rank"] = ORDINALS.get(current[0], LAST)
            current = []
        if current:
            clauses.append(_clause(current, flags))
            current, flags = [], {}

    i = 0
    while i < len(words):
        w = words[i]
        if w == ",":
            close()
            i += 1
            continue
        phrase = next((p for p in SEQUENCE_PHRASES if at_phrase(words, i, p)), None)
        if phrase is not None and not at_phrase(words, i, ("next", "to")):
            close()
            if phrase == ("but",):
                flags["but"] = True
            if phrase[-1] in ("finally", "lastly", "last"):
                flags["rank"] = LAST
            i += len(phrase)
            continue
        if w == "and" and i + 1 < len(words) and (is_verb_start(words, i + 1) or words[i + 1] in ORDINALS
                                                  or words[i + 1] in LAST_WORDS):
            close()
            i += 1
            continue
        before_that = next((p for p in BEFORE_THAT if at_phrase(words, i, p)), None)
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

def _clause(tokens: list[Token], flags: dict[str, object]) -> Clause:
    tokens = [t for t in tokens if t not in ("and",)] if all(t == "and" for t in tokens) else tokens
    while tokens and tokens[0] == "and":
        tokens = tokens[1:]
    rank = flags.get("rank")
    return Clause(tokens, said_of(tokens), rank if isinstance(rank, int) else None,
                   bool(flags.get("before_previous")), bool(flags.get("after_next")), bool(flags.get("but")))

def split_relation(tokens: list[Token]) -> list[tuple[bool, list[Token]]]:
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

def is_constraint(parts: list[tuple[bool, Parsed]], blocks: list[Block]) -> bool:
    """"..., but Blue first": a step with no verb that only ranks a name said before."""
    if len(parts) != 1:
        return False
    parsed = parts[0][1]
    if not parsed.inherited or not parsed.ranked or parsed.has_more:
        return False
    said = [k for b in blocks for k in b.keys]
    keys = [k for s in parsed.steps for k in [step_key(s)]]
    if not keys or not all(said.count(k) == 1 for k in keys):
        return False
    for step, own in zip(parsed.steps, parsed.ranks, strict=True):
        rank = own if own is not None else parsed.clause_rank
        key = step_key(step)
        for b in list(blocks):
            if key in b.keys:
                k = b.keys.index(key)
                at = blocks.index(b)
                alone = Block([b.steps[k]], rank, [key])
                rest = Block(b.steps[:k] + b.steps[k + 1:], b.rank, b.keys[:k] + b.keys[k + 1:])
                blocks[at:at + 1] = [x for x in (rest, alone) if x.steps] if k else [alone] + (
                    [rest] if rest.steps else [])
                break
    return True

def order_blocks(blocks: list[Block], ordered: bool) -> list[PlanStep]:
    ranked = [b for b in blocks if b.rank is not None]
    if ranked or ordered:
        keys = [k for b in blocks for k in b.keys]
        repeated = sorted({k for k in keys if keys.count(k) > 1})
        if repeated:
            names = ", ".join(f"{a.replace('_', ' ')} {n}" for a, n in repeated)
            raise refuse("conflict", f"{names}: one step given two places in the order; say each step once, "
                                     f"in the order wanted")
    if not ranked:
        return [s for b in blocks for s in b.steps]
    n = len(blocks)
    slots: list[Block | None] = [None] * n
    for b in ranked:
        assert b.rank is not None
        at = n - 1 if b.rank == LAST else b.rank - 1
        if at >= n:
            raise refuse("conflict", f"step {b.rank} of {n}: there are not that many steps")
        if slots[at] is not None:
            word = "last" if b.rank == LAST else ordinal_word(b.rank)
            raise refuse("conflict", f"two steps are said to come {word}; say the order once")
        slots[at] = b
    rest = iter(b for b in blocks if b.rank is None)
    return [s for b in (slot or next(rest) for slot in slots) for s in b.steps]

@dataclass(eq=False)
class Parsed:
    """One clause read: its verb (None: inherited), action, steps and where its ranks go."""

    scene: Scene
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
            scene = self.scene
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

    def blocks(self, clause_rank: int | None) -> list[Block]:
        if self.merged or not self.steps:
            return []
        if self.open_hold:
            hold = self.steps[-1]
            assert isinstance(hold, HoldAtHeight)
            raise refuse("incomplete", f"a hold at {hold.target} needs an end: \"until <event>\" or \"for <n> "
                                       f"seconds\"")
        rank = self.clause_rank if self.clause_rank is not None else clause_rank
        if any(r is not None for r in self.ranks):
            return [Block([s], r, [step_key(s)]) for s, r in zip(self.steps, self.ranks, strict=True)]
        return [Block(list(self.steps), rank, [step_key(s) for s in self.steps])]
