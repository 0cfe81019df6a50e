"""The instruction planner (planner.language): scene files, the typed plan and its schema, the grammar
backend over a corpus of instructions (tests/fixtures/instructions.yaml), the expansion into missions, and
``htmpc-stack say --dry-run``."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

import pytest
import yaml

from planner.language import (
    PLAN_SCHEMA,
    InstructionError,
    InstructionPlan,
    SceneError,
    load_scene,
    parse_scene,
    plan_instruction,
    render_plan,
    render_tasks,
    validate_plan,
)
from planner.language.cli import say_dry_run, say_main
from planner.language.plan import STEP_TYPES, DeliverTo, HoldAtHeight, event_name
from planner.language.scene import edit_distance
from planner.mission import BaseLine, BasePoseTarget, EETarget, Mission
from planner.mission_file import load_mission
from stack_cli.main import main as stack_main

ROOT = Path(__file__).resolve().parent.parent
CORPUS = yaml.safe_load((ROOT / "tests" / "fixtures" / "instructions.yaml").read_text())
DELIVERY_MISSION = ROOT / "planner" / "missions" / "delivery.yaml"


@pytest.fixture(scope="module")
def scene():
    return load_scene()


def _expected(entry: dict[str, Any]) -> dict[str, Any]:
    """The JSON plan of a corpus entry's short step notation."""
    steps = []
    for short in entry["steps"]:
        action, name, *rest = short
        if action == "deliver":
            steps.append({"action": "deliver_to", "person": name, "height_m": (rest + [None])[0],
                          "item": (rest + [None, None])[1]})
        elif action == "pickup":
            steps.append({"action": "pick_up_from", "place": name, "height_m": (rest + [None])[0],
                          "item": (rest + [None, None])[1]})
        elif action == "goto":
            steps.append({"action": "go_to", "target": name})
        elif action == "hold":
            height, until = rest
            steps.append({"action": "hold_at_height", "target": name, "height_m": height,
                          "until_event": until if isinstance(until, str) else None,
                          "duration_s": None if isinstance(until, str) else until})
        else:
            steps.append({"action": "wait_for_event", "event": name})
    return {"rounds": entry["rounds"], "steps": steps}


def test_the_corpus_is_large_enough():
    assert len(CORPUS["good"]) >= 40 and len(CORPUS["bad"]) >= 15


@pytest.mark.parametrize("entry", CORPUS["good"], ids=[e["text"] for e in CORPUS["good"]])
def test_corpus_instruction_gives_its_plan(entry, scene):
    planned = plan_instruction(entry["text"], scene)
    assert planned.plan.to_json() == _expected(entry)
    assert len(planned.mission) >= len(planned.plan.steps) * planned.plan.rounds


@pytest.mark.parametrize("entry", CORPUS["bad"], ids=[e["text"] or "<empty>" for e in CORPUS["bad"]])
def test_corpus_bad_instruction_is_refused_with_its_reason(entry, scene):
    with pytest.raises(InstructionError) as caught:
        plan_instruction(entry["text"], scene)
    message = str(caught.value).lower()
    for word in entry["error"]:
        assert str(word).lower() in message, f"{word!r} not in {message!r}"


# --------------------------------------------------------------------------------------------------
def _shape(mission: Mission) -> list[tuple[Any, ...]]:
    """A mission without its names: kinds, targets, speeds, completions, and which EE task a base serves."""
    names = {t.name: i for i, t in enumerate(mission.tasks)}
    out: list[tuple[Any, ...]] = []
    for t in mission.tasks:
        c = t.completion
        done = (c.tolerance, c.hold_time, c.yaw_tolerance, c.stop_speed, c.event)
        if isinstance(t, BaseLine):
            out.append(("line", tuple(round(v, 1) for v in t.position), t.speed, done,
                        None if t.serves is None else names[t.serves]))
        elif isinstance(t, EETarget):
            out.append(("ee", tuple(round(v, 3) for v in t.position), t.frame, done))
        else:
            out.append((type(t).__name__,))
    return out


