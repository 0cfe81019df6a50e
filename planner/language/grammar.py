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

from collections.abc import Sequence

from planner.language import passes
from planner.language.clauses import (
    Block,
    Clause,
    Parsed,
    is_constraint,
    order_blocks,
    read_clauses,
    split_relation,
)
from planner.language.errors import InstructionError
from planner.language.lexicon import (
    ARTICLES,
    END_PHRASES,
    LAST_WORDS,
    MULTI_PREPOSITIONS,
    NEVER_ITEMS,
    ORDINALS,
    PARTICLES,
    PLACE_PRONOUNS,
    PRONOUNS,
    START_PHRASES,
    TARGET_PREPOSITIONS,
    VERBS,
    Action,
)
from planner.language.plan import (
    InstructionPlan,
    event_name,
    validate_plan,
)
from planner.language.resolve import pronoun, resolve
from planner.language.scene import Scene, edit_distance
from planner.language.steps import BUILDERS, StepParts
from planner.language.tokens import (
    ALL_PREPOSITIONS,
    LAST,
    Duration,
    Event,
    Height,
    Ref,
    Rounds,
    Token,
    Verb,
    at_phrase,
    find_verb,
    is_verb_start,
    item_of,
    known_word,
    normalize_text,
    number_value,
    ref_follows,
    refuse,
    replace_phrase,
    said_of,
)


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
        words = passes.idioms(words)
        passes.negation(words)
        words = passes.events(words)
        words = passes.durations(words)
        words = passes.heights(words, self._references)
        words = passes.fillers(words)
        words, n_rounds = passes.rounds(words)
        if not any(w != "," for w in words):
            raise self._empty()
        words = passes.names(words, self.scene, self._references)
        clauses = read_clauses(words)
        blocks = self._blocks(clauses)
        steps = order_blocks(blocks, self._ordered)
        if not steps:
            raise self._empty()
        return validate_plan(InstructionPlan(tuple(steps), n_rounds).to_json(), self.scene)

    def _empty(self) -> InstructionError:
        return refuse("empty", "the instruction is empty: say what to do, e.g. \"deliver to Red, then Blue\"")


    # --- blocks -----------------------------------------------------------------------------------
    def _blocks(self, clauses: list[Clause]) -> list[Block]:
        """Each clause read into steps, in the order said, with their ranks; backwards cues applied."""
        blocks: list[Block] = []
        previous: Parsed | None = None
        pending_after: Block | None = None
        previous_block_count = 0
        read: list[tuple[Clause, list[tuple[bool, Parsed]]]] = []
        for clause in clauses:  # all clauses first: a later wait may close an earlier hold
            parsed_parts: list[tuple[bool, Parsed]] = []
            for before_rest, part in split_relation(clause.tokens):
                parsed = self._parse(part, previous, clause)
                if parsed is None:
                    continue
                parsed_parts.append((before_rest, parsed))
                previous = parsed
            if parsed_parts:
                read.append((clause, parsed_parts))
        for clause, parsed_parts in read:
            if is_constraint(parsed_parts, blocks):
                self._ordered = True
                continue
            if clause.but and all(p.inherited and not p.ranked for _, p in parsed_parts):
                raise refuse("ambiguous", f"'but {clause.said}': an exception or one more step? say each step, and "
                                          f"leave out what is not to be done")
            main = [p for b, p in parsed_parts if not b]
            subs = [p for b, p in parsed_parts if b]
            ordered = subs + main if subs else [p for _, p in parsed_parts]
            new_blocks: list[Block] = []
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

    # --- one clause -------------------------------------------------------------------------------
    def _parse(self, tokens: list[Token], previous: Parsed | None, clause: Clause) -> Parsed | None:
        tokens = list(tokens)
        ranks: list[tuple[int, int]] = []  # (position, rank)
        i = 0
        out: list[Token] = []
        while i < len(tokens):
            t = tokens[i]
            start = next((p for p in START_PHRASES if at_phrase(tokens, i, p)), None)
            end = next((p for p in END_PHRASES if at_phrase(tokens, i, p)), None)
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
        verb_at, verb = find_verb(tokens)
        for (a, b) in MULTI_PREPOSITIONS:
            tokens = replace_phrase(tokens, a, (b,))
        if verb is not None and verb.word in ("go", "come") and verb_at > 0 and verb_at == len(tokens) - 1 \
                and all(isinstance(t, Ref) or t == "and" for t in tokens[:verb_at]):
            verb, tokens = None, tokens[:verb_at]  # "Blue goes first": the order of a bare list
        if verb is None:
            return self._verbless(tokens, ranks, previous, clause)
        lead = [t for t in tokens[:verb_at] if t not in ("and", "go", "come")]
        rest = tokens[verb_at + 1:]
        if lead and verb.participle and verb.action == "deliver_to" and all(
                isinstance(t, str) and not known_word(t) or t in ARTICLES for t in lead):
            rest, lead = lead + rest, []  # "the cup brought to Blue": the item before the verb
        if lead:
            raise self._not_understood(lead[0], tokens)
        if rest and isinstance(rest[0], Verb):  # "go deliver", "come pick up"
            if verb.action == "go_to":
                verb, rest = rest[0], rest[1:]
        parsed = self._step(verb, rest, previous)
        parsed.attach_ranks(ranks, verb_at, tokens)
        return parsed

    def _verbless(self, tokens: list[Token], ranks: list[tuple[int, int]], previous: Parsed | None,
                  clause: Clause) -> Parsed:
        names = [t for t in tokens if isinstance(t, Ref)]
        if previous is not None and previous.action in ("deliver_to", "go_to", "pick_up_from"):
            verb = Verb(previous.action, previous.verb.word if previous.verb else "deliver")
            parsed = self._step(verb, tokens, previous, inherit_item=previous.item, inherited=True)
            parsed.attach_ranks(ranks, -1, tokens)
            return parsed
        if previous is not None:
            after = previous.verb.word if previous.verb else "it"
            raise refuse("unknown_action", f"{said_of(tokens)!r} after {after!r}: say what to do there (a list "
                                           f"continues a delivery, a pick-up or a go-to, not a {previous.action})")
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
                entity = resolve(self.scene, n, ("person", "place", "object"))
                if any(e.kind != "person" for e in entity):
                    raise refuse("unknown_action", f"{n.text!r} with no action: say what to do there (\"go to "
                                                   f"{entity[0].name}\", \"pick up from ...\"); a bare list is a "
                                                   f"delivery to people ({', '.join(people)})")
            parsed = self._step(Verb("deliver_to", "deliver"), tokens, previous, inherited=True)
        parsed.attach_ranks(ranks, -1, tokens)
        return parsed

    def _step(self, verb: Verb, rest: list[Token], previous: Parsed | None, inherit_item: str | None = None,
              inherited: bool = False) -> Parsed:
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
                raise refuse("unknown_action", f"take{' ' + said_of(rest) if rest else ''}: take to whom, or from "
                                               f"where? say \"take the cup to Red\" or \"take the cup from the "
                                               f"table\"")
        if action == "deliver_to" and (events or durations) and not inherited:
            action = "hold_at_height"
        parsed = Parsed(self.scene, verb, action, rest, inherited=inherited)
        item_words, refs = self._roles(action, rest, verb, inherited)
        item = item_of(item_words)
        if item is None and inherit_item is not None:
            item = inherit_item
        if item is not None:
            self._last_item = item
        parsed.item = item
        parts = StepParts(self.scene, verb, refs, heights[0] if heights else None, item,
                          event_name(self._event_text(events[0])) if events else None,
                          durations[0].seconds if durations else None, previous, parsed)
        parsed.steps = BUILDERS[action](parts)
        return parsed

    def _event_text(self, event: Event) -> str:
        words = [self._last_item if w in ("it", "this", "that", "them") and self._last_item else w
                 for w in event.words]
        return " ".join(words)

    def _roles(self, action: Action, rest: list[Token], verb: Verb, inherited: bool = False
               ) -> tuple[list[str], list[Ref]]:
        """The item words right after the verb, and the references of the step (after their prepositions,
        or right after the verb); a word with no place in the step is not understood."""
        refs: list[Ref] = []
        item: list[str] = []
        tokens: list[Token] = [t for t in rest if not isinstance(t, Event | Duration | Height)]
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
            raise pronoun(self.scene, str(tokens[i]), action)
        elif action == "go_to" and i < len(tokens) and isinstance(tokens[i], str) and not known_word(str(tokens[i])):
            expecting_direct = True

        # the item: plain words up to a preposition of the step or a name; after a name, only what starts like
        # one ("give Blue the cup", not "Red again")
        item_here = i < len(tokens) and (not (direct or inherited) or tokens[i] in ARTICLES
                                         or number_value(tokens[i]) is not None or tokens[i] in PRONOUNS)
        if action in ("deliver_to", "pick_up_from", "hold_at_height") and item_here:
            i = self._item_words(tokens, i, action, verb, refs, item)
        # the references: preposition + name, "and" between them, particles
        prepositions = self._step_references(tokens, i, action, refs, action == "go_to" and expecting_direct)
        if (direct and prepositions and action in ("deliver_to", "go_to")) or (
                len(prepositions) > 1 and action != "hold_at_height"):
            names = " ... ".join(r.text for r in refs)
            raise refuse("ambiguous", f"{verb.word} {names}: the names have different roles there (which is the "
                                      f"person or the place of the step?); say one per step: \"{verb.word} to "
                                      f"{refs[-1].text}\"")
        return item, refs

    def _item_words(self, tokens: list[Token], i: int, action: Action, verb: Verb, refs: list[Ref],
                    item: list[str]) -> int:
        """The item's words from ``tokens[i]`` appended to ``item``, up to a preposition of the step or a name;
        the index after them."""
        preps = TARGET_PREPOSITIONS[action]
        while i < len(tokens):
            t = tokens[i]
            if isinstance(t, Ref):
                if not refs or action != "deliver_to":
                    raise refuse("unknown_action", f"{t.text!r} after {said_of(item) or verb.word!r}: it is not "
                                                   f"clear what to do with {t.text}; say \"{verb.word} ... to "
                                                   f"{t.text}\"")
                break
            if not isinstance(t, str) or t == "and":
                break
            if t in preps and ref_follows(tokens, i + 1):
                break
            if t in PLACE_PRONOUNS:
                break
            if t in ALL_PREPOSITIONS and not item and t not in ("of",):
                break
            if is_verb_start(tokens, i) and t not in ("present",):
                raise self._not_understood(t, tokens)
            item.append(t)
            i += 1
        return i

    def _step_references(self, tokens: list[Token], i: int, action: Action, refs: list[Ref],
                         expecting: bool) -> set[str]:
        """The step's references from ``tokens[i]`` on appended to ``refs``; the prepositions said before them."""
        preps = TARGET_PREPOSITIONS[action]
        prepositions: set[str] = set()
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
                raise pronoun(self.scene, t, action)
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
        return prepositions

    def _never(self, word: str) -> InstructionError:
        return refuse("not_understood", f"cannot plan {self.text!r}: {word!r} is not planned (alternatives, "
                                        f"conditions, repeats of one step, vague heights and sides, the manner of "
                                        f"a move are not read); say each step, with its height in metres")

    def _not_understood(self, token: Token, tokens: Sequence[Token]) -> InstructionError:
        word = token.text if isinstance(token, Ref) else (token.word if isinstance(token, Verb) else str(token))
        if isinstance(token, Height | Duration | Event | Rounds):
            word = said_of([token])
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
class GrammarBackend:
    """The deterministic backend: :class:`Reader`, then :func:`validate_plan` (the same checks as a language
    model's answer)."""

    name = "grammar"

    def plan(self, text: str, scene: Scene) -> InstructionPlan:
        return Reader(text, scene).plan()
