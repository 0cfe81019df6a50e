"""Typed, immutable, validated messages of the stack, encoded as compact UTF-8 JSON.

Every message is a frozen dataclass whose fields each declare a spec (type, shape, range, description
with units); validation, the JSON encoding and the JSON Schema all derive from those specs.

Wire format: ``{"type": "<ClassName>", "stamp_ns": ..., "seq": ..., <fields>...}``.

Modules: the machinery is :mod:`~htmpc_stack.messages.schema` (field specs, ``Struct``,
``MessageError``) and :mod:`~htmpc_stack.messages.message` (``Message``, the registry, ``decode``,
``schema_json``); :mod:`~htmpc_stack.messages.fields` holds the plausibility bounds and the shared
field types; the message types are grouped by concern in ``state``, ``commands``, ``plan``, ``status``
and ``plant``. Import from this package: ``from htmpc_stack.messages import TaskWindow``.
"""

from htmpc_stack.messages.commands import ArmJointVelocityCommand, BaseTwistCommand
from htmpc_stack.messages.fields import (
    ANGLE,
    ANGLE_BOUND_RAD,
    ARM_DOF,
    BASE_SPEED,
    BASE_SPEED_BOUND_M_S,
    BASE_YAW_RATE,
    BASE_YAW_RATE_BOUND_RAD_S,
    COORDINATE,
    DURATION,
    DURATION_BOUND_S,
    JOINT_POSITIONS,
    JOINT_SPEED_BOUND_RAD_S,
    JOINT_VELOCITIES,
    MAX_REFERENCE_SAMPLES,
    MAX_WINDOW_TASKS,
    NAME,
    QUATERNION_NORM_TOL,
    SOURCE_STAMP,
    WORLD_BOUND_M,
)
from htmpc_stack.messages.message import (
    COUNT,
    ENCODING,
    MAX_PAYLOAD_BYTES,
    MESSAGE_TYPES,
    SCHEMA_ENCODING,
    STAMP,
    M,
    Message,
    decode,
    schema_json,
)
from htmpc_stack.messages.plan import TASK_POINT_DIM, PlanProgress, Task, TaskKind, TaskReference, TaskWindow
from htmpc_stack.messages.plant import EmulatorControl, PlantBaseState, PlantStepAck, PlantStepRequest
from htmpc_stack.messages.schema import (
    INT64_MAX,
    Array,
    Float,
    Int,
    MessageError,
    Nested,
    Opt,
    Spec,
    Str,
    Struct,
    spec,
)
from htmpc_stack.messages.state import (
    TRANSMIT_STAMP,
    ArmJointState,
    BaseOdometry,
    BasePose,
    StateEpoch,
    TrackedBody,
)
from htmpc_stack.messages.status import ControllerStatus, NodeState, NodeStatus, clip_detail

__all__ = [
    "ANGLE",
    "ANGLE_BOUND_RAD",
    "ARM_DOF",
    "BASE_SPEED",
    "BASE_SPEED_BOUND_M_S",
    "BASE_YAW_RATE",
    "BASE_YAW_RATE_BOUND_RAD_S",
    "COORDINATE",
    "COUNT",
    "DURATION",
    "DURATION_BOUND_S",
    "ENCODING",
    "INT64_MAX",
    "JOINT_POSITIONS",
    "JOINT_SPEED_BOUND_RAD_S",
    "JOINT_VELOCITIES",
    "M",
    "MAX_PAYLOAD_BYTES",
    "MAX_REFERENCE_SAMPLES",
    "MAX_WINDOW_TASKS",
    "MESSAGE_TYPES",
    "NAME",
    "QUATERNION_NORM_TOL",
    "SCHEMA_ENCODING",
    "SOURCE_STAMP",
    "STAMP",
    "TASK_POINT_DIM",
    "TRANSMIT_STAMP",
    "WORLD_BOUND_M",
    "ArmJointState",
    "ArmJointVelocityCommand",
    "Array",
    "BaseOdometry",
    "BasePose",
    "BaseTwistCommand",
    "ControllerStatus",
    "Float",
    "Int",
    "Message",
    "MessageError",
    "Nested",
    "NodeState",
    "NodeStatus",
    "EmulatorControl",
    "clip_detail",
    "Opt",
    "PlanProgress",
    "PlantBaseState",
    "PlantStepAck",
    "PlantStepRequest",
    "TaskReference",
    "Spec",
    "StateEpoch",
    "Str",
    "Struct",
    "Task",
    "TaskKind",
    "TaskWindow",
    "TrackedBody",
    "decode",
    "schema_json",
    "spec",
]