def test_deliver_to_red_blue_then_yellow_is_the_delivery_mission(scene):
    planned = plan_instruction("deliver to Red, Blue, then Yellow", scene)
    reference = load_mission(DELIVERY_MISSION)
    assert planned.mission.window_size == reference.window_size == 2
    # delivery.yaml rounds its base targets to (1.75, -0.703); the stand-off rule gives (1.757, -0.703)
    assert _shape(planned.mission) == _shape(reference)
    for mine, theirs in zip(planned.mission.tasks, reference.tasks, strict=True):
        if isinstance(mine, BaseLine):
            assert isinstance(theirs, BaseLine)
            assert max(abs(a - b) for a, b in zip(mine.position, theirs.position, strict=True)) < 0.01


def test_rounds_repeat_the_sequence_with_round_suffixes(scene):
    mission = plan_instruction("deliver to Red, Blue, then Yellow, four rounds", scene).mission
    reference = load_mission(DELIVERY_MISSION)
    assert len(mission) == 4 * len(reference)
    assert mission.tasks[0].name == "base_to_deliver_red_r1" and mission.tasks[-1].name == "deliver_yellow_r4"
    assert _shape(Mission(mission.tasks[6:12], 2)) == _shape(reference)


def test_single_task_architecture_uses_base_poses_and_base_frame_targets(scene):
    mission = plan_instruction("deliver to Red, Blue, then Yellow", scene, architecture="st").mission
    assert mission.window_size == 1
    bases = [t for t in mission.tasks if isinstance(t, BasePoseTarget)]
    assert [b.pose[2] for b in bases] == [0.0, -1.57, 1.57]  # the authors' headings, from the scene
    assert all(isinstance(t, EETarget) and t.frame == "base" for t in mission.tasks[1::2])
    assert mission.tasks[1].completion.tolerance == 0.05 and mission.tasks[1].completion.hold_time == 0.75


def test_hold_until_an_event_completes_on_the_event(scene):
    mission = plan_instruction("hold at 1.2 m at Red until the ball is taken", scene).mission
    ee = mission.tasks[1]
    assert isinstance(ee, EETarget) and ee.position == (0.0, 2.0, 1.2)
    assert ee.completion.event == "ball taken" and ee.completion.hold_time == 0.0
    timed = plan_instruction("hold at 1 m at Blue for 5 s", scene).mission.tasks[1]
    assert timed.completion.event is None and timed.completion.hold_time == 5.0


def test_go_to_is_a_base_task_alone_and_wait_holds_the_previous_task(scene):
    mission = plan_instruction("go to chair 1, then wait until the door opens", scene).mission
    go, wait = mission.tasks
    assert isinstance(go, BaseLine) and go.position == pytest.approx((0.0, -2.2)) and go.serves is None
    assert isinstance(wait, BaseLine) and wait.position == go.position and wait.completion.event == "door opens"
    mission = plan_instruction("deliver to Blue, then wait for the go signal", scene).mission
    assert [t.name for t in mission.tasks] == ["base_to_deliver_blue", "deliver_blue", "wait_go_signal"]
    assert mission.tasks[2].position == mission.tasks[1].position  # type: ignore[attr-defined]


def test_repeated_steps_get_unique_task_names(scene):
    mission = plan_instruction("deliver to Red, then Blue, then Red", scene).mission
    assert [t.name for t in mission.tasks][-2:] == ["base_to_deliver_red_2", "deliver_red_2"]


def test_rendering_names_the_steps_and_the_tasks(scene):
    planned = plan_instruction("pick up the ball from the table, then hold at 1.2 m at Red until the ball is taken",
                               scene)
    plan_text = render_plan(planned.plan)
    assert "1. pick up ball from table" in plan_text and "until event 'ball taken'" in plan_text
    tasks = render_tasks(planned.mission)
    assert "4 tasks, window L = 2" in tasks and "hold_red" in tasks and "(1.200, 0.000, 0.800)" in tasks
    assert "plan:" in planned.render() and "tasks:" in planned.render()


# --------------------------------------------------------------------------------------------------
def test_schema_describes_exactly_the_step_types():
    variants = PLAN_SCHEMA["properties"]["steps"]["items"]["anyOf"]
    assert PLAN_SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert [v["properties"]["action"]["const"] for v in variants] == [cls.action for cls in STEP_TYPES]
    for variant, cls in zip(variants, STEP_TYPES, strict=True):
        assert set(variant["properties"]) == {"action"} | {f.name for f in fields(cls)}
        assert variant["required"] == list(variant["properties"]) and variant["additionalProperties"] is False
    json.dumps(PLAN_SCHEMA)  # JSON as it is


