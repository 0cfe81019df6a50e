"""Test recordings written with the mcap library's Writer, following the recording contract (docs/REPLAY.md).

One channel per stack key (topic = the full Zenoh key), message encoding ``json``, schema = the message type
name with its JSON Schema (``jsonschema``), data = the wire bytes, ``log_time`` = receive time [ns],
``publish_time`` = the message's ``stamp_ns``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from mcap.writer import Writer

from htmpc_stack.keys import Keys
from htmpc_stack.messages import (
    ENCODING,
    MESSAGE_TYPES,
    SCHEMA_ENCODING,
    ArmJointState,
    ArmJointVelocityCommand,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    Message,
    NodeStatus,
    Task,
    TaskReference,
    TaskWindow,
    schema_json,
)

KEYS = Keys("mm1")
T0 = 1_700_000_000_000_000_000
"""Log time of the first message of the synthetic recordings [ns]."""
Q = (0.0, -1.5, 1.5, 0.0, 1.5, 0.0)


def write_recording(path: Path, entries: Iterable[tuple[str, Message | bytes, int]], *, schema_names: dict[str, str]
                    | None = None, foxglove: bool = False, finish: bool = True) -> Path:
    """Write ``(key, message or raw bytes, log_time_ns)`` entries as an MCAP recording; ``foxglove`` adds a
    ``/foxglove/`` well-known channel with one message."""
    schemas: dict[str, int] = {}
    channels: dict[str, int] = {}
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=1024)
        writer.start(profile="", library="htmpc tests")
        for seq, (key, message, log_time) in enumerate(entries):
            if isinstance(message, Message):
                name, data, stamp = type(message).__name__, message.encode(), message.stamp_ns
            else:
                name, data, stamp = (schema_names or {}).get(key, "ArmJointState"), message, 0
            if key not in channels:
                if name not in schemas:
                    schemas[name] = writer.register_schema(name, SCHEMA_ENCODING, schema_json(MESSAGE_TYPES[name]))
                channels[key] = writer.register_channel(key, ENCODING, schemas[name])
            writer.add_message(channels[key], log_time=log_time, data=data, publish_time=stamp, sequence=seq)
        if foxglove:
            sid = writer.register_schema("foxglove.Log", "jsonschema", b'{"type":"object"}')
            cid = writer.register_channel("/foxglove/log", "json", sid)
            writer.add_message(cid, log_time=T0, data=json.dumps({"message": "hi"}).encode(), publish_time=T0)
        if finish:
            writer.finish()
    return path


def arm(stamp_ns: int, seq: int = 0, q0: float = 0.0) -> ArmJointState:
    return ArmJointState(stamp_ns=stamp_ns, seq=seq, q=(q0, *Q[1:]), qd=(0.0,) * 6)


def pose(stamp_ns: int, seq: int = 0, x: float = 0.0, y: float = 0.0) -> BasePose:
    return BasePose(stamp_ns=stamp_ns, seq=seq, x=x, y=y, yaw=0.0, transmit_stamp_ns=stamp_ns)


def arm_command(stamp_ns: int, seq: int = 0, qd0: float = 0.0) -> ArmJointVelocityCommand:
    return ArmJointVelocityCommand(stamp_ns=stamp_ns, seq=seq, qd=(qd0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                   source_stamp_ns=stamp_ns)


def twist(stamp_ns: int, seq: int = 0, vx: float = 0.0) -> BaseTwistCommand:
    return BaseTwistCommand(stamp_ns=stamp_ns, seq=seq, vx=vx, vy=0.0, wz=0.0, source_stamp_ns=stamp_ns)


def window(stamp_ns: int, seq: int = 0) -> TaskWindow:
    tasks = (Task(id="base_forward", kind="base", reference=TaskReference.waypoint((1.0, 0.5)), tolerance_m=0.1,
                  hold_s=0.0),
             Task(id="reach", kind="ee", reference=TaskReference.waypoint((1.5, 0.2, 0.8)), tolerance_m=0.03,
                  hold_s=0.5))
    return TaskWindow(stamp_ns=stamp_ns, seq=seq, l_o=0, tasks=tasks)


def controller_status(stamp_ns: int, seq: int = 0, errors: tuple[float, ...] = (0.5, 1.0),
                      misses: int = 0) -> ControllerStatus:
    return ControllerStatus(stamp_ns=stamp_ns, seq=seq, solve_time_ms=5.0 + seq % 3,
                            window_ids=("base_forward", "reach"), task_errors_m=errors, fallback_count=0,
                            last_fallback=None, deadline_misses=misses)


def node_status(stamp_ns: int, node: str, seq: int = 0, misses: int = 0) -> NodeStatus:
    return NodeStatus(stamp_ns=stamp_ns, seq=seq, node=node, state="running", rate_hz=100.0, deadline_misses=misses,
                      dropped_messages=0)


def mission_recording(path: Path, n: int = 20, *, period_ns: int = 10_000_000, perturb: float = 0.0,
                      drop_key: str | None = None) -> Path:
    """A small recording with every kind of message: state, commands, window, controller and node status."""
    entries: list[tuple[str, Message | bytes, int]] = []
    for i in range(n):
        t = T0 + i * period_ns
        entries.append((KEYS.state_arm_joints, arm(t, i, q0=0.01 * i), t + 1000))
        entries.append((KEYS.state_base_pose, pose(t, i, x=0.05 * i, y=0.02 * i), t + 2000))
        entries.append((KEYS.cmd_arm_joint_velocity, arm_command(t, i, qd0=0.1 + (perturb if i == 5 else 0.0)),
                        t + 3000))
        entries.append((KEYS.cmd_base_twist, twist(t, i, vx=0.2), t + 4000))
        if i % 5 == 0:
            entries.append((KEYS.plan_tasks, window(t, i // 5), t + 5000))
            status = controller_status(t, i // 5, errors=(1.0 - 0.04 * i, 1.0), misses=i // 10)
            entries.append((KEYS.ctrl_status, status, t + 6000))
            entries.append((KEYS.status("htmpc"), node_status(t, "htmpc", i // 5, misses=i // 10), t + 7000))
            entries.append((KEYS.status("ur10"), node_status(t, "ur10", i // 5), t + 8000))
    if drop_key is not None:
        entries = [e for e in entries if e[0] != drop_key]
    return write_recording(path, entries, foxglove=True)
