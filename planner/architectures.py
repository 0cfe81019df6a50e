"""Task sequences of the paper's two architectures, built from end-effector waypoints.

* Hierarchical-task architecture (HT-Arch, controller window L = 2): alternating base lines and EE
  targets. Each base line heads for a stand-off point a fixed distance short of the next EE target, on
  the segment toward an anchor (the scene centre); HTMPC moves the base on toward the next task while
  the EE task above it holds.
* Single-task architecture (ST-Arch, L = 1, arm and base decoupled): alternating base poses (straight
  line and heading, then stopped) and EE targets expressed in the base frame, reached with the base held
  where it stopped (``EETarget.hold_base``; :meth:`planner.mission.ActiveTask.controller_tasks`).

Defaults: REFERENCE.md, "Delivery tasks". The intermediate base waypoint of the architecture path test
(Fig. 10) follows Burgess-Limerick et al. 2023: :func:`passing_waypoint`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mm_description.frames import world_to_base
from planner.mission import BaseLine, BasePoseTarget, Completion, EETarget, Mission, TaskSpec
from stackbase.checks import finite_vector
from stackbase.errors import ConfigError

ROBOT_RADIUS = 0.5
"""Footprint radius of the mobile base [m] (architecture path test)."""
PASSING_PADDING = 0.25
"""Clearance added to the robot radius when the base passes an EE waypoint [m]."""


@dataclass(frozen=True)
class EEWaypoint:
    """An end-effector waypoint of a mission.

    Attributes:
        position: world position (3) [m].
        tolerance: completion tolerance [m]; None takes the architecture's default.
        hold_time: time to hold within tolerance [s]; None takes the architecture's default.
        name: task name; empty gives ``ee_<i>`` (1-based position in the list).
    """

    position: tuple[float, float, float]
    tolerance: float | None = None
    hold_time: float | None = None
    name: str = ""

    def __post_init__(self) -> None:
        position = np.asarray(self.position, dtype=float).ravel()
        object.__setattr__(self, "position", finite_vector(f"EEWaypoint {self.name!r} position", position, 3, unit="m"))


def standoff_point(target_xy: np.ndarray, anchor_xy: np.ndarray, distance: float) -> np.ndarray:
    """The point ``distance`` [m] from ``target_xy`` toward ``anchor_xy`` (both (2) [m])."""
    target_xy, anchor_xy = np.asarray(target_xy, dtype=float), np.asarray(anchor_xy, dtype=float)
    offset = anchor_xy - target_xy
    length = float(np.linalg.norm(offset))
    if not length > distance:
        raise ConfigError(f"standoff_point: target {target_xy.tolist()} is within {distance} m of the anchor "
                          f"{anchor_xy.tolist()} ({length:.3f} m); the stand-off point would pass the anchor")
    return target_xy + distance * offset / length


def passing_waypoint(target_xy: np.ndarray, start_xy: np.ndarray, next_xy: np.ndarray,
                     clearance: float = ROBOT_RADIUS + PASSING_PADDING) -> np.ndarray:
    """Where the single-task base stops to reach ``target_xy`` on its way from ``start_xy`` to ``next_xy``.

    ``target_xy + clearance n̂`` [m], n̂ the unit normal of the line start -> next that points from the
    target toward that line (the left normal when the target lies on it).
    """
    target_xy, start_xy, next_xy = (np.asarray(p, dtype=float) for p in (target_xy, start_xy, next_xy))
    direction = next_xy - start_xy
    length = float(np.linalg.norm(direction))
    if not length > 0:
        raise ConfigError("passing_waypoint: start and next waypoint coincide; the path direction is undefined")
    normal = np.array([-direction[1], direction[0]]) / length
    if float(normal @ (start_xy - target_xy)) < 0:
        normal = -normal
    return target_xy + clearance * normal


class Architecture(Protocol):
    """What the task window needs from an architecture: its window size and its replanning rule."""

    window_size: int

    def retarget(self, mission: Mission, ee_name: str, position: Sequence[float]) -> Mission:
        """``mission`` with EE task ``ee_name`` moved to ``position`` (world) [m] and its base task(s) with it."""
        ...


def _check_positive(owner: object, names: Sequence[str]) -> None:
    for name in names:
        value = getattr(owner, name)
        if not (np.isfinite(value) and value > 0):
            raise ConfigError(f"{type(owner).__name__}.{name} must be a finite number > 0, got {value}")


def _point3(position: Sequence[float]) -> tuple[float, float, float]:
    values = tuple(float(v) for v in position)
    if len(values) != 3:
        raise ConfigError(f"expected an (x, y, z) position [m], got {position!r}")
    return values[0], values[1], values[2]


def _ee_name(waypoint: EEWaypoint, i: int) -> str:
    return waypoint.name or f"ee_{i + 1}"


def _serving_base(mission: Mission, ee_name: str) -> tuple[int, EETarget, list[int]]:
    """The EE task called ``ee_name`` (its index and spec) and the indices of the base tasks serving it."""
    index = mission.index(ee_name)
    spec = mission.tasks[index]
    if not isinstance(spec, EETarget):
        raise ConfigError(f"retarget: task {ee_name!r} is a {type(spec).__name__}, not an EE target")
    bases = [i for i, t in enumerate(mission.tasks) if getattr(t, "serves", None) == ee_name]
    return index, spec, bases


@dataclass(frozen=True)
class HierarchicalTaskArchitecture:
    """HT-Arch task sequences: [base line -> EE target] per waypoint, shown to the controller two at a time.

    Attributes:
        window_size: L, tasks the controller sees at once.
        standoff: distance of each base target from its EE target [m].
        standoff_anchor: the base target lies on the segment from the EE target to this point [m].
        cruise_speed: speed of the base lines [m/s].
        base_tolerance: base completion tolerance [m].
        ee_tolerance: default EE completion tolerance [m].
        ee_hold_time: default EE hold time [s].
    """

    window_size: int = 2
    standoff: float = 0.8
    standoff_anchor: tuple[float, float] = (0.0, 0.0)
    cruise_speed: float = 0.5
    base_tolerance: float = 0.8
    ee_tolerance: float = 0.02
    ee_hold_time: float = 1.0

    def __post_init__(self) -> None:
        _check_positive(self, ("standoff", "cruise_speed", "base_tolerance", "ee_tolerance"))

    def base_target(self, ee_position: Sequence[float]) -> np.ndarray:
        """Base (x, y) [m] for an EE target [m]: ``standoff`` short of it toward ``standoff_anchor``."""
        return standoff_point(np.asarray(ee_position, dtype=float)[0:2], np.array(self.standoff_anchor), self.standoff)

    def mission(self, waypoints: Sequence[EEWaypoint]) -> Mission:
        """Alternating base lines and EE targets, one pair per waypoint."""
        tasks: list[TaskSpec] = []
        for i, wp in enumerate(waypoints):
            name = _ee_name(wp, i)
            tasks.append(self._base_task(f"base_to_{name}", wp.position, name))
            completion = Completion(self.ee_tolerance if wp.tolerance is None else wp.tolerance,
                                    self.ee_hold_time if wp.hold_time is None else wp.hold_time)
            tasks.append(EETarget(name, completion, wp.position))
        return Mission(tuple(tasks), self.window_size, "HT-Arch")

    def retarget(self, mission: Mission, ee_name: str, position: Sequence[float]) -> Mission:
        """The mission with EE task ``ee_name`` moved to ``position`` [m] and its base target moved with it."""
        index, spec, bases = _serving_base(mission, ee_name)
        position = EEWaypoint(_point3(position), name=ee_name).position
        out = mission.with_task(index, EETarget(spec.name, spec.completion, position, spec.frame, spec.hold_base))
        for i in bases:
            if not isinstance(mission.tasks[i], BaseLine):
                raise ConfigError(f"retarget: {mission.tasks[i].name!r} is not a BaseLine; HT-Arch bases are lines")
            out = out.with_task(i, self._base_task(mission.tasks[i].name, position, ee_name))
        return out

    def _base_task(self, name: str, ee_position: Sequence[float], ee_name: str) -> BaseLine:
        return BaseLine(name, Completion(self.base_tolerance), tuple(self.base_target(ee_position)),
                        self.cruise_speed, serves=ee_name)


@dataclass(frozen=True)
class SingleTaskArchitecture:
    """ST-Arch task sequences: [base pose (then stopped) -> EE target in the base frame], one task at a time.

    Attributes:
        window_size: L, tasks the controller sees at once.
        standoff, standoff_anchor: where the base stops, as in :class:`HierarchicalTaskArchitecture` [m].
        cruise_speed: base line speed [m/s].
        yaw_rate: heading rate [rad/s].
        base_tolerance: base position tolerance [m].
        yaw_tolerance: base heading tolerance [rad].
        stop_speed: the base counts as stopped below this |(v_x, v_y, ω)| [m/s, rad/s].
        ee_tolerance: default EE tolerance [m].
        ee_hold_time: default EE hold time [s].
    """

    window_size: int = 1
    standoff: float = 0.8
    standoff_anchor: tuple[float, float] = (0.0, 0.0)
    cruise_speed: float = 0.5
    yaw_rate: float = 0.5
    base_tolerance: float = 0.05
    yaw_tolerance: float = 0.05
    stop_speed: float = 0.01
    ee_tolerance: float = 0.05
    ee_hold_time: float = 0.75

    def __post_init__(self) -> None:
        _check_positive(self, ("standoff", "cruise_speed", "yaw_rate", "base_tolerance", "yaw_tolerance",
                               "stop_speed", "ee_tolerance"))

    def base_pose(self, ee_position: Sequence[float], heading: float) -> np.ndarray:
        """Base (x, y, yaw) [m, m, rad] for an EE target [m]: the stand-off point with ``heading`` [rad]."""
        xy = standoff_point(np.asarray(ee_position, dtype=float)[0:2], np.array(self.standoff_anchor), self.standoff)
        return np.array([xy[0], xy[1], heading])

    def mission(self, waypoints: Sequence[EEWaypoint], headings: Sequence[float]) -> Mission:
        """Alternating base poses and base-frame EE targets; ``headings`` [rad], one per waypoint."""
        if len(headings) != len(waypoints):
            raise ConfigError(f"SingleTaskArchitecture.mission: {len(waypoints)} waypoints need as many headings, "
                              f"got {len(headings)}")
        tasks: list[TaskSpec] = []
        for i, (wp, heading) in enumerate(zip(waypoints, headings, strict=True)):
            name = _ee_name(wp, i)
            completion = Completion(self.ee_tolerance if wp.tolerance is None else wp.tolerance,
                                    self.ee_hold_time if wp.hold_time is None else wp.hold_time)
            tasks.extend(self._pair(f"base_to_{name}", name, completion, wp.position, heading))
        return Mission(tuple(tasks), self.window_size, "ST-Arch")

    def retarget(self, mission: Mission, ee_name: str, position: Sequence[float]) -> Mission:
        """The mission with EE task ``ee_name`` moved to ``position`` (world) [m]; its base pose keeps the
        heading and moves to the new stand-off point, and the base-frame target is recomputed from it."""
        index, spec, bases = _serving_base(mission, ee_name)
        position = EEWaypoint(_point3(position), name=ee_name).position
        if not bases:
            raise ConfigError(f"retarget: no base pose serves {ee_name!r}; its base-frame target has no base pose")
        out = mission
        for i in bases:
            base = mission.tasks[i]
            if not isinstance(base, BasePoseTarget):
                raise ConfigError(
                    f"retarget: {base.name!r} is a {type(base).__name__}; ST-Arch bases are BasePoseTarget")
            new_base, new_ee = self._pair(base.name, ee_name, spec.completion, position, base.pose[2])
            out = out.with_task(i, new_base).with_task(index, new_ee)
        return out

    def _pair(self, base_name: str, ee_name: str, ee_completion: Completion, ee_position: Sequence[float],
              heading: float) -> tuple[BasePoseTarget, EETarget]:
        pose = self.base_pose(ee_position, heading)
        base = BasePoseTarget(base_name, Completion(self.base_tolerance, yaw_tolerance=self.yaw_tolerance,
                                              stop_speed=self.stop_speed),
                        tuple(pose), self.cruise_speed, self.yaw_rate, serves=ee_name)
        target_b = world_to_base(pose, np.asarray(ee_position, dtype=float))
        return base, EETarget(ee_name, ee_completion, tuple(target_b), "base", hold_base=True)
