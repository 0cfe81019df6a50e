"""Messages of htmpc_stack.messages: round trips, schemas, and rejection of every kind of bad payload."""

import dataclasses
import json
import math
import re
from typing import Any

import numpy as np
import pytest

from htmpc_stack.messages import (
    ANGLE_BOUND_RAD,
    MAX_PAYLOAD_BYTES,
    MESSAGE_TYPES,
    SCHEMA_ENCODING,
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    EmulatorControl,
    Instruction,
    Message,
    MessageError,
    NodeStatus,
    PlanAnnouncement,
    PlanCommand,
    PlanEvent,
    PlanProgress,
    PlantBaseState,
    PlantStepAck,
    PlantStepRequest,
    StateEpoch,
    Task,
    TaskReference,
    TaskWindow,
    TrackedBody,
    decode,
    schema_json,
)

Q_HOME = (math.pi / 2, -math.pi / 4, math.pi / 2, -math.pi / 4, math.pi / 2, 0.417 * math.pi)
STAMP = {"stamp_ns": 1_700_000_000_123_456_789, "seq": 42}
WINDOW = TaskWindow(
    **STAMP,
    l_o=3,
    tasks=(
        Task(id="ee1", kind="ee", reference=TaskReference.waypoint((0.0, 2.0, 0.8)), tolerance_m=0.02, hold_s=1.0),
        Task(
            id="base2",
            kind="base",
            reference=TaskReference(start_ns=10**18, t_s=(0.0, 0.5, 8.0), points=((0, 0), (0.25, 0), (3, 0))),
            tolerance_m=0.8,
            hold_s=0.0,
        ),
    ),
)

# One valid example of every message type.
EXAMPLES: list[Message] = [
    ArmJointState(**STAMP, q=Q_HOME, qd=(0.0, 0.1, -0.2, 0.3, -0.4, 0.5)),
    ArmJointVelocityCommand(**STAMP, qd=(-1.25,) * 6, source_stamp_ns=1_700_000_000_000_000_000),
    BaseTwistCommand(**STAMP, vx=0.5, vy=-0.25, wz=1),
    BaseOdometry(**STAMP, vx=0.5, vy=0.0, wz=-0.1, x=None, y=None, yaw=None),
    BasePose(**STAMP, x=1.5, y=-0.7, yaw=-3.0),
    TrackedBody(**STAMP, name="person1", position=(2.5, -1.0, 0.8), quaternion=(0.0, 0.0, 0.7071068, 0.7071068)),
    WINDOW,
    PlanProgress(**STAMP, l_o=3, n_tasks=6, task_id="ee1", held_s=0.25),
    ControllerStatus(
        **STAMP,
        solve_time_ms=63.2,
        window_ids=("ee1", "base2"),
        task_errors_m=(0.003, 0.41),
        fallback_count=1,
        last_fallback="QP infeasible: braking",
        deadline_misses=0,
        source_stamp_ns=1_700_000_000_000_000_000,
    ),
    NodeStatus(**STAMP, node="htmpc", state="running", rate_hz=9.98, deadline_misses=2, dropped_messages=0),
    PlantStepRequest(**STAMP, duration_ns=10_000_000),
    PlantStepAck(**STAMP, request_seq=41),
    PlantBaseState(stamp_ns=5, seq=0, x=1.0, y=-2.0, yaw=0.5, vx=0.2, vy=0.0, wz=0.1),
    StateEpoch(**STAMP, source="simplant", epoch="e0123456789ab", since_ns=5, reason="started"),
    EmulatorControl(**STAMP, command="fault FL 4"),
    Instruction(**STAMP, plan_id="p1a2b3c", text="deliver to Yellow, Red, then Blue", backend="grammar",
                architecture="ht"),
    PlanAnnouncement(**STAMP, plan_id="p1a2b3c", instruction="deliver to Yellow, Red, then Blue",
                     accepted="accepted", plan=("1. deliver to Yellow",), tasks=("0 base base_to_yellow",)),
    PlanCommand(**STAMP, command="pause"),
    PlanEvent(**STAMP, name="ball taken"),
]
EXTRA_EXAMPLES: list[Message] = [
    PlanAnnouncement(**STAMP, plan_id="p1a2b3c", instruction="dance", accepted="refused", plan=(), tasks=(),
                     error="no rule for 'dance'"),
    PlanProgress(**STAMP, l_o=0, n_tasks=0, task_id=None, held_s=0.0, phase="idle"),
    PlanProgress(**STAMP, l_o=1, n_tasks=6, task_id="yellow", held_s=2.0, phase="running", plan_id="p1a2b3c",
                 waiting_for="ball taken"),
    BaseOdometry(**STAMP, vx=0.0, vy=0.0, wz=0.0, x=1.0, y=2.0, yaw=0.5),
    PlanProgress(**STAMP, l_o=6, n_tasks=6, task_id=None, held_s=0.0),
    PlanProgress(**STAMP, l_o=1, n_tasks=6, task_id="ee1", held_s=0.0, stopped="restarted", restarts=1),
    TaskWindow(**STAMP, l_o=0, tasks=()),
]


