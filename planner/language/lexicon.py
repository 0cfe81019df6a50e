"""The words the embedded reader (:mod:`planner.language.grammar`) knows, by what they carry: actions (verbs
and their synonyms), order cues, repetition, negation, body-part heights, and the filler that carries none
of these. A word that is in none of these lists, not a scene name and not inside an item or event is not
understood, and the instruction is refused (nothing is guessed).

Body-part heights (:data:`BODY_HEIGHTS_M`): a standing adult's, the mean of the 50th-percentile man and
woman of the British adult population aged 19-65 in Pheasant & Haslegrave, *Bodyspace* (3rd ed., CRC Press,
2006), ch. 2 / table 10.1, as tabulated online by A. Chan (City University of Hong Kong, "Online
anthropometry", chapter 2): eye height 1630 / 1505 mm -> 1.57 m (used for "head height", "eye level");
shoulder height 1425 / 1310 mm -> 1.37 m; elbow height 1090 / 1005 mm -> 1.05 m (used for "waist height":
with the arms hanging, the natural waist is at the elbow's level); knee height 545 / 500 mm -> 0.52 m.
Checked against Chan's pages when this was written: eye height (ch. 2, item 2) and the men's knee height
(item 15); the shoulder and elbow heights and the women's knee height are Pheasant's figures not re-read
there (to verify against the book). A scene may be of seated people: these are standing heights.
"""

from __future__ import annotations

from typing import Literal

Action = Literal["deliver_to", "pick_up_from", "go_to", "hold_at_height", "wait_for_event"]

VERBS: dict[str, Action] = {
    # deliver-to: a hand-over to a person
    "deliver": "deliver_to", "bring": "deliver_to", "hand": "deliver_to", "hand over": "deliver_to",
    "give": "deliver_to", "serve": "deliver_to", "carry": "deliver_to", "pass": "deliver_to",
    "offer": "deliver_to", "drop off": "deliver_to", "drop": "deliver_to", "transport": "deliver_to",
    "supply": "deliver_to", "present": "deliver_to", "take": "deliver_to",
    # pick-up-from: a place or an object
    "pick up": "pick_up_from", "pickup": "pick_up_from", "pick": "pick_up_from", "collect": "pick_up_from",
    "fetch": "pick_up_from", "get": "pick_up_from", "grab": "pick_up_from", "retrieve": "pick_up_from",
    # go-to: the base alone
    "go": "go_to", "drive": "go_to", "move": "go_to", "head": "go_to", "navigate": "go_to", "travel": "go_to",
    "return": "go_to", "visit": "go_to", "walk": "go_to", "approach": "go_to", "swing by": "go_to",
    "pop over": "go_to", "pop": "go_to", "come": "go_to", "proceed": "go_to", "roll": "go_to",
    # hold-at-height: the end effector held, until an event or for a time
    "hold": "hold_at_height", "keep": "hold_at_height", "raise": "hold_at_height", "lift": "hold_at_height",
    "hold out": "hold_at_height",
    # wait-for-event: the previous step's target held until an event
    "wait": "wait_for_event", "pause": "wait_for_event", "stay": "wait_for_event", "stay put": "wait_for_event",
    "remain": "wait_for_event",
}
"""Verb (base form, or a phrase) -> the action it asks for. "take" is a deliver-to with "to" and a pick-up
with "from"; "present" (and any deliver verb) with "until <event>" is a hold there."""

IRREGULAR: dict[str, str] = {
    "brought": "bring", "took": "take", "taken": "take", "gave": "give", "given": "give", "went": "go",
    "gone": "go", "held": "hold", "kept": "keep", "got": "get", "gotten": "get", "drove": "drive",
    "driven": "drive", "came": "come", "carried": "carry", "carries": "carry", "carrying": "carry",
    "supplied": "supply", "supplies": "supply",
}

PARTICLES = frozenset({"up", "off", "out", "over", "down", "along", "back", "across"})
"""Adverbs of a phrasal verb that carry nothing here ("take the ball over to", "drop the cup off at")."""

ARTICLES = frozenset({"the", "a", "an", "some", "my", "this", "that", "these", "those", "your"})
PRONOUNS = frozenset({"it", "them", "him", "her", "this", "that", "these", "those", "someone", "somebody",
                      "anyone", "anybody", "one"})
PLACE_PRONOUNS = frozenset({"there", "here"})
EVERYONE = frozenset({"everyone", "everybody"})
PEOPLE_WORDS = frozenset({"people", "person", "persons", "guests", "guest"})
ALL_WORDS = frozenset({"all", "each", "every"})

FILLER_PHRASES: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in sorted((
    "please", "kindly", "could you", "can you", "would you", "will you", "could you please", "would you mind",
    "i would like you to", "i would like to", "i want you to", "i need you to", "i would like", "i want",
    "i need", "if you could", "if you can", "if you would", "be so kind as to", "be so kind and",
    "go ahead and", "go ahead", "thank you", "thanks", "thank", "cheers", "for me", "if possible",
    "you have", "you are", "you", "i", "we", "just", "now", "right now", "okay", "ok", "so", "um", "uh", "erm",
    "hmm", "well", "right", "alright", "all right", "hey", "hi", "hello", "robot", "job", "task", "next job",
    "next task", "then also", "also", "immediately", "at once",
    "in that order", "in this order", "in the order given", "do it", "do that", "do", "the person called",
    "the person named", "a person called", "person called", "person named", "the one called", "called",
    "named", "mind", "let us", "lets", "shall", "should", "must", "is", "are", "hi there", "hello there",
    "hey there", "thanks a lot", "basically", "actually", "simply", "really", "yo", "when you are ready",
    "whenever you are ready", "your task", "your job", "the order is", "do this", "in total", "altogether",
    "in all",
), key=lambda p: -len(p.split())))
"""Words and phrases that carry no step, name, order, repetition, height or event (longest first)."""