def test_validate_plan_takes_text_and_resolves_aliases(scene):
    plan = validate_plan('{"rounds": 2, "steps": [{"action": "deliver_to", "person": "person 1", "height_m": null,'
                         ' "item": null}]}', scene)
    assert plan == InstructionPlan((DeliverTo("Red"),), 2)


@pytest.mark.parametrize(("data", "words"), [
    ("not json", ["not json"]),
    ({"steps": []}, ["missing rounds"]),
    ({"rounds": 0, "steps": [{"action": "go_to", "target": "Red"}]}, ["rounds", "1..100"]),
    ({"rounds": 1, "steps": [{"action": "fly_to", "target": "Red"}]}, ["steps[0].action", "deliver_to"]),
    ({"rounds": 1, "steps": [{"action": "go_to"}]}, ["steps[0]", "missing target"]),
    ({"rounds": 1, "steps": [{"action": "go_to", "target": "Red", "speed": 2}]}, ["unknown speed"]),
    ({"rounds": 1, "steps": [{"action": "deliver_to", "person": "Purple", "height_m": None, "item": None}]},
     ["steps[0].person", "purple", "known", "Red, Blue, Yellow"]),
    ({"rounds": 1, "steps": [{"action": "deliver_to", "person": "Red", "height_m": 3.0, "item": None}]},
     ["steps[0].height_m", "3 m", "out of reach", "2.61"]),
    ({"rounds": 1, "steps": [{"action": "hold_at_height", "target": "Red", "height_m": 1.0, "until_event": None,
                              "duration_s": None}]}, ["exactly one of until_event and duration_s"]),
    ({"rounds": 1, "steps": [{"action": "hold_at_height", "target": "Red", "height_m": -1, "until_event": "x",
                              "duration_s": None}]}, ["height_m", "> 0"]),
])
def test_validate_plan_errors_name_the_field(scene, data, words):
    with pytest.raises(InstructionError) as caught:
        validate_plan(data, scene)
    for word in words:
        assert word.lower() in str(caught.value).lower()


def test_event_names_drop_articles_and_auxiliaries():
    assert event_name("the ball is taken") == "ball taken"
    assert event_name("Red has got the cup") == "red cup"
    with pytest.raises(InstructionError):
        event_name("the is")


# --------------------------------------------------------------------------------------------------
def test_delivery_scene_maps_people_to_the_mission_and_the_bodies(scene):
    people = scene.of_kind("person")
    assert [(p.name, p.position, p.height, p.body) for p in people] == [
        ("Red", (0.0, 2.0), 0.8, "person_1"), ("Blue", (2.5, -1.0), 0.8, "person_2"),
        ("Yellow", (-2.5, -1.0), 0.8, "person_3")]
    assert [e.body for e in scene.of_kind("object")] == [f"chair_{i}" for i in range(1, 7)]
    assert scene.lookup("RED").name == "Red" and scene.lookup("person_3").name == "Yellow"


def test_scene_update_moves_an_entity_from_its_body(scene):
    live = load_scene()
    moved = live.update("person_1", (0.0, 3.35, 0.0))  # the body stands 0.35 m behind the hand-over point
    assert moved is not None and moved.position == pytest.approx((0.0, 3.0))
    assert live.entity("Red").position == pytest.approx((0.0, 3.0))
    assert live.update("ridgeback_base", (1.0, 1.0)) is None
    assert plan_instruction("deliver to Red", live).mission.tasks[1].position == pytest.approx((0.0, 3.0, 0.8))
    assert scene.entity("Red").position == (0.0, 2.0)  # another Scene is untouched