def test_every_message_type_has_an_example() -> None:
    assert sorted(type(example).__name__ for example in EXAMPLES) == sorted(MESSAGE_TYPES)
    assert all(MESSAGE_TYPES[name].__name__ == name for name in MESSAGE_TYPES)


@pytest.mark.parametrize("message", EXAMPLES + EXTRA_EXAMPLES, ids=lambda m: type(m).__name__)
def test_round_trip(message: Message) -> None:
    payload = message.encode()
    assert payload.startswith(b'{"type":"' + type(message).__name__.encode() + b'",')
    assert payload == json.dumps(json.loads(payload), separators=(",", ":"), ensure_ascii=False).encode()  # compact
    assert decode(payload, type(message)) == message
    assert decode(memoryview(payload), Message) == message
    assert decode(payload, Message).encode() == payload


def test_values_are_normalised_and_immutable() -> None:
    # Fields hold tuples of Python floats and ints; construction also takes lists and NumPy values.
    state = ArmJointState(stamp_ns=np.int64(5), seq=0, q=np.zeros(6, np.float32), qd=[0, 0, 0, 0, 0, 1])  # type: ignore[arg-type]
    assert state.q == (0.0,) * 6 and all(type(x) is float for x in state.q + state.qd)
    assert type(state.stamp_ns) is int
    reference = TaskReference(start_ns=0, t_s=np.arange(3.0), points=np.eye(3)[:, :2])  # type: ignore[arg-type]
    assert reference.points == ((1.0, 0.0), (0.0, 1.0), (0.0, 0.0)) and TaskReference.waypoint(np.ones(2)).dim == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.seq = 1  # type: ignore[misc]


def test_construction_validates_too() -> None:
    with pytest.raises(MessageError, match=r"BaseTwistCommand\.vx: nan: expected a number in \[-2.2, 2.2\]"):
        BaseTwistCommand(stamp_ns=0, seq=0, vx=math.nan, vy=0.0, wz=0.0)
    with pytest.raises(MessageError, match=r"TaskReference\.t_s\[1\]"):
        TaskReference(start_ns=0, t_s=(1.0, 1.0), points=((0, 0), (1, 1)))
    assert issubclass(MessageError, ValueError)


# --- schemas -------------------------------------------------------------------------------------

SCHEMA_KEYWORDS = {
    "$schema", "title", "description", "type", "const", "enum", "pattern", "minimum", "maximum",
    "items", "minItems", "maxItems", "properties", "required", "additionalProperties",
}  # fmt: skip
JSON_TYPES = {"object", "array", "string", "number", "integer", "boolean", "null"}


