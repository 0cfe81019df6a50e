"""Tracking tasks: a point on the robot follows a reference, e = f(q) - r.

Each task contributes the cost J = 1/2 (sum_{k<N} Q |e_k|^2 + P |e_N|^2) (diagonal weights) and, for
lower-priority levels, the lexicographic constraint built from its optimal errors.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import casadi as ca
import numpy as np

from htmpc.errors import ConfigError
from htmpc.model.kinematics import Kinematics
from htmpc.references import Reference


@dataclass(frozen=True)
class TrackingTask(ABC):
    """A point of the robot tracks ``reference``.

    Attributes:
        reference: the reference signal (its dimension must equal the task's).
        stage_weight: Q, diagonal stage weight [1/m^2], scalar or one per dimension.
        terminal_weight: P, diagonal terminal weight [1/m^2].
        preview: sample the reference along the horizon (True) or hold r(t) (waypoint baseline).
        name: label used in status and logs.
    """

    reference: Reference
    stage_weight: float | np.ndarray = 1.0
    terminal_weight: float | np.ndarray = 10.0
    preview: bool = True
    name: str = field(default="")

    dim: int = field(init=False, default=0)
    kind: str = field(init=False, default="")
    coordinates: ClassVar[slice | None] = None
    """The generalised coordinates q[coordinates] that are the tracked point, or None (forward kinematics)."""

    def __post_init__(self) -> None:
        dim = self._dim()
        object.__setattr__(self, "dim", dim)
        object.__setattr__(self, "kind", self._kind())
        if not self.name:
            object.__setattr__(self, "name", self.kind)
        if self.reference.dim != dim:
            raise ConfigError(f"{type(self).__name__}: reference has dim {self.reference.dim}, task needs {dim}")
        for attr in ("stage_weight", "terminal_weight"):
            w = np.broadcast_to(np.asarray(getattr(self, attr), dtype=float), (dim,)).copy()
            if not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ConfigError(f"{type(self).__name__}.{attr}: weights must be finite and >= 0, got {w}")
            object.__setattr__(self, attr, w)

    @classmethod
    @abstractmethod
    def _dim(cls) -> int: ...

    @classmethod
    @abstractmethod
    def _kind(cls) -> str: ...

    @abstractmethod
    def point(self, kin: Kinematics) -> ca.SX:
        """Symbolic tracked point as a function of ``kin.q`` [m]."""

    def horizon_reference(self, t: float, dt: float, horizon: int) -> np.ndarray:
        """Reference samples r(t + k dt), k = 0..N, shape (N+1, dim); held at r(t) without preview."""
        if self.preview:
            return self.reference.sample(t + dt * np.arange(horizon + 1))
        return np.repeat(self.reference.sample(np.array([t])), horizon + 1, axis=0)


@dataclass(frozen=True)
class EEPositionTask(TrackingTask):
    """The end-effector point (0.29 m along tool0 z) tracks a 3-D world position; orientation free."""

    @classmethod
    def _dim(cls) -> int:
        return 3

    @classmethod
    def _kind(cls) -> str:
        return "ee"

    def point(self, kin: Kinematics) -> ca.SX:
        return kin.position("ee")


@dataclass(frozen=True)
class BasePositionTask(TrackingTask):
    """The base (x, y) tracks a planar world position; yaw is free."""

    @classmethod
    def _dim(cls) -> int:
        return 2

    @classmethod
    def _kind(cls) -> str:
        return "base"

    coordinates: ClassVar[slice | None] = slice(0, 2)

    def point(self, kin: Kinematics) -> ca.SX:
        return kin.q[0:2]


@dataclass(frozen=True)
class BasePoseTask(TrackingTask):
    """The base pose (x [m], y [m], yaw [rad]) tracks a world reference (the single-task architecture's base
    task, and its way of holding the base still while the arm works). Weights in [1/m^2 | 1/rad^2]."""

    @classmethod
    def _dim(cls) -> int:
        return 3

    @classmethod
    def _kind(cls) -> str:
        return "base_pose"

    coordinates: ClassVar[slice | None] = slice(0, 3)

    def point(self, kin: Kinematics) -> ca.SX:
        return kin.q[0:3]
