"""The task kinds: what a task tracks, by its wire name, without loading the optimiser.

One table for everyone who names a task kind: the bus messages check a reference's dimension here, the
controller library (:mod:`htmpc.tasks`) binds each kind to the task class that computes its point and
Jacobian, and error messages list the kinds from it. Pure Python; no numpy, CasADi or Pinocchio.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

from stackbase.errors import ConfigError


@dataclass(frozen=True)
class TaskKindSpec:
    """One task kind.

    Attributes:
        name: wire name, as in messages, profiles, statuses and the controller's level keys.
        dim: dimension of the tracked point and of its reference.
        point: the tracked point: a frame of the robot model (``ee``) or the name of a set of
            generalised coordinates (``coordinates`` then gives them).
        coordinates: (start, stop) of the generalised coordinates q[start:stop] that are the tracked
            point, or None when forward kinematics gives it.
        units: units of the point's components, for documentation.
        on_bus: the TaskWindow message carries this kind (the planner sends it); otherwise the kind is
            used inside the controller library only (experiments, warm-up).
    """

    name: str
    dim: int
    point: str
    coordinates: tuple[int, int] | None
    units: str
    on_bus: bool

    def __post_init__(self) -> None:
        if self.coordinates is not None and self.coordinates[1] - self.coordinates[0] != self.dim:
            raise ConfigError(f"task kind {self.name!r}: coordinates {self.coordinates} do not span dim {self.dim}")


EE = TaskKindSpec("ee", 3, "ee", None, "(x, y, z) [m], world frame; orientation free", on_bus=True)
"""The end-effector point (0.29 m along tool0 z) tracks a 3-D world position."""
BASE = TaskKindSpec("base", 2, "base_xy", (0, 2), "(x, y) [m], world frame; yaw free", on_bus=True)
"""The base position tracks a planar world position."""
BASE_POSE = TaskKindSpec("base_pose", 3, "base_pose", (0, 3), "(x [m], y [m], yaw [rad]), world frame",
                         on_bus=True)
"""The base pose tracks a world pose (the single-task architecture's base task, and its hold of the base while
the arm works)."""

TASK_KINDS: Mapping[str, TaskKindSpec] = MappingProxyType({k.name: k for k in (EE, BASE, BASE_POSE)})
"""Every task kind by its wire name."""

TaskKind = Literal["ee", "base", "base_pose"]
"""Wire names of the kinds the bus carries (those with ``on_bus``; a test keeps the two in step)."""

TASK_POINT_DIM: Mapping[str, int] = MappingProxyType({k.name: k.dim for k in TASK_KINDS.values() if k.on_bus})
"""Reference point dimension per task kind the bus carries: EE (x, y, z); base (x, y), its yaw is free; base pose
(x, y, yaw)."""


def task_kind(name: str) -> TaskKindSpec:
    """The kind called ``name``; raises :class:`ConfigError` listing the known kinds."""
    try:
        return TASK_KINDS[name]
    except KeyError:
        raise ConfigError(f"task kind {name!r} unknown; known kinds: {sorted(TASK_KINDS)}") from None