def schema_errors(instance: Any, schema: dict[str, Any], path: str = "$") -> list[str]:
    """A validator for the JSON Schema subset the messages use (enough to check decoder and schema agree)."""
    errors = []
    types = schema["type"] if isinstance(schema.get("type"), list) else [schema.get("type")]
    kinds = {
        "object": lambda v: isinstance(v, dict),
        "array": lambda v: isinstance(v, list),
        "string": lambda v: isinstance(v, str),
        "number": lambda v: isinstance(v, int | float) and not isinstance(v, bool),
        "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
        "null": lambda v: v is None,
        None: lambda v: True,
    }
    if not any(kinds[t](instance) for t in types):
        return [f"{path}: {instance!r} is not {types}"]
    if "const" in schema and instance != schema["const"]:
        errors.append(f"{path}: not {schema['const']!r}")
    if "enum" in schema and instance not in schema["enum"]:
        errors.append(f"{path}: not in {schema['enum']}")
    if isinstance(instance, str) and "pattern" in schema and not re.search(schema["pattern"], instance):
        errors.append(f"{path}: does not match {schema['pattern']}")
    if isinstance(instance, int | float) and not isinstance(instance, bool):
        if not schema.get("minimum", -math.inf) <= instance <= schema.get("maximum", math.inf):
            errors.append(f"{path}: {instance} out of range")
    if isinstance(instance, list):
        if not schema.get("minItems", 0) <= len(instance) <= schema.get("maxItems", math.inf):
            errors.append(f"{path}: {len(instance)} items")
        for i, item in enumerate(instance):
            errors += schema_errors(item, schema["items"], f"{path}[{i}]")
    if isinstance(instance, dict):
        errors += [f"{path}.{name}: missing" for name in schema["required"] if name not in instance]
        errors += [f"{path}.{name}: extra" for name in instance if name not in schema["properties"]]
        for name, value in instance.items():
            if name in schema["properties"]:
                errors += schema_errors(value, schema["properties"][name], f"{path}.{name}")
    return errors


def check_schema_structure(schema: dict[str, Any], path: str) -> None:
    assert set(schema) <= SCHEMA_KEYWORDS, f"{path}: unknown keywords {set(schema) - SCHEMA_KEYWORDS}"
    if "type" in schema:
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        assert set(types) <= JSON_TYPES, path
    if "pattern" in schema:
        re.compile(schema["pattern"])
    if schema.get("type") == "object":
        assert schema["required"] == list(schema["properties"]), path
        assert schema["additionalProperties"] is False, path
        for name, sub in schema["properties"].items():
            assert sub.get("description"), f"{path}.{name} has no description"
            check_schema_structure(sub, f"{path}.{name}")
    if "items" in schema:
        assert schema["minItems"] <= schema["maxItems"], path
        check_schema_structure(schema["items"], f"{path}[]")


@pytest.mark.parametrize("message", EXAMPLES + EXTRA_EXAMPLES, ids=lambda m: type(m).__name__)
def test_schema_is_draft_2020_12_and_accepts_the_encoding(message: Message) -> None:
    cls = type(message)
    schema = json.loads(schema_json(cls))
    assert schema == cls.json_schema()
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["title"] == cls.__name__ and schema["description"]
    assert schema["properties"]["type"] == {"const": cls.__name__, "description": "message type name"}
    assert list(schema["properties"])[:3] == ["type", "stamp_ns", "seq"]
    check_schema_structure(schema, cls.__name__)
    assert schema_errors(json.loads(message.encode()), schema) == []
    assert SCHEMA_ENCODING == "jsonschema"


def test_schema_carries_the_bounds() -> None:
    q = ArmJointState.json_schema()["properties"]["q"]
    assert (q["minItems"], q["maxItems"]) == (6, 6)
    assert q["items"]["maximum"] == ANGLE_BOUND_RAD == 4 * math.pi
    assert "[rad]" in q["description"]


# --- rejection -----------------------------------------------------------------------------------


def mutated(message: Message, **changes: Any) -> bytes:
    """The message's JSON with fields replaced (``...`` removes one), re-encoded the way Python does."""
    obj = json.loads(message.encode())
    for name, value in changes.items():
        if value is ...:
            del obj[name]
        else:
            obj[name] = value
    return json.dumps(obj).encode()  # allow_nan=True: Python writes NaN and Infinity literals


ARM = EXAMPLES[0]
ODOM = EXAMPLES[3]
BODY = EXAMPLES[5]
TASK = json.loads(WINDOW.encode())["tasks"][1]
REF = TASK["reference"]

