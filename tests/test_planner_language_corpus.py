"""The instruction corpus as a whole (planner.language.corpus): the frozen half untouched, nothing planned
wrongly, the frozen half's accuracy; and the safety refusals of the embedded reader, one test each:
negation, conflicting orders, a name not in the scene, an unknown action on a known name, an empty request.
A corpus check, not a timing test."""

from __future__ import annotations

import hashlib
from collections import Counter

import pytest

from planner.language import InstructionError, load_scene, plan_instruction
from planner.language.corpus import FROZEN, REST, evaluate, load_corpus, main, table

FROZEN_SHA256 = "00615ad37de378883134c35c741bd73973639f72b5c79dc254bea06cb3170622"
"""The frozen half as committed in 99465b9, before the reader was written: never edited."""


@pytest.fixture(scope="module")
def scene():
    return load_scene()


@pytest.fixture(scope="module")
def results(scene):
    return evaluate(scene)


def test_the_frozen_half_is_untouched():
    assert hashlib.sha256(FROZEN.read_bytes()).hexdigest() == FROZEN_SHA256


def test_the_corpus_is_large_and_varied():
    frozen, rest = load_corpus(FROZEN, "frozen"), load_corpus(REST, "rest")
    everything = frozen + rest
    assert len(frozen) >= 80 and len(everything) >= 150
    assert len(Counter(e.kind for e in everything)) >= 10
    assert sum(e.reason is not None for e in everything) >= 40


def test_nothing_is_planned_wrongly(results):
    wrong = [(r.entry.text, r.got) for r in results if r.outcome == "wrong"]
    assert wrong == []
    crashed = [(r.entry.text, r.got) for r in results if r.got.startswith("CRASH")]
    assert crashed == []


def test_the_frozen_half_plans_at_least_90_percent_of_what_should_plan(results):
    should = [r for r in results if r.entry.half == "frozen" and r.entry.plan is not None]
    correct = [r for r in should if r.outcome == "correct"]
    assert len(correct) >= 0.9 * len(should), [(r.entry.text, r.got) for r in should if r.outcome != "correct"]


def test_every_refusal_of_the_frozen_half_has_its_reason(results):
    off = [(r.entry.text, r.entry.reason, r.got) for r in results
           if r.entry.half == "frozen" and r.entry.reason is not None and r.outcome != "correct"]
    assert off == []
    rest = [r for r in results if r.entry.half == "rest" and r.entry.reason is not None]
    assert all(r.got.startswith("refused") for r in rest)  # the rest: refused, if not always for the reason said


def test_the_table_prints_per_kind_and_half(results, capsys):
    text = table(results)
    assert "frozen  negation" in text and "rest    (all)" in text and "median planning time" in text
    assert main([]) == 0
    assert "frozen:" in capsys.readouterr().out


# --------------------------------------------------------------------------------------------------
def _refusal(text: str, scene) -> InstructionError:
    with pytest.raises(InstructionError) as caught:
        plan_instruction(text, scene)
    return caught.value


@pytest.mark.parametrize("text", ["don't go to Red", "deliver to everyone but not Blue", "skip Yellow",
                                  "deliver to Red, Blue and Yellow except Blue", "never visit chair 2"])
def test_a_negation_is_refused_never_guessed(scene, text):
    error = _refusal(text, scene)
    assert error.reason == "negation" and "negation" in str(error)


def test_a_hold_said_with_a_negation_is_a_wait(scene):
    plan = plan_instruction("bring the cup to Red and don't leave until it is taken", scene).plan
    assert [s.action for s in plan.steps] == ["deliver_to", "wait_for_event"]
    assert plan.steps[1].event == "cup taken"  # type: ignore[union-attr]


@pytest.mark.parametrize(("text", "words"), [
    ("deliver to Red first, and deliver to Blue first", "two steps are said to come first"),
    ("deliver to Red before Blue and to Blue before Red", "say the order once"),
    ("deliver to Red at 1 m and at 1.5 m", "two heights"),
    ("hold the ball at Blue until it is taken for 5 seconds", "two ends"),
    ("twice deliver to Red, three times", "rounds given twice"),
])
def test_conflicting_orders_are_refused(scene, text, words):
    error = _refusal(text, scene)
    assert error.reason == "conflict" and words in str(error)


@pytest.mark.parametrize("text", ["deliver to Green", "deliver to Red and Purple", "go to the kitchen",
                                  "drive to chair 9", "take the cup to Yellow and then to the doctor"])
def test_a_name_not_in_the_scene_is_refused_with_the_known_names(scene, text):
    error = _refusal(text, scene)
    assert error.reason == "unknown_name" and "not in the scene" in str(error) and "Yellow" in str(error)


@pytest.mark.parametrize("text", ["dance with Red", "throw the ball to Yellow", "sing to Blue",
                                  "take a photo of Yellow", "deliver to Red and then greet Blue",
                                  "chair 1, then chair 4"])
def test_an_unknown_action_on_a_known_name_is_refused(scene, text):
    assert _refusal(text, scene).reason == "unknown_action"


@pytest.mark.parametrize("text", ["", "   ", "please", "thanks!", "???", "um, well..."])
def test_an_empty_request_is_refused(scene, text):
    error = _refusal(text, scene)
    assert error.reason == "empty" and "empty" in str(error)


@pytest.mark.parametrize("text", ["deliver to Red or Blue", "bring Red to Blue", "deliver to Red then Blue then Red "
                                  "again", "maybe deliver to Red", "deliver to Red if Blue is busy"])
def test_alternatives_conditions_and_unclear_roles_are_refused(scene, text):
    _refusal(text, scene)


def test_a_typo_never_changes_a_number(scene):
    assert scene.lookup("chiar 3").name == "chair 3"
    with pytest.raises(InstructionError, match="not in the scene"):
        scene.lookup("chair 9")


def test_body_part_heights_are_the_documented_figures(scene):
    plan = plan_instruction("deliver to Red at head height, then to Blue at waist height", scene).plan
    assert [s.height_m for s in plan.steps] == [1.57, 1.05]  # type: ignore[union-attr]
    with pytest.raises(InstructionError, match="no documented height for 'chest'"):
        plan_instruction("deliver to Blue at chest height", scene)


SEATED = """entities:
  - {name: Ann, kind: person, position: [0, 2], body_heights: {head: 1.2, shoulder: 1.0}}
  - {name: Bob, kind: person, position: [2, 0]}
"""


def test_a_person_may_have_their_own_body_heights():
    from planner.language import parse_scene
    from planner.language.llm import system_prompt

    seated = parse_scene(SEATED, "seated.yaml")
    plan = plan_instruction("deliver to Ann and Bob at head height, then hold at Ann at waist height for 2 s",
                            seated).plan
    assert [s.height_m for s in plan.steps] == [1.2, 1.57, 1.05]  # type: ignore[union-attr]
    assert "Ann (own body heights: head 1.2 m, shoulder 1 m)" in system_prompt(seated)


@pytest.mark.parametrize(("entry", "words"), [
    ("{head: 1.2, tail: 1}", "'tail' is not a body part"),
    ("{head: -1}", "expected a height > 0"),
    ("{head: 9}", "cannot reach it"),
    ("[1.2]", "expected a mapping"),
])
def test_broken_body_heights_say_where(entry, words):
    from planner.language import SceneError, parse_scene

    with pytest.raises(SceneError) as caught:
        parse_scene(f"entities:\n  - {{name: Ann, kind: person, position: [0, 2], body_heights: {entry}}}\n",
                    "s.yaml")
    assert words in str(caught.value) and "s.yaml:2" in str(caught.value)
