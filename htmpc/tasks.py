"""Tracking tasks: a point on the robot follows a reference, e = f(q) - r.

Each task contributes the cost J = 1/2 (sum_{k<N} Q |e_k|^2 + P |e_N|^2) (diagonal weights) and, for
lower-priority levels, the lexicographic constraint built from its optimal errors.

Each task class declares its kind from the table :mod:`mm_description.task_kinds` (wire name, dimension,
tracked point) and owns its tracked point f(q), symbolic (for the MPC and the HTIDKC kinematics) and
numeric (for errors), and its Jacobian ∂f/∂q. :data:`TASK_TYPES` maps every wire name to its class;
nothing else compares kind strings.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import ClassVar

import casadi as ca
import numpy as np

from htmpc.errors import ConfigError
from htmpc.model.kinematics import Kinematics
from htmpc.model.robot import RobotModel
from htmpc.references import Reference
from mm_description.task_kinds import BASE, BASE_POSE, EE, TaskKindSpec


@dataclass(frozen=True)
class TrackingTask(ABC):
    """A point of the robot tracks ``reference``.

    Attributes:
        reference: the reference signal (its dimension must equal the task's).
        stage_weight: Q, diagonal stage weight [1/m^2], scalar or one per dimension.
        terminal_weight: P, diagonal terminal weight [1/m^2].
        preview: sample the reference along the horizon (True) or hold r(t) (waypoint baseline).
        name: label used in status and logs (default: the kind's wire name).
        lex_scale: factor on the controller's lexicographic tolerance delta for the constraint this task
            imposes on the tasks below it (1: the controller's delta; smaller: the task gives way less to
            them, e.g. an EE held at a person while the base moves on; 0: not at all).

    A subclass sets ``spec``; ``kind``, ``dim`` and ``coordinates`` follow from it.
    """

    reference: Reference
    stage_weight: float | np.ndarray = 1.0
    terminal_weight: float | np.ndarray = 10.0
    preview: bool = True
    name: str = field(default="")
    lex_scale: float = 1.0

    spec: ClassVar[TaskKindSpec]
    """The task's kind (:mod:`mm_description.task_kinds`)."""
    kind: ClassVar[str]
    """Wire name of the kind (``spec.name``)."""
    dim: ClassVar[int]
    """Dimension of the tracked point (``spec.dim``)."""
    coordinates: ClassVar[slice | None]
    """The generalised coordinates q[coordinates] that are the tracked point, or None (forward kinematics)."""

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        spec = cls.__dict__.get("spec")
        if spec is not None:
            cls.kind, cls.dim = spec.name, spec.dim
            cls.coordinates = slice(*spec.coordinates) if spec.coordinates is not None else None

    def __post_init__(self) -> None:
        if not hasattr(type(self), "spec"):
            raise ConfigError(f"{type(self).__name__} declares no task kind (spec); use one of {sorted(TASK_TYPES)}")
        dim = self.dim
        if not self.name:
            object.__setattr__(self, "name", self.kind)
        if not (np.isfinite(self.lex_scale) and self.lex_scale >= 0):
            raise ConfigError(f"{type(self).__name__}.lex_scale must be a finite number >= 0, got {self.lex_scale}")
        if self.reference.dim != dim:
            raise ConfigError(f"{type(self).__name__}: reference has dim {self.reference.dim}, task needs {dim}")
        for attr in ("stage_weight", "terminal_weight"):
            w = np.broadcast_to(np.asarray(getattr(self, attr), dtype=float), (dim,)).copy()
            if not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ConfigError(f"{type(self).__name__}.{attr}: weights must be finite and >= 0, got {w}")
            object.__setattr__(self, attr, w)

    @classmethod
    @abstractmethod
    def point(cls, kin: Kinematics) -> ca.SX:
        """Symbolic tracked point f(q) as a function of ``kin.q`` (dim) [m | rad]."""

    @classmethod
    def jacobian(cls, kin: Kinematics) -> ca.SX:
        """Symbolic ∂f/∂q (dim, 9) [m/m | m/rad | rad/rad]."""
        return ca.jacobian(cls.point(kin), kin.q)

    @classmethod
    @abstractmethod
    def measured_point(cls, robot: RobotModel, q: np.ndarray) -> np.ndarray:
        """Numeric tracked point f(q) at the configuration ``q`` (9) (dim) [m | rad]."""

    def error(self, robot: RobotModel, q: np.ndarray, t: float) -> float:
        """Tracking error |f(q) - r(t)| at the configuration ``q`` and time ``t`` [s] [m | rad]."""
        return float(np.linalg.norm(self.measured_point(robot, q) - self.reference.at(t)))

    def horizon_reference(self, t: float, dt: float, horizon: int) -> np.ndarray:
        """Reference samples r(t + k dt), k = 0..N, shape (N+1, dim); held at r(t) without preview."""
        if self.preview:
            return self.reference.sample(t + dt * np.arange(horizon + 1))
        return np.repeat(self.reference.sample(np.array([t])), horizon + 1, axis=0)


@dataclass(frozen=True)
class FrameTask(TrackingTask):
    """A task whose tracked point is the origin of a frame of the robot model (``spec.point``)."""

    @classmethod
    def point(cls, kin: Kinematics) -> ca.SX:
        return kin.position(cls.spec.point)

    @classmethod
    def measured_point(cls, robot: RobotModel, q: np.ndarray) -> np.ndarray:
        return robot.frame_position(q, cls.spec.point)


@dataclass(frozen=True)
class CoordinateTask(TrackingTask):
    """A task whose tracked point is a set of generalised coordinates, q[coordinates]."""

    coordinates: ClassVar[slice]

    @classmethod
    def point(cls, kin: Kinematics) -> ca.SX:
        return kin.q[cls.coordinates]

    @classmethod
    def measured_point(cls, robot: RobotModel, q: np.ndarray) -> np.ndarray:
        return q[cls.coordinates]


@dataclass(frozen=True)
class EEPositionTask(FrameTask):
    """The end-effector point (0.29 m along tool0 z) tracks a 3-D world position; orientation free."""

    spec: ClassVar[TaskKindSpec] = EE


@dataclass(frozen=True)
class BasePositionTask(CoordinateTask):
    """The base (x, y) tracks a planar world position; yaw is free."""

    spec: ClassVar[TaskKindSpec] = BASE


@dataclass(frozen=True)
class BasePoseTask(CoordinateTask):
    """The base pose (x [m], y [m], yaw [rad]) tracks a world reference (the single-task architecture's base
    task, and its way of holding the base still while the arm works). Weights in [1/m^2 | 1/rad^2]."""

    spec: ClassVar[TaskKindSpec] = BASE_POSE


TASK_TYPES: Mapping[str, type[TrackingTask]] = MappingProxyType(
    {cls.kind: cls for cls in (EEPositionTask, BasePositionTask, BasePoseTask)})
"""The task class of every kind, by wire name (one per entry of :data:`mm_description.task_kinds.TASK_KINDS`)."""


def task_type(kind: str) -> type[TrackingTask]:
    """The task class of the kind ``kind``; raises :class:`ConfigError` listing the known kinds."""
    try:
        return TASK_TYPES[kind]
    except KeyError:
        raise ConfigError(f"task kind {kind!r} unknown; known kinds: {sorted(TASK_TYPES)}") from None
