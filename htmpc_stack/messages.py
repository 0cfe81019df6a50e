"""Typed, immutable, validated messages of the stack, encoded as compact UTF-8 JSON.

Every message is a frozen dataclass whose fields each declare a :class:`Spec` (type, shape, range,
description with units). One generic mechanism derives from those specs the validation (run on
construction, so an invalid message can be neither decoded nor built and sent), the JSON encoding
and the JSON Schema (draft 2020-12) that the recorder writes into MCAP files for Foxglove.

Wire format: ``{"type": "<ClassName>", "stamp_ns": ..., "seq": ..., <fields>...}``. ``stamp_ns`` is
the stack clock [ns since the Unix epoch]: wall time when the plant runs in real time, the plant's
simulated time in lockstep. ``seq`` counts the messages of one publisher from 0.

The range bounds below are plausibility bounds: a value beyond them is corrupt, not merely fast.
The drivers enforce the real joint, velocity and acceleration limits.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
import re
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal, TypeVar, cast, get_args

import numpy as np

from htmpc_stack.keys import NAME_PATTERN
from mm_description.task_kinds import TASK_POINT_DIM, TaskKind

ENCODING = "json"
"""MCAP message encoding of every message."""
SCHEMA_ENCODING = "jsonschema"
"""MCAP schema encoding of :func:`schema_json`."""
MAX_PAYLOAD_BYTES = 8 * 2**20
"""Payloads larger than this are rejected before parsing [bytes]."""

TAU = 2 * math.pi
ARM_DOF = 6
"""UR10 joints."""

# Hardware figures the plausibility bounds derive from (REFERENCE.md; UR10 data sheet).
_UR10_JOINT_RANGE_RAD = TAU  # every joint turns ±2π
_UR10_MAX_JOINT_SPEED_RAD_S = math.pi  # wrist joints 180 °/s; base and shoulder 120 °/s
_RIDGEBACK_SPEED_M_S = 1.1
_RIDGEBACK_YAW_RATE_RAD_S = 2.0
_BASE_POSITION_BOUND_M = 10.0  # HTMPC base x, y bounds

ANGLE_BOUND_RAD = 2 * _UR10_JOINT_RANGE_RAD
"""|joint angle| and |yaw| [rad]."""
JOINT_SPEED_BOUND_RAD_S = 2 * _UR10_MAX_JOINT_SPEED_RAD_S
"""|joint velocity| [rad/s]."""
BASE_SPEED_BOUND_M_S = 2 * _RIDGEBACK_SPEED_M_S
"""|vx|, |vy| of the base [m/s]."""
BASE_YAW_RATE_BOUND_RAD_S = 2 * _RIDGEBACK_YAW_RATE_RAD_S
"""|wz| of the base [rad/s]."""
WORLD_BOUND_M = 10 * _BASE_POSITION_BOUND_M
"""|world coordinate| [m]."""
DURATION_BOUND_S = 3600.0
"""Longest trajectory, hold time or other duration carried in a message [s]."""
MAX_WINDOW_TASKS = 8
"""Most tasks in one task window."""
MAX_REFERENCE_SAMPLES = 20_000
"""Most samples in one reference trajectory (200 s at 0.01 s)."""
QUATERNION_NORM_TOL = 1e-3
"""Allowed deviation of a quaternion's norm from 1."""
INT64_MAX = 2**63 - 1


class MessageError(ValueError):
    """A message that fails decoding or validation; the text names the offending field.

    ``field`` is the dotted path inside the message (e.g. ``tasks[0].reference.t_s[3]``),
    ``reason`` what is wrong with it.
    """

    def __init__(self, field: str, reason: str, owner: str = "") -> None:
        self.field = field
        self.reason = reason
        self.owner = owner
        where = ".".join(part for part in (owner, field) if part)
        super().__init__(f"{where}: {reason}" if where else reason)


# ---------------------------------------------------------------------------------------------
# Field specs: each validates and normalises a value, encodes it and describes it as JSON Schema.


