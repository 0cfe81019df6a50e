"""The key -> channel mapping and the Foxglove conversions (pure functions)."""

from __future__ import annotations

import json
import math

import pytest

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ArmJointState,
    BasePose,
    NodeStatus,
    Task,
    TaskReference,
    TaskWindow,
    TrackedBody,
    schema_json,
)
from recordings.channels import (
    FOXGLOVE_PREFIX,
    FOXGLOVE_SCHEMAS,
    TOPIC_ARM_JOINTS,
    TOPIC_BASE_POSE,
    TOPIC_TARGETS,
    TOPIC_TF,
    foxglove_messages,
    foxglove_schema,
    payload_header,
    stack_channel,
    timestamp,
)

KEYS = Keys("mm1")
T = 1_700_000_001_250_000_000


def test_a_stack_channel_is_the_key_with_the_type_schema():
    spec = stack_channel(KEYS.state_base_pose, "BasePose")
    assert (spec.topic, spec.schema_name, spec.schema_encoding, spec.message_encoding) == (
        "htmpc/@v1/mm1/state/base/pose", "BasePose", "jsonschema", "json")
    assert spec.schema == schema_json(BasePose)
    with pytest.raises(KeyError):
        stack_channel(KEYS.state_base_pose, "NoSuchType")


def test_payload_header_reads_the_type_stamp_and_seq_only():
    header = payload_header(BasePose(stamp_ns=T, seq=4, x=1.0, y=2.0, yaw=0.0).encode())
    assert (header.type_name, header.stamp_ns, header.seq) == ("BasePose", T, 4)
    assert payload_header(b'{"type":"BasePose","stamp_ns":-1,"x":"nonsense"}').type_name == "BasePose"
    for junk in (b"\xff\xfe", b"[1,2]", b'{"type":"Nope","seq":1}', b""):
        assert payload_header(junk).type_name is None


def test_the_foxglove_schemas_are_the_published_json_schemas():
    for name in FOXGLOVE_SCHEMAS:
        doc = json.loads(foxglove_schema(name))
        assert doc["title"] == name and doc["type"] == "object"
    with pytest.raises(KeyError):
        foxglove_schema("foxglove.Nope")


def decoded(key, msg):
    return {spec.topic: (spec.schema_name, json.loads(data)) for spec, data in foxglove_messages(key, msg, KEYS)}


def test_base_pose_becomes_the_world_to_base_transform_and_a_pose():
    out = decoded(KEYS.state_base_pose, BasePose(stamp_ns=T, seq=0, x=1.0, y=-2.0, yaw=math.pi / 2))
    name, tf = out[TOPIC_TF]
    assert name == "foxglove.FrameTransform"
    assert tf["parent_frame_id"] == "world" and tf["child_frame_id"] == "base"
    assert tf["timestamp"] == {"sec": 1_700_000_001, "nsec": 250_000_000}
    assert tf["translation"] == {"x": 1.0, "y": -2.0, "z": 0.0}
    assert tf["rotation"]["z"] == pytest.approx(math.sqrt(0.5)) and tf["rotation"]["w"] == pytest.approx(math.sqrt(0.5))
    name, pose = out[TOPIC_BASE_POSE]
    assert name == "foxglove.PoseInFrame" and pose["frame_id"] == "world"
    assert pose["pose"]["position"] == tf["translation"]


def test_arm_joints_become_joint_states_named_as_in_the_urdf():
    name, js = decoded(KEYS.state_arm_joints, ArmJointState(stamp_ns=T, seq=0, q=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6),
                                                            qd=(0.0,) * 6))[TOPIC_ARM_JOINTS]
    assert name == "foxglove.JointStates"
    assert [j["name"] for j in js["joints"]][:2] == ["shoulder_pan_joint", "shoulder_lift_joint"]
    assert [j["position"] for j in js["joints"]] == [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]


def test_a_task_window_becomes_a_scene_update_replacing_the_previous_one():
    tasks = (
        Task(id="to_person", kind="base", reference=TaskReference.waypoint((1.0, 2.0)), tolerance_m=0.5, hold_s=0.0),
        Task(id="hand_over", kind="ee", tolerance_m=0.02, hold_s=1.0,
             reference=TaskReference(start_ns=T, t_s=(0.0, 1.0), points=((1.0, 2.0, 1.0), (1.2, 2.0, 1.1)))),
    )
    name, scene = decoded(KEYS.plan_tasks, TaskWindow(stamp_ns=T, seq=0, l_o=3, tasks=tasks))[TOPIC_TARGETS]
    assert name == "foxglove.SceneUpdate"
    assert scene["deletions"] == [{"timestamp": timestamp(T), "type": 1, "id": ""}]
    base, ee = scene["entities"]
    assert base["id"] == "task/to_person" and base["frame_id"] == "world"
    assert base["spheres"][0]["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 0.0}
    assert base["spheres"][0]["size"]["x"] == pytest.approx(1.0) and base["lines"] == []
    assert base["texts"][0]["text"] == "3: to_person"
    assert ee["spheres"][0]["pose"]["position"] == {"x": 1.2, "y": 2.0, "z": 1.1}
    assert len(ee["lines"][0]["points"]) == 2


def test_a_tracked_body_becomes_a_pose_on_its_own_topic_the_plant_truth_does_not():
    body = TrackedBody(stamp_ns=T, seq=0, name="person_1", position=(1.0, 2.0, 1.7), quaternion=(0.0, 0.0, 0.0, 1.0))
    name, pose = decoded(KEYS.mocap_body("person_1"), body)["/foxglove/bodies/person_1"]
    assert name == "foxglove.PoseInFrame" and pose["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 1.7}
    assert decoded(KEYS.plant_body("person_1"), body) == {}


def test_other_keys_and_types_convert_to_nothing_and_foxglove_topics_never_clash_with_keys():
    status = NodeStatus(stamp_ns=T, seq=0, node="x", state="running", rate_hz=1.0, deadline_misses=0,
                        dropped_messages=0, detail=None)
    assert decoded(KEYS.status("x"), status) == {}
    assert decoded(KEYS.state_base_pose, status) == {}  # a wrong type on a converted key: not drawn
    assert not KEYS.root.startswith(FOXGLOVE_PREFIX)
