"""Every limit of the robot, stated once.

Three families, each derived from the facts above it where it can be:

- **Hardware** (what the robot can do, in the frame its drivers speak): the Ridgeback's body-frame
  twist limits and the UR10's joint limits. The drivers enforce these.
- **Planning** (:class:`RobotLimits`, the box the controller plans in): the authors' MPC bounds
  (REFERENCE.md "Robot", utiasDSL/mobile_manipulation 03bdc7e ``mmseq_run/config/``). Its base part is
  the world-frame box built from the Ridgeback's body-frame limits; the yaw acceleration is the
  authors' tighter planning choice.
- **Plausibility** (what a message may carry): twice the hardware figures, so a reading slightly
  beyond a limit still decodes and is handled by the limits, while garbage is refused.

Units: m, rad, s. Base rates in :class:`RobotLimits` are world-frame (x, y, yaw); base twists in
:data:`BASE_TWIST_LIMITS` are base-frame (vx, vy, wz).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from mm_description.geometry import WHEEL_LEVER_M
from mm_description.joints import ARM, ARM_JOINTS, NQ
from stackbase.errors import ConfigError


@dataclass(frozen=True)
class AxisLimits:
    """Symmetric velocity and acceleration bounds of named axes (a driver's command space).

    Attributes:
        names: one name per axis, for messages.
        max_velocity: |v| bound per axis [m/s | rad/s].
        max_acceleration: |dv/dt| bound per axis [m/s^2 | rad/s^2].
    """

    names: tuple[str, ...]
    max_velocity: tuple[float, ...]
    max_acceleration: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        for name in ("max_velocity", "max_acceleration"):
            values = getattr(self, name)
            if len(values) != n or not all(np.isfinite(v) and v > 0.0 for v in values):
                raise ConfigError(f"AxisLimits.{name}: expected {n} finite values > 0 for {self.names}, got {values}")

    @classmethod
    def of(cls, names: Iterable[str], max_velocity: Iterable[float], max_acceleration: Iterable[float]) -> AxisLimits:
        """Limits from any iterables (e.g. NumPy slices), converted to tuples of floats."""
        return cls(tuple(names), tuple(map(float, max_velocity)), tuple(map(float, max_acceleration)))

    @property
    def size(self) -> int:
        """Number of axes."""
        return len(self.names)

    def stop_time_s(self, velocity: NDArray[np.float64]) -> float:
        """Shortest time to decelerate from ``velocity`` to rest within the acceleration bounds [s]."""
        return float(np.max(np.abs(velocity) / np.asarray(self.max_acceleration)))


# --- Ridgeback (REFERENCE.md "Robot": 1.1 m/s, 2.5 m/s^2, 2 rad/s), base frame -------------------------
BASE_MAX_SPEED_M_S = 1.1
"""|vx|, |vy| of the base twist [m/s]."""
BASE_MAX_YAW_RATE_RAD_S = 2.0
"""|wz| [rad/s]."""
BASE_MAX_ACCELERATION_M_S2 = 2.5
"""|dvx/dt|, |dvy/dt| [m/s^2]."""
BASE_MAX_YAW_ACCELERATION_RAD_S2 = BASE_MAX_ACCELERATION_M_S2 / WHEEL_LEVER_M
"""|dwz/dt| [rad/s^2], about 4.2. No figure is published: it follows from the linear one at the
wheels, whose rims a yaw rate wz moves at ``WHEEL_LEVER_M * wz`` (mecanum kinematics)."""

BASE_TWIST_LIMITS = AxisLimits(
    names=("vx", "vy", "wz"),
    max_velocity=(BASE_MAX_SPEED_M_S, BASE_MAX_SPEED_M_S, BASE_MAX_YAW_RATE_RAD_S),
    max_acceleration=(BASE_MAX_ACCELERATION_M_S2, BASE_MAX_ACCELERATION_M_S2, BASE_MAX_YAW_ACCELERATION_RAD_S2),
)
"""What the Ridgeback driver enforces on the base-frame twist."""

# --- UR10 ---------------------------------------------------------------------------------------------
ARM_MAX_VELOCITY_RAD_S: tuple[float, ...] = (2.0, 2.0, 3.0, 3.0, 3.0, 3.0)
"""|q̇| per joint, base joint first [rad/s] (the authors' bounds; the UR10 is rated 120 deg/s for the
base and shoulder and 180 deg/s for the others, so these lie within its ratings but the elbow's)."""
ARM_MAX_ACCELERATION_RAD_S2: tuple[float, ...] = (2.16, 2.16, 3.15, 3.2, 3.2, 3.2)
"""|q̈| per joint [rad/s^2] (the authors' bounds)."""
ARM_RATED_MAX_JOINT_SPEED_RAD_S = np.pi
"""The fastest UR10 joint's rated speed (wrists, 180 deg/s) [rad/s]."""
ARM_JOINT_RANGE_RAD = 2 * np.pi
"""Each UR10 joint turns within +-360 deg [rad]."""

ARM_JOINT_LIMITS = AxisLimits(
    names=ARM_JOINTS, max_velocity=ARM_MAX_VELOCITY_RAD_S, max_acceleration=ARM_MAX_ACCELERATION_RAD_S2
)
"""What the UR10 driver enforces on the joint velocity command."""

# --- Planning: the controller's box (world-frame base rates) ---------------------------------------------
BASE_WORKSPACE_M = 10.0
"""|x|, |y| of the base position the controller plans in [m] (the authors' bound)."""
BASE_YAW_RANGE_RAD = 2 * np.pi
"""|yaw| the controller plans in [rad] (the authors' bound)."""
PLANNING_YAW_ACCELERATION_RAD_S2 = 1.0
"""The authors' yaw acceleration bound [rad/s^2]: tighter than the hardware's
:data:`BASE_MAX_YAW_ACCELERATION_RAD_S2`."""

ARM_PLANNING_Q_LOWER: tuple[float, ...] = (0.0, -np.pi, -np.pi, -np.pi, -np.pi, -np.pi)
"""Arm position lower bounds the controller plans in [rad] (the shoulder pan is [0, pi])."""
ARM_PLANNING_Q_UPPER: tuple[float, ...] = (np.pi,) * 6
"""Arm position upper bounds [rad]."""
BASE_MAX_JERK: tuple[float, float, float] = (10.0, 10.0, 10.0)
"""Base jerk (input-rate) bounds [m/s^3, m/s^3, rad/s^3] (the authors')."""
ARM_MAX_JERK_RAD_S3: tuple[float, ...] = (80.0,) * 6
"""Arm jerk bounds [rad/s^3] (the authors')."""


def _planning_q_lower() -> np.ndarray:
    return np.array([-BASE_WORKSPACE_M, -BASE_WORKSPACE_M, -BASE_YAW_RANGE_RAD, *ARM_PLANNING_Q_LOWER])


def _planning_q_upper() -> np.ndarray:
    return np.array([BASE_WORKSPACE_M, BASE_WORKSPACE_M, BASE_YAW_RANGE_RAD, *ARM_PLANNING_Q_UPPER])


def _planning_v_max() -> np.ndarray:
    # The world-frame box takes the body-frame figures per axis, as the authors' configuration does; at a
    # yaw off the axes a world-frame rate can exceed a body-frame component, which the driver then limits.
    return np.array([BASE_MAX_SPEED_M_S, BASE_MAX_SPEED_M_S, BASE_MAX_YAW_RATE_RAD_S, *ARM_MAX_VELOCITY_RAD_S])


def _planning_a_max() -> np.ndarray:
    return np.array([BASE_MAX_ACCELERATION_M_S2, BASE_MAX_ACCELERATION_M_S2, PLANNING_YAW_ACCELERATION_RAD_S2,
                     *ARM_MAX_ACCELERATION_RAD_S2])


def _planning_j_max() -> np.ndarray:
    return np.array([*BASE_MAX_JERK, *ARM_MAX_JERK_RAD_S3])


@dataclass(frozen=True)
class RobotLimits:
    """Box limits of the 9-DoF robot that the controller plans in, each a length-9 array.

    The defaults are the authors' bounds, built from the hardware figures above.

    Attributes:
        q_lower, q_upper: position bounds [m | rad].
        v_max: symmetric velocity bound [m/s | rad/s], world-frame base rates.
        a_max: symmetric acceleration (input) bound [m/s^2 | rad/s^2].
        j_max: symmetric jerk (input-rate) bound [m/s^3 | rad/s^3].
    """

    q_lower: np.ndarray = field(default_factory=_planning_q_lower)
    q_upper: np.ndarray = field(default_factory=_planning_q_upper)
    v_max: np.ndarray = field(default_factory=_planning_v_max)
    a_max: np.ndarray = field(default_factory=_planning_a_max)
    j_max: np.ndarray = field(default_factory=_planning_j_max)

    def __post_init__(self) -> None:
        for name in ("q_lower", "q_upper", "v_max", "a_max", "j_max"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (NQ,) or not np.all(np.isfinite(arr)):
                raise ConfigError(f"RobotLimits.{name}: expected {NQ} finite values, got {arr!r}")
            object.__setattr__(self, name, arr)
        if np.any(self.q_lower >= self.q_upper):
            bad = np.flatnonzero(self.q_lower >= self.q_upper).tolist()
            raise ConfigError(f"RobotLimits: q_lower >= q_upper at joints {bad}")
        for name in ("v_max", "a_max", "j_max"):
            if np.any(getattr(self, name) <= 0):
                raise ConfigError(f"RobotLimits.{name}: every bound must be > 0")

    def with_base_speed(self, speed: float) -> RobotLimits:
        """Copy with the planar base speed bound set to ``speed`` [m/s] (the delivery demo uses 0.5)."""
        v = self.v_max.copy()
        v[0:2] = speed
        return RobotLimits(self.q_lower, self.q_upper, v, self.a_max, self.j_max)

    @property
    def arm(self) -> AxisLimits:
        """The arm part as named axis bounds (joint velocity and acceleration)."""
        return AxisLimits.of(ARM_JOINTS, self.v_max[ARM], self.a_max[ARM])


# --- Plausibility of messages: twice the hardware figures ----------------------------------------------
PLAUSIBLE_ANGLE_RAD = 2 * ARM_JOINT_RANGE_RAD
"""|angle| a message may carry [rad] (4 pi)."""
PLAUSIBLE_JOINT_SPEED_RAD_S = 2 * ARM_RATED_MAX_JOINT_SPEED_RAD_S
"""|q̇| a message may carry [rad/s] (2 pi)."""
PLAUSIBLE_BASE_SPEED_M_S = 2 * BASE_MAX_SPEED_M_S
"""|vx|, |vy| a message may carry [m/s] (2.2)."""
PLAUSIBLE_BASE_YAW_RATE_RAD_S = 2 * BASE_MAX_YAW_RATE_RAD_S
"""|wz| a message may carry [rad/s] (4)."""
PLAUSIBLE_COORDINATE_M = 10 * BASE_WORKSPACE_M
"""|coordinate| of a position a message may carry [m] (100)."""