class Spec(ABC):
    """Type, shape and range of one field."""

    @abstractmethod
    def parse(self, value: object, path: str) -> Any:
        """Return ``value`` normalised (e.g. a list becomes a tuple), or raise MessageError at ``path``."""

    def to_json(self, value: Any) -> Any:
        return value

    @abstractmethod
    def schema(self) -> dict[str, Any]:
        """JSON Schema of the field's JSON value."""


@dataclass(frozen=True)
class Int(Spec):
    """An integer in [lo, hi]."""

    lo: int = 0
    hi: int = INT64_MAX

    def parse(self, value: object, path: str) -> int:
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise MessageError(path, f"expected an integer, got {_describe(value)}")
        number = int(value)
        if not self.lo <= number <= self.hi:
            raise MessageError(path, f"{number} is outside [{self.lo}, {self.hi}]")
        return number

    def schema(self) -> dict[str, Any]:
        return {"type": "integer", "minimum": self.lo, "maximum": self.hi}


@dataclass(frozen=True)
class Float(Spec):
    """A finite number in [lo, hi]; integers are accepted and converted."""

    lo: float
    hi: float

    def parse(self, value: object, path: str) -> float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise MessageError(path, f"expected a number, got {_describe(value)}")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            raise MessageError(path, f"{number} is not finite")
        if not self.lo <= number <= self.hi:
            raise MessageError(path, f"{number} is outside [{self.lo}, {self.hi}]")
        return number

    def schema(self) -> dict[str, Any]:
        return {"type": "number", "minimum": self.lo, "maximum": self.hi}


@dataclass(frozen=True)
class Str(Spec):
    """A string: one of ``choices`` if given, else a full match of ``pattern``."""

    pattern: str = r"[^\x00-\x1f]{0,200}"
    choices: tuple[str, ...] = ()

    def parse(self, value: object, path: str) -> str:
        if not isinstance(value, str):
            raise MessageError(path, f"expected a string, got {_describe(value)}")
        if self.choices and value not in self.choices:
            raise MessageError(path, f"{_clip(value)} is not one of {', '.join(map(repr, self.choices))}")
        if not self.choices and re.fullmatch(self.pattern, value) is None:
            raise MessageError(path, f"{_clip(value)} does not match {self.pattern!r}")
        return value

    def schema(self) -> dict[str, Any]:
        if self.choices:
            return {"type": "string", "enum": list(self.choices)}
        return {"type": "string", "pattern": f"^(?:{self.pattern})$"}


@dataclass(frozen=True)
class Opt(Spec):
    """``item`` or ``None`` (JSON ``null``)."""

    item: Spec

    def parse(self, value: object, path: str) -> Any:
        return None if value is None else self.item.parse(value, path)

    def to_json(self, value: Any) -> Any:
        return None if value is None else self.item.to_json(value)

    def schema(self) -> dict[str, Any]:
        schema = self.item.schema()
        schema["type"] = [schema["type"], "null"]
        if "enum" in schema:
            schema["enum"] = [*schema["enum"], None]
        return schema


@dataclass(frozen=True)
class Array(Spec):
    """A sequence (list, tuple, NumPy array) of ``min_len``..``max_len`` items, stored as a tuple."""

    item: Spec
    min_len: int
    max_len: int

    def parse(self, value: object, path: str) -> tuple[Any, ...]:
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, list | tuple):
            raise MessageError(path, f"expected an array, got {_describe(value)}")
        if not self.min_len <= len(value) <= self.max_len:
            expected = self.min_len if self.min_len == self.max_len else f"{self.min_len}-{self.max_len}"
            raise MessageError(path, f"expected {expected} items, got {len(value)}")
        return tuple(self.item.parse(item, f"{path}[{i}]") for i, item in enumerate(value))

    def to_json(self, value: tuple[Any, ...]) -> list[Any]:
        return [self.item.to_json(item) for item in value]

    def schema(self) -> dict[str, Any]:
        return {
            "type": "array",
            "items": self.item.schema(),
            "minItems": self.min_len,
            "maxItems": self.max_len,
        }