BAD_PAYLOADS: dict[str, tuple[bytes, type[Message], str]] = {
    "empty": (b"", ArmJointState, "not valid JSON"),
    "garbage bytes": (b"\x00\xff\xfe\x81garbage", ArmJointState, "not UTF-8"),
    "not JSON": (b"q=1,2,3", ArmJointState, "not valid JSON"),
    "truncated": (ARM.encode()[:-3], ArmJointState, "not valid JSON"),
    "JSON array": (b"[1, 2, 3]", ArmJointState, "expected a JSON object"),
    "JSON null": (b"null", ArmJointState, "expected a JSON object"),
    "NaN literal": (mutated(ARM, q=[math.nan, *Q_HOME[1:]]), ArmJointState, "NaN is not a finite number"),
    "Infinity literal": (mutated(BODY, position=[math.inf, 0, 0]), TrackedBody, "Infinity"),
    "-Infinity literal": (mutated(ODOM, vx=-math.inf), BaseOdometry, "-Infinity"),
    "overflowing number": (ARM.encode().replace(b"[0.0,", b"[1e999,"), ArmJointState, r"qd\[0\]: inf: expected a"),
    "huge integer": (ARM.encode().replace(b'"seq":42', b'"seq":' + b"9" * 5000), ArmJointState, "not valid JSON"),
    "deep nesting": (b"[" * 100_000 + b"]" * 100_000, ArmJointState, "not valid JSON"),
    "oversized": (b" " * (MAX_PAYLOAD_BYTES + 1), ArmJointState, "exceeds"),
    "short vector": (mutated(ARM, q=Q_HOME[:5]), ArmJointState, r"q: \[.*: expected a list of 6 .*; got 5$"),
    "long vector": (mutated(ARM, qd=[0.0] * 7), ArmJointState, r"qd: \[.*: expected a list of 6 items, .*; got 7$"),
    "scalar for vector": (mutated(ARM, q=1.0), ArmJointState, "q: 1.0: expected a list of 6 items"),
    "joint out of range": (mutated(ARM, q=[13.0, *Q_HOME[1:]]), ArmJointState, r"q\[0\]: 13.0: expected a"),
    "speed out of range": (mutated(EXAMPLES[2], vx=10.0), BaseTwistCommand, r"vx: 10.0: expected a number in \["),
    "negative seq": (mutated(ARM, seq=-1), ArmJointState, r"seq: -1: expected an integer in \[0, "),
    "float for int": (mutated(ARM, stamp_ns=1.5), ArmJointState, "stamp_ns: 1.5: expected an integer"),
    "bool for number": (mutated(EXAMPLES[2], wz=True), BaseTwistCommand, "wz: True: expected a number"),
    "string for number": (mutated(EXAMPLES[2], wz="1"), BaseTwistCommand, "wz: '1': expected a number"),
    "null for number": (mutated(EXAMPLES[2], wz=None), BaseTwistCommand, "wz: None: expected a number"),
    "missing field": (mutated(ARM, qd=...), ArmJointState, "qd: missing"),
    "missing stamp": (mutated(ARM, stamp_ns=...), ArmJointState, "stamp_ns: missing"),
    "extra field": (mutated(ARM, tau=[0.0] * 6), ArmJointState, "tau: unexpected field"),
    "duplicate field": (ARM.encode()[:-1] + b',"seq":7}', ArmJointState, "seq: duplicate field"),
    "missing type": (mutated(ARM, type=...), ArmJointState, "type: missing"),
    "unknown type": (mutated(ARM, type="JointState"), ArmJointState, "unknown message type 'JointState'"),
    "type not a string": (mutated(ARM, type=["ArmJointState"]), ArmJointState, "unknown message type"),
    "wrong type": (EXAMPLES[1].encode(), ArmJointState, "expected ArmJointState, got ArmJointVelocityCommand"),
    "bad name": (mutated(BODY, name="Person 1"), TrackedBody, "name: 'Person 1': expected a string matching"),
    "quaternion norm": (mutated(BODY, quaternion=[0, 0, 0, 0.9]), TrackedBody, "quaternion: norm 0.9 is not 1"),
    "partial pose": (mutated(ODOM, x=1.0), BaseOdometry, "all numbers or all null"),
    "bad enum": (mutated(EXAMPLES[9], state="crashed"), NodeStatus, "state: 'crashed': expected one of 'starting', "),
    "errors per task": (mutated(EXAMPLES[8], task_errors_m=[0.1]), ControllerStatus, "1 errors for 2"),
    "progress past end": (mutated(EXAMPLES[7], l_o=7), PlanProgress, "l_o: 7 is past the last of 6"),
    "done without null": (mutated(EXAMPLES[7], l_o=6), PlanProgress, "task_id: must be null"),
    "zero step": (mutated(EXAMPLES[10], duration_ns=0), PlantStepRequest, r"duration_ns: 0: expected an"),
    "task not an object": (mutated(WINDOW, tasks=[1]), TaskWindow, r"tasks\[0\]: expected an object, got int"),
    "nested missing": (
        mutated(WINDOW, tasks=[{k: v for k, v in TASK.items() if k != "hold_s"}]),
        TaskWindow,
        r"TaskWindow\.tasks\[0\]\.hold_s: missing",
    ),
    "nested extra": (mutated(WINDOW, tasks=[{**TASK, "speed": 1}]), TaskWindow, r"tasks\[0\]\.speed: unexpected"),
    "nested NaN": (
        mutated(WINDOW, tasks=[{**TASK, "reference": {**REF, "t_s": [0.0, math.nan, 8.0]}}]),
        TaskWindow,
        "NaN",
    ),
    "unsorted times": (
        mutated(WINDOW, tasks=[{**TASK, "reference": {**REF, "t_s": [0.0, 9.0, 8.0]}}]),
        TaskWindow,
        r"TaskWindow\.tasks\[0\]\.reference\.t_s\[2\]: 8.0 is not after",
    ),
    "times and points differ": (
        mutated(WINDOW, tasks=[{**TASK, "reference": {**REF, "t_s": [0.0, 1.0]}}]),
        TaskWindow,
        r"reference\.points: 3 points for 2 times",
    ),
    "ragged points": (
        mutated(WINDOW, tasks=[{**TASK, "reference": {**REF, "points": [[0, 0], [1, 1, 1], [2, 2]]}}]),
        TaskWindow,
        r"reference\.points\[1\]: has 3 coordinates",
    ),
    "base task with 3-D points": (
        mutated(WINDOW, tasks=[{**TASK, "reference": {**REF, "points": [[0, 0, 0]] * 3}}]),
        TaskWindow,
        r"tasks\[0\]\.reference: kind 'base' needs 2-D points, got 3-D",
    ),
    "duplicate task ids": (mutated(WINDOW, tasks=[TASK, TASK]), TaskWindow, r"tasks\[1\]\.id: 'base2' is already"),
    "too many tasks": (mutated(WINDOW, tasks=[TASK] * 9), TaskWindow, r"tasks: \[.*: expected a list of 0-8 .*; got 9"),
}


