"""The wire format of htmpc_stack.messages is pinned: every JSON Schema and a sample of encodings.

The fixture ``fixtures/message_schemas.json`` was written from the code before the module became a
package; a change to a type name, a field, a bound, a description or the encoding fails here. After a
deliberate change of the wire format, rewrite it with
``PYTHONPATH=. python tests/test_bus_messages_wire.py`` and say so in the commit.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from htmpc_stack.messages import (
    MESSAGE_TYPES,
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    EmulatorControl,
    Instruction,
    Message,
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

FIXTURE = Path(__file__).parent / "fixtures" / "message_schemas.json"
STAMP = {"stamp_ns": 1_700_000_000_123_456_789, "seq": 42}


def samples() -> dict[str, Message]:
    """Messages whose encodings are pinned: every type, nulls, nesting, non-ASCII text, awkward floats."""
    return {
        "arm_state": ArmJointState(
            **STAMP, q=(math.pi / 2, -math.pi / 4, 0.1, -0.0, 1e-300, 12.5), qd=(0, 1, -2, 3, -4, 5)
        ),
        "arm_cmd": ArmJointVelocityCommand(**STAMP, qd=(-1.25,) * 6, source_stamp_ns=1_700_000_000_000_000_000),
        "twist": BaseTwistCommand(**STAMP, vx=0.5, vy=-0.25, wz=1),
        "odom_null": BaseOdometry(**STAMP, vx=0.5, vy=0.0, wz=-0.1, x=None, y=None, yaw=None),
        "odom_pose": BaseOdometry(**STAMP, vx=0.0, vy=0.0, wz=0.0, x=1.0, y=2.0, yaw=0.5),
        "pose": BasePose(**STAMP, x=1.5, y=-0.7, yaw=-3.0, transmit_stamp_ns=7),
        "body": TrackedBody(
            **STAMP, name="person_1", position=(2.5, -1.0, 0.8), quaternion=(0, 0, 0.7071068, 0.7071068)
        ),
        "window": TaskWindow(
            **STAMP,
            l_o=3,
            tasks=(
                Task(id="ee1", kind="ee", reference=TaskReference.waypoint((0.0, 2.0, 0.8)), tolerance_m=0.02,
                     hold_s=1.0),
                Task(
                    id="base2",
                    kind="base",
                    reference=TaskReference(start_ns=10**18, t_s=(0.0, 0.5, 8.0), points=((0, 0), (0.25, 0), (3, 0))),
                    tolerance_m=0.8,
                    hold_s=0.0,
                ),
            ),
        ),
        "window_empty": TaskWindow(**STAMP, l_o=0, tasks=()),
        "progress": PlanProgress(**STAMP, l_o=3, n_tasks=6, task_id="ee1", held_s=0.25, elapsed_s=12.75),
        "progress_done": PlanProgress(**STAMP, l_o=6, n_tasks=6, task_id=None, held_s=0.0),
        "progress_stopped": PlanProgress(**STAMP, l_o=2, n_tasks=6, task_id="base2", held_s=0.0, elapsed_s=7.5,
                                         stopped="simplant restarted: mission stopped", restarts=1),
        "ctrl_status": ControllerStatus(
            **STAMP,
            solve_time_ms=63.2,
            window_ids=("ee1", "base2"),
            task_errors_m=(0.003, 0.41),
            fallback_count=1,
            last_fallback="QP infeasible: braking ±0.5 m/s² — é",
            deadline_misses=0,
            source_stamp_ns=1_700_000_000_000_000_000,
        ),
        "node_status": NodeStatus(**STAMP, node="htmpc", state="degraded", rate_hz=9.98, deadline_misses=2,
                                  dropped_messages=0),
        "node_status_detail": NodeStatus(**STAMP, node="ur10", state="degraded", rate_hz=125.0, deadline_misses=0,
                                         dropped_messages=0, detail="safety mode PROTECTIVE_STOP; robot: C153A0"),
        "emulator_control": EmulatorControl(**STAMP, command="silence FL"),
        "step_request": PlantStepRequest(**STAMP, duration_ns=10_000_000, commands_stamp_ns=5),
        "step_ack": PlantStepAck(**STAMP, request_seq=41),
        "state_epoch": StateEpoch(**STAMP, source="simplant", epoch="e0123456789ab", since_ns=1_700_000_000_000_000_000,
                                  reason="plant started: the simulated world is at its initial state"),
        "plant_base": PlantBaseState(stamp_ns=5, seq=0, x=1.0, y=-2.0, yaw=0.5, vx=0.2, vy=0.0, wz=0.1),
        "instruction": Instruction(**STAMP, plan_id="p0123456789ab", text="deliver to Yellow, Red, then Blue",
                                   backend="grammar", architecture="ht"),
        "announcement": PlanAnnouncement(**STAMP, plan_id="p0123456789ab", instruction="deliver to Yellow",
                                         accepted="accepted", plan=("1. deliver to Yellow — é",),
                                         tasks=("0 base base_to_yellow", "1 ee yellow")),
        "refusal": PlanAnnouncement(**STAMP, plan_id="p0123456789ab", instruction="dance", accepted="refused",
                                    plan=(), tasks=(), error="no rule for 'dance'"),
        "plan_command": PlanCommand(**STAMP, command="abort", plan_id="p0123456789ab"),
        "plan_event": PlanEvent(**STAMP, name="ball taken"),
        "progress_waiting": PlanProgress(**STAMP, l_o=1, n_tasks=6, task_id="yellow", held_s=3.0, phase="running",
                                         plan_id="p0123456789ab", waiting_for="ball taken"),
    }


def current() -> dict[str, Any]:
    return {
        "schemas": {name: schema_json(cls).decode() for name, cls in sorted(MESSAGE_TYPES.items())},
        "encodings": {name: message.encode().decode() for name, message in samples().items()},
    }


@pytest.fixture(scope="module")
def pinned() -> dict[str, Any]:
    return json.loads(FIXTURE.read_text(encoding="utf-8"))


def test_the_registered_types_are_the_pinned_ones(pinned: dict[str, Any]) -> None:
    assert sorted(MESSAGE_TYPES) == sorted(pinned["schemas"])


@pytest.mark.parametrize("name", sorted(MESSAGE_TYPES))
def test_json_schema_is_unchanged(pinned: dict[str, Any], name: str) -> None:
    assert schema_json(MESSAGE_TYPES[name]).decode() == pinned["schemas"][name]


@pytest.mark.parametrize("sample", sorted(samples()))
def test_encoding_is_byte_identical(pinned: dict[str, Any], sample: str) -> None:
    message = samples()[sample]
    payload = message.encode()
    assert payload == pinned["encodings"][sample].encode()
    assert decode(payload, Message) == message


if __name__ == "__main__":
    FIXTURE.write_text(json.dumps(current(), indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {FIXTURE}", file=sys.stderr)