@dataclass(frozen=True)
class Nested(Spec):
    """A nested :class:`Struct`, given as an instance or as its JSON object."""

    cls: type[Struct]

    def parse(self, value: object, path: str) -> Struct:
        if isinstance(value, self.cls):
            return value
        try:
            return self.cls._from_json(value)
        except MessageError as error:
            raise MessageError(".".join(p for p in (path, error.field) if p), error.reason) from None

    def to_json(self, value: Struct) -> dict[str, Any]:
        return value.to_json()

    def schema(self) -> dict[str, Any]:
        return self.cls.json_schema()


def spec(field_spec: Spec, description: str, default: Any = dataclasses.MISSING) -> Any:
    """Declare a message field: its spec and a description with units (shown in the schema).

    A ``default`` only lets Python code omit the field; the wire format always carries it.
    """
    return dataclasses.field(default=default, metadata={"spec": field_spec, "description": description})


def _describe(value: object) -> str:
    return "null" if value is None else type(value).__name__


def _clip(text: str, limit: int = 40) -> str:
    """``repr(text)``, shortened: error messages end up in logs."""
    return repr(text) if len(text) <= limit else f"{text[:limit]!r}... ({len(text)} characters)"


# ---------------------------------------------------------------------------------------------
# The generic mechanism.


@dataclass(frozen=True, kw_only=True)
class Struct:
    """A frozen dataclass whose fields are all declared with :func:`spec`; validated on construction.

    Subclasses add cross-field invariants in :meth:`_check`.
    """

    def __post_init__(self) -> None:
        try:
            for name, field_spec, _ in _fields(type(self)):
                object.__setattr__(self, name, field_spec.parse(getattr(self, name), name))
            self._check()
        except MessageError as error:
            raise MessageError(error.field, error.reason, type(self).__name__) from None

    def _check(self) -> None:
        """Raise MessageError if the fields, each valid, are inconsistent together."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object of this value."""
        return {name: field_spec.to_json(getattr(self, name)) for name, field_spec, _ in _fields(type(self))}

    @classmethod
    def _from_json(cls, obj: object) -> Struct:
        owner = cls.__name__
        if not isinstance(obj, dict):
            raise MessageError("", f"expected an object, got {_describe(obj)}", owner)
        names = [name for name, _, _ in _fields(cls)]
        for name in names:
            if name not in obj:
                raise MessageError(name, "missing", owner)
        for name in obj:
            if name not in names:
                raise MessageError(name[:64], f"unexpected field; expected {', '.join(names)}", owner)
        return cls(**obj)

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """JSON Schema (draft 2020-12) of the JSON object of this type."""
        properties = {}
        for name, field_spec, description in _fields(cls):
            properties[name] = {**field_spec.schema(), "description": description}
        return {
            "title": cls.__name__,
            "description": _summary(cls),
            "type": "object",
            "properties": properties,
            "required": list(properties),
            "additionalProperties": False,
        }


_FIELDS: dict[type[Struct], tuple[tuple[str, Spec, str], ...]] = {}


def _fields(cls: type[Struct]) -> tuple[tuple[str, Spec, str], ...]:
    """(name, spec, description) of every field of ``cls``, checked once per class."""
    fields = _FIELDS.get(cls)
    if fields is None:
        params = getattr(cls, "__dataclass_params__", None)
        if params is None or not params.frozen or "__dataclass_fields__" not in vars(cls):
            raise TypeError(f"{cls.__name__} must be decorated with @dataclass(frozen=True, kw_only=True)")
        for field in dataclasses.fields(cls):
            if "spec" not in field.metadata:
                raise TypeError(f"{cls.__name__}.{field.name} must be declared with spec(...)")
        fields = tuple((f.name, f.metadata["spec"], f.metadata["description"]) for f in dataclasses.fields(cls))
        _FIELDS[cls] = fields
    return fields