NEGATIONS: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in (
    "not", "no", "never", "except", "excluding", "exclude", "skip", "skipping", "without", "nor", "neither",
    "omit", "avoid", "instead", "nobody", "none", "nothing", "cancel", "forget", "leave out", "apart from",
    "other than", "but not", "rather than", "all but", "everyone but", "everybody but",
))
"""A negation in any form makes the meaning uncertain: the instruction is refused, naming the word."""

WAIT_IDIOMS: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = tuple(
    (tuple(a.split()), tuple(b.split())) for a, b in (
        ("do not leave until", "wait until"), ("do not move until", "wait until"),
        ("do not go anywhere until", "wait until"), ("do not leave till", "wait till"),
        ("do not move till", "wait till"), ("and wait", "and wait"),
    ))
"""Phrases with a negation that say a hold, not an exception ("don't leave until it is taken")."""

ORDINALS: dict[str, int] = {"first": 1, "firstly": 1, "second": 2, "secondly": 2, "third": 3, "thirdly": 3,
                            "fourth": 4, "fifth": 5, "sixth": 6}
LAST_WORDS = frozenset({"last", "lastly", "finally"})
START_PHRASES: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in (
    "to begin with", "to start with", "start with", "begin with", "start by", "begin by", "starting with",
    "beginning with", "starting by", "beginning by"))
END_PHRASES: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in (
    "at the end", "end with", "finish with", "end by", "finish by", "ending with", "finishing with"))
SEQUENCE_PHRASES: tuple[tuple[str, ...], ...] = tuple(tuple(p.split()) for p in (
    "and after that", "and afterwards", "and then", "after that", "after this", "afterwards", "then", "next",
    "later", "and finally", "and lastly", "and last", "but"))
"""Words between steps that start the next one, in order ("and finally" also ranks it last)."""
BEFORE_THAT: tuple[tuple[str, ...], ...] = (("before", "that"), ("before", "this"), ("before", "it"),
                                            ("prior", "to", "that"))

NUMBER_WORDS: dict[str, int] = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7,
                                "eight": 8, "nine": 9, "ten": 10}
ROUND_NOUNS = frozenset({"times", "time", "rounds", "round", "cycles", "cycle", "loops", "loop", "laps", "lap"})
ROUND_ADVERBS: dict[str, int] = {"once": 1, "twice": 2, "thrice": 3}
EVERY_ROUND = (("every", "round"), ("each", "round"), ("every", "time"), ("each", "time"))

METRES = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0, "cm": 0.01, "centimeter": 0.01,
          "centimeters": 0.01, "centimetre": 0.01, "centimetres": 0.01, "mm": 0.001, "millimetres": 0.001,
          "millimeters": 0.001}
SECONDS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0, "min": 60.0, "mins": 60.0,
           "minute": 60.0, "minutes": 60.0}
APPROXIMATELY = frozenset({"about", "around", "roughly", "approximately", "approx"})

BODY_HEIGHTS_M: dict[str, float] = {"head": 1.57, "eye": 1.57, "eyes": 1.57, "face": 1.57, "shoulder": 1.37,
                                    "shoulders": 1.37, "elbow": 1.05, "waist": 1.05, "knee": 0.52, "knees": 0.52}
"""A body part -> a standing adult's height of it above the floor [m] (see the module docstring)."""
BODY_LEVEL_WORDS = frozenset({"height", "level", "high"})

NEVER_ITEMS = frozenset({"again", "too", "both", "either", "only", "another", "more", "other", "others", "same",
                         "different", "whatever", "any", "anything", "something", "else", "reverse", "order",
                         "or", "if", "unless", "when", "while", "maybe", "perhaps", "possibly", "probably",
                         "whoever", "wherever", "whichever", "everything", "high", "higher", "highest", "low",
                         "lower", "lowest", "above", "below", "top", "bottom", "left", "quickly", "slowly", "carefully",
                         "gently", "fast", "slow", "careful", "faster", "slower"})
"""Words that carry a meaning the reader does not plan (repetition of one step, alternatives, conditions,
uncertainty, vague heights and sides, the manner or speed of a move): never an item and never ignored, so
the instruction is refused."""

UNTIL = frozenset({"until", "till", "til", "untill"})
"""Words that start an event: "until the ball is taken"."""

TARGET_PREPOSITIONS: dict[Action, frozenset[str]] = {
    "deliver_to": frozenset({"to", "for", "with", "at"}),
    "pick_up_from": frozenset({"from", "at", "off"}),
    "go_to": frozenset({"to", "towards", "toward", "by", "at", "near", "into"}),
    "hold_at_height": frozenset({"at", "to", "for", "near", "by", "beside", "before", "with"}),
    "wait_for_event": frozenset({"at", "by", "near", "with", "beside"}),
}
"""The words that introduce the entity of a step, per action ("in front of", "next to" are read as "at")."""
MULTI_PREPOSITIONS: tuple[tuple[tuple[str, ...], str], ...] = (
    (("in", "front", "of"), "at"), (("next", "to"), "at"), (("close", "to"), "near"), (("up", "to"), "to"),
    (("out", "of"), "from"), (("off", "of"), "from"), (("over", "to"), "to"), (("on", "to"), "to"))