@pytest.mark.parametrize(("payload", "expected_type", "reason"), BAD_PAYLOADS.values(), ids=BAD_PAYLOADS.keys())
def test_bad_payloads_raise_message_error(payload: bytes, expected_type: type[Message], reason: str) -> None:
    with pytest.raises(MessageError, match=reason) as error:
        decode(payload, expected_type)
    assert str(error.value).startswith(expected_type.__name__)


@pytest.mark.parametrize(
    "name", ["joint out of range", "short vector", "extra field", "bad enum", "nested missing", "float for int"]
)
def test_schema_rejects_what_the_decoder_rejects(name: str) -> None:
    payload, expected_type, _ = BAD_PAYLOADS[name]
    assert schema_errors(json.loads(payload), expected_type.json_schema()) != []


def test_a_node_status_detail_is_one_printable_line_clipped_to_its_bound() -> None:
    from htmpc_stack.messages.status import DETAIL_MAX_CHARS, clip_detail

    assert clip_detail("Protective stop:\nC153A0") == "Protective stop: C153A0"
    long = clip_detail("x" * (DETAIL_MAX_CHARS + 50))
    assert len(long) == DETAIL_MAX_CHARS and long.endswith("\u2026")
    NodeStatus(**STAMP, node="ur10", state="degraded", rate_hz=1.0, deadline_misses=0, dropped_messages=0,
               detail=long)  # valid once clipped
    with pytest.raises(MessageError, match="detail"):
        NodeStatus(**STAMP, node="ur10", state="degraded", rate_hz=1.0, deadline_misses=0, dropped_messages=0,
                   detail="two\nlines")


def test_the_status_detail_is_the_nodes_words_and_any_publisher_switches() -> None:
    from htmpc_stack.node import _status_detail

    assert _status_detail(None, (1, 0, 0), (5, 3, 0)) is None  # misses and drops have their own fields
    assert _status_detail("safety mode PROTECTIVE_STOP", (1, 0, 0), (1, 0, 0)) == "safety mode PROTECTIVE_STOP"
    switched = _status_detail("no reading", (1, 2, 0), (4, 2, 1))
    assert switched == "no reading; 1 message from a second publisher of a key"