@pytest.mark.parametrize(("text", "words"), [
    ("entities: []", [":1: entities", "non-empty"]),
    ("entities:\n  - {name: Ann, kind: robot, position: [1, 1]}", [":2: entities[0].kind", "robot", "person"]),
    ("entities:\n  - {name: Ann, kind: person}", [":2: entities[0]", "missing position"]),
    ("entities:\n  - name: Ann\n    kind: person\n    position: [1]\n", [":4: entities[0].position", "2 finite"]),
    ("entities:\n  - {name: Ann, kind: person, position: [1, 2], colour: red}", ["unknown colour"]),
    ("entities:\n  - {name: Ann, kind: person, position: [20, 0]}", ["outside the base workspace"]),
    ("entities:\n  - {name: Ann, kind: person, position: [2, 0], height: 3}", ["above the highest"]),
    ("entities:\n  - {name: Ann, kind: person, position: [2, 0]}\n  - {name: ann, kind: place, position: [3, 0]}",
     ["unique", "'ann'"]),
    ("entities: [\n", ["not valid YAML"]),
])
def test_broken_scene_files_say_where(text, words):
    with pytest.raises(SceneError) as caught:
        parse_scene(text, "scene.yaml")
    for word in words:
        assert word in str(caught.value)


def test_scene_file_must_exist(tmp_path):
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path / "none.yaml")


def test_typo_policy_is_one_edit_of_a_long_enough_unambiguous_name():
    assert edit_distance("yelow", "yellow") == 1 and edit_distance("bleu", "blue") == 1
    two = parse_scene("entities:\n  - {name: Anna, kind: person, position: [2, 0]}\n"
                      "  - {name: Anne, kind: person, position: [0, 2]}")
    with pytest.raises(InstructionError, match="ambiguous.*Anna, Anne"):
        two.lookup("Anni")
    assert two.lookup("anna").name == "Anna"


def test_a_place_too_close_to_the_origin_has_no_base_target():
    near = parse_scene("entities:\n  - {name: shelf, kind: place, position: [0.5, 0]}\n"
                       "  - {name: Red, kind: person, position: [0, 2]}")
    with pytest.raises(InstructionError, match="within the stand-off 0.8 m"):
        plan_instruction("pick up from the shelf", near)


# --------------------------------------------------------------------------------------------------
def test_say_dry_run_prints_the_plan_and_the_tasks(capsys):
    assert say_dry_run("deliver to Red, Blue, then Yellow", ROOT / "planner" / "scenes" / "delivery.yaml",
                       "grammar", "ht") == 0
    out = capsys.readouterr().out
    assert "3. deliver to Yellow" in out and "base_to_deliver_red" in out and "window L = 2" in out


def test_say_dry_run_fails_on_what_it_cannot_plan(capsys, tmp_path):
    assert say_dry_run("deliver to Purple", ROOT / "planner" / "scenes" / "delivery.yaml", "grammar", "ht") == 1
    assert "purple" in capsys.readouterr().err
    assert say_dry_run("deliver to Red", tmp_path / "none.yaml", "grammar", "ht") == 1
    assert "cannot read scene file" in capsys.readouterr().err


def test_htmpc_stack_say_dry_run_subcommand(capsys):
    assert stack_main(["say", "--dry-run", "--arch", "st", "deliver to Blue at 1 m"]) == 0
    out = capsys.readouterr().out
    assert "ST-Arch" in out and "window L = 1" in out
    assert stack_main(["say", "--dry-run", "hold at 3 m at Red for 2 s"]) == 1
    assert "out of reach" in capsys.readouterr().err


def test_say_without_dry_run_hands_over_to_the_live_path():
    seen = []
    assert say_main(["deliver to Red", "--backend", "grammar"], live=lambda a: seen.append(a.instruction) or 0) == 0
    assert seen == ["deliver to Red"]
    assert say_main(["deliver to Red"]) == 2


def test_plan_dataclasses_are_frozen():
    step = HoldAtHeight("Red", 1.0, "x")
    with pytest.raises(AttributeError):
        step.height_m = 2.0  # type: ignore[misc]


def test_say_dry_run_prints_back_the_plan_of_a_paraphrase(capsys):
    text = "Could you please take the ball over to Yellow first, and then to Red at waist height?"
    assert say_dry_run(text, ROOT / "planner" / "scenes" / "delivery.yaml", "grammar", "ht") == 0
    out = capsys.readouterr().out
    assert "1. deliver ball to Yellow" in out and "2. deliver ball to Red at 1.05 m" in out
    assert say_dry_run("don't go to Red", ROOT / "planner" / "scenes" / "delivery.yaml", "grammar", "ht") == 1
    assert "negation" in capsys.readouterr().err