def _summary(cls: type) -> str:
    return (cls.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")


# ---------------------------------------------------------------------------------------------
# Field types shared by several messages.

STAMP = Int()
COUNT = Int()
NAME = Str(pattern=NAME_PATTERN.pattern)
JOINT_POSITIONS = Array(Float(-ANGLE_BOUND_RAD, ANGLE_BOUND_RAD), ARM_DOF, ARM_DOF)
JOINT_VELOCITIES = Array(Float(-JOINT_SPEED_BOUND_RAD_S, JOINT_SPEED_BOUND_RAD_S), ARM_DOF, ARM_DOF)
BASE_SPEED = Float(-BASE_SPEED_BOUND_M_S, BASE_SPEED_BOUND_M_S)
BASE_YAW_RATE = Float(-BASE_YAW_RATE_BOUND_RAD_S, BASE_YAW_RATE_BOUND_RAD_S)
COORDINATE = Float(-WORLD_BOUND_M, WORLD_BOUND_M)
ANGLE = Float(-ANGLE_BOUND_RAD, ANGLE_BOUND_RAD)
DURATION = Float(0.0, DURATION_BOUND_S)
NodeState = Literal["starting", "running", "degraded", "stopping"]


_REGISTRY: dict[str, type[Message]] = {}
MESSAGE_TYPES: Mapping[str, type[Message]] = MappingProxyType(_REGISTRY)
"""Every message type by its wire name (the class name)."""


@dataclass(frozen=True, kw_only=True)
class Message(Struct):
    """A top-level message: stamped, sequenced, registered under its class name."""

    stamp_ns: int = spec(STAMP, "time of the data, stack clock [ns since the Unix epoch]")
    seq: int = spec(COUNT, "sequence number of this message from its publisher, from 0")

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls.__name__ in _REGISTRY:
            raise TypeError(f"message type {cls.__name__} is defined twice")
        _REGISTRY[cls.__name__] = cls

    def encode(self) -> bytes:
        """Compact UTF-8 JSON bytes, ``type`` first."""
        obj = {"type": type(self).__name__, **self.to_json()}
        return json.dumps(obj, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        schema = super().json_schema()
        schema["properties"] = {
            "type": {"const": cls.__name__, "description": "message type name"},
            **schema["properties"],
        }
        schema["required"] = ["type", *schema["required"]]
        return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema}


M = TypeVar("M", bound=Message)


def decode(payload: bytes | bytearray | memoryview, expected_type: type[M]) -> M:
    """Parse and validate a payload as ``expected_type`` (``Message`` accepts any registered type).

    Raises MessageError for anything but a valid message of that type: bytes that are not UTF-8
    JSON, non-finite numbers (``NaN``, ``Infinity``), duplicate, missing or extra fields, another
    type name, wrong shapes and out-of-range values.
    """
    owner = expected_type.__name__
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise MessageError("", f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}", owner)
    try:
        obj = json.loads(bytes(payload).decode("utf-8"), parse_constant=_reject_constant, object_pairs_hook=_object)
    except MessageError as error:
        raise MessageError(error.field, error.reason, owner) from None
    except UnicodeDecodeError as error:
        raise MessageError("", f"payload is not UTF-8 ({error.reason} at byte {error.start})", owner) from None
    except (ValueError, RecursionError) as error:  # JSONDecodeError, oversized integer literals, deep nesting
        raise MessageError("", f"payload is not valid JSON ({error})", owner) from None
    if not isinstance(obj, dict):
        raise MessageError("", f"expected a JSON object, got {_describe(obj)}", owner)
    if "type" not in obj:
        raise MessageError("type", "missing", owner)
    type_name = obj.pop("type")
    cls = _REGISTRY.get(type_name) if isinstance(type_name, str) else None
    if cls is None:
        raise MessageError("type", f"unknown message type {type_name!r}; known: {', '.join(_REGISTRY)}", owner)
    if not issubclass(cls, expected_type):
        raise MessageError("type", f"expected {owner}, got {type_name}", owner)
    return cast(M, cls._from_json(obj))


def _reject_constant(name: str) -> None:
    raise MessageError("", f"{name} is not a finite number")


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj: dict[str, Any] = {}
    for key, value in pairs:
        if key in obj:
            raise MessageError(key, "duplicate field")
        obj[key] = value
    return obj


def schema_json(cls: type[Message]) -> bytes:
    """The schema as UTF-8 JSON bytes: MCAP ``register_schema(cls.__name__, SCHEMA_ENCODING, ...)``."""
    return json.dumps(cls.json_schema(), separators=(",", ":")).encode()


# ---------------------------------------------------------------------------------------------
# State and commands.

SOURCE_STAMP = ("provenance: stamp_ns of the newest state sample the plan behind this was computed from "
                "[ns, stack clock], 0 = none")


@dataclass(frozen=True, kw_only=True)
class ArmJointState(Message):
    """Measured UR10 joint positions and velocities, base joint first."""

    q: tuple[float, ...] = spec(JOINT_POSITIONS, "joint positions [rad]")
    qd: tuple[float, ...] = spec(JOINT_VELOCITIES, "joint velocities [rad/s]")


@dataclass(frozen=True, kw_only=True)
class ArmJointVelocityCommand(Message):
    """Commanded UR10 joint velocities, base joint first."""

    qd: tuple[float, ...] = spec(JOINT_VELOCITIES, "joint velocities [rad/s]")
    source_stamp_ns: int = spec(STAMP, SOURCE_STAMP, default=0)


@dataclass(frozen=True, kw_only=True)
class BaseTwistCommand(Message):
    """Commanded base twist in the base frame."""

    vx: float = spec(BASE_SPEED, "forward velocity [m/s]")
    vy: float = spec(BASE_SPEED, "leftward velocity [m/s]")
    wz: float = spec(BASE_YAW_RATE, "yaw rate [rad/s]")
    source_stamp_ns: int = spec(STAMP, SOURCE_STAMP, default=0)


@dataclass(frozen=True, kw_only=True)
class BaseOdometry(Message):
    """Wheel-odometry twist of the base in the base frame, with the pose integrated from it if known.

    The pose fields are all numbers or all ``None``.
    """

    vx: float = spec(BASE_SPEED, "measured forward velocity [m/s]")
    vy: float = spec(BASE_SPEED, "measured leftward velocity [m/s]")
    wz: float = spec(BASE_YAW_RATE, "measured yaw rate [rad/s]")
    x: float | None = spec(Opt(COORDINATE), "integrated x in the odometry frame [m], or null")
    y: float | None = spec(Opt(COORDINATE), "integrated y in the odometry frame [m], or null")
    yaw: float | None = spec(Opt(ANGLE), "integrated yaw in the odometry frame [rad], or null")

    def _check(self) -> None:
        if len({self.x is None, self.y is None, self.yaw is None}) > 1:
            raise MessageError("x", "x, y and yaw must be all numbers or all null")


TRANSMIT_STAMP = ("when the motion-capture bridge sent this frame [ns, stack clock], 0 = unknown; stamp_ns is "
                  "its capture time (in lockstep: the simulated time of the plant state that released it)")


@dataclass(frozen=True, kw_only=True)
class BasePose(Message):
    """Motion-capture pose of the base in the world frame."""

    x: float = spec(COORDINATE, "x [m]")
    y: float = spec(COORDINATE, "y [m]")
    yaw: float = spec(ANGLE, "yaw about world z [rad]")
    transmit_stamp_ns: int = spec(STAMP, TRANSMIT_STAMP, default=0)


@dataclass(frozen=True, kw_only=True)
class TrackedBody(Message):
    """Motion-capture pose of a tracked body (person, object) in the world frame."""

    name: str = spec(NAME, "body name, as in its key")
    position: tuple[float, ...] = spec(Array(COORDINATE, 3, 3), "position (x, y, z) [m]")
    quaternion: tuple[float, ...] = spec(Array(Float(-1.0, 1.0), 4, 4), "orientation (x, y, z, w), unit norm")
    transmit_stamp_ns: int = spec(STAMP, TRANSMIT_STAMP, default=0)

    def _check(self) -> None:
        norm = math.hypot(*self.quaternion)
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            raise MessageError("quaternion", f"norm {norm:.6g} is not 1 (±{QUATERNION_NORM_TOL})")


# ---------------------------------------------------------------------------------------------
# Planning.


@dataclass(frozen=True, kw_only=True)
class Reference(Struct):
    """Piecewise-linear position reference in the world frame, held outside its sample times.

    Before its first sample the reference is that sample, after its last the last one, so a
    single sample is a fixed waypoint: see :meth:`waypoint`.
    """

    start_ns: int = spec(STAMP, "stack-clock time at which t_s = 0 [ns]")
    t_s: tuple[float, ...] = spec(
        Array(DURATION, 1, MAX_REFERENCE_SAMPLES), "sample times after start_ns, strictly increasing [s]"
    )
    points: tuple[tuple[float, ...], ...] = spec(
        Array(Array(COORDINATE, 2, 3), 1, MAX_REFERENCE_SAMPLES),
        "sample positions, one per time, (x, y) or (x, y, z) [m]",
    )

    @classmethod
    def waypoint(cls, position: Sequence[float] | np.ndarray) -> Reference:
        """A fixed target position (x, y) or (x, y, z) [m]."""
        return cls(start_ns=0, t_s=(0.0,), points=(tuple(position),))

    @property
    def dim(self) -> int:
        """Dimension of the points: 2 (x, y) or 3 (x, y, z)."""
        return len(self.points[0])

    def _check(self) -> None:
        if len(self.points) != len(self.t_s):
            raise MessageError("points", f"{len(self.points)} points for {len(self.t_s)} times")
        for i, point in enumerate(self.points):
            if len(point) != self.dim:
                raise MessageError(f"points[{i}]", f"has {len(point)} coordinates, points[0] has {self.dim}")
        for i in range(1, len(self.t_s)):
            if self.t_s[i] <= self.t_s[i - 1]:
                raise MessageError(f"t_s[{i}]", f"{self.t_s[i]} is not after t_s[{i - 1}] = {self.t_s[i - 1]}")


@dataclass(frozen=True, kw_only=True)
class Task(Struct):
    """One task of the sequence: drive the end effector or the base along a reference."""

    id: str = spec(NAME, "task id, unique within the plan")
    kind: TaskKind = spec(Str(choices=get_args(TaskKind)), "controlled point: 'ee' (x, y, z) or 'base' (x, y)")
    reference: Reference = spec(Nested(Reference), "position reference of the controlled point")
    tolerance_m: float = spec(Float(0.0, 10.0), "completion tolerance on the position error [m]")
    hold_s: float = spec(DURATION, "time the error must stay within tolerance to complete [s]")

    def _check(self) -> None:
        if self.reference.dim != TASK_POINT_DIM[self.kind]:
            raise MessageError(
                "reference",
                f"kind {self.kind!r} needs {TASK_POINT_DIM[self.kind]}-D points, got {self.reference.dim}-D",
            )


@dataclass(frozen=True, kw_only=True)
class TaskWindow(Message):
    """The tasks the controller sees: plan tasks l_o .. l_o + L - 1, highest priority first."""

    l_o: int = spec(COUNT, "plan index of tasks[0], the window start")
    tasks: tuple[Task, ...] = spec(
        Array(Nested(Task), 0, MAX_WINDOW_TASKS), "the window, in sequence order; empty: hold still"
    )

    def _check(self) -> None:
        ids = [task.id for task in self.tasks]
        for i, task_id in enumerate(ids):
            if task_id in ids[:i]:
                raise MessageError(f"tasks[{i}].id", f"{task_id!r} is already used by tasks[{ids.index(task_id)}]")


@dataclass(frozen=True, kw_only=True)
class PlanProgress(Message):
    """Where the planner is in its task sequence."""

    l_o: int = spec(COUNT, "plan index of the active task; n_tasks once the plan is done")
    n_tasks: int = spec(COUNT, "tasks in the plan")
    task_id: str | None = spec(Opt(NAME), "id of the active task, or null once the plan is done")
    held_s: float = spec(DURATION, "time the active task has been within tolerance [s]")
    elapsed_s: float = spec(DURATION, "time since the plan started; its duration once done [s]", default=0.0)

    @property
    def done(self) -> bool:
        """True once every task of the plan is complete."""
        return self.l_o == self.n_tasks

    def _check(self) -> None:
        if self.l_o > self.n_tasks:
            raise MessageError("l_o", f"{self.l_o} is past the last of {self.n_tasks} tasks")
        if (self.task_id is None) != self.done:
            raise MessageError("task_id", "must be null exactly when the plan is done (l_o == n_tasks)")


@dataclass(frozen=True, kw_only=True)
class ControllerStatus(Message):
    """Health of the controller after a control step."""

    solve_time_ms: float = spec(Float(0.0, 60_000.0), "wall time of the last solve [ms]")
    window_ids: tuple[str, ...] = spec(Array(NAME, 0, MAX_WINDOW_TASKS), "ids of the window tasks solved for")
    task_errors_m: tuple[float, ...] = spec(
        Array(Float(0.0, 2 * WORLD_BOUND_M), 0, MAX_WINDOW_TASKS), "position error of each window task [m]"
    )
    fallback_count: int = spec(COUNT, "solves replaced by the fallback since start")
    last_fallback: str | None = spec(Opt(Str()), "reason for the last fallback, or null if none yet")
    deadline_misses: int = spec(COUNT, "control ticks that overran their period since start")
    source_stamp_ns: int = spec(STAMP, SOURCE_STAMP, default=0)

    def _check(self) -> None:
        if len(self.task_errors_m) != len(self.window_ids):
            raise MessageError(
                "task_errors_m", f"{len(self.task_errors_m)} errors for {len(self.window_ids)} window tasks"
            )


# ---------------------------------------------------------------------------------------------
# Nodes and lockstep simulation.


@dataclass(frozen=True, kw_only=True)
class NodeStatus(Message):
    """Periodic health report of a node's loop."""

    node: str = spec(NAME, "node name, as in its key")
    state: NodeState = spec(Str(choices=get_args(NodeState)), "lifecycle state")
    rate_hz: float = spec(Float(0.0, 1e5), "measured loop rate over the last status period [Hz]")
    deadline_misses: int = spec(COUNT, "loop ticks whose work overran the period since start")
    dropped_messages: int = spec(COUNT, "received payloads rejected by decoding or validation since start")


@dataclass(frozen=True, kw_only=True)
class PlantStepRequest(Message):
    """Lockstep: advance the simulated plant by ``duration_ns``, then acknowledge."""

    duration_ns: int = spec(Int(1, 10**10), "simulated time to advance [ns]")
    commands_stamp_ns: int = spec(
        STAMP, "step only once both plant commands are stamped at least this [ns]: the commands computed for "
        "the current instant have arrived; 0 steps at once", default=0)


@dataclass(frozen=True, kw_only=True)
class PlantStepAck(Message):
    """Lockstep: the plant has stepped; ``stamp_ns`` is its simulated time after the step."""

    request_seq: int = spec(COUNT, "seq of the PlantStepRequest acknowledged")


@dataclass(frozen=True, kw_only=True)
class PlantBaseState(Message):
    """Simulated plant: true base pose in the world frame and true twist in the base frame.

    Read only by the sim backends (wheel odometry, motion capture); the stack sees their outputs.
    """

    x: float = spec(COORDINATE, "x in the world [m]")
    y: float = spec(COORDINATE, "y in the world [m]")
    yaw: float = spec(Float(-math.pi, math.pi), "heading about world z, wrapped to [-pi, pi] [rad]")
    vx: float = spec(BASE_SPEED, "forward velocity in the base frame [m/s]")
    vy: float = spec(BASE_SPEED, "leftward velocity in the base frame [m/s]")
    wz: float = spec(BASE_YAW_RATE, "yaw rate [rad/s]")
