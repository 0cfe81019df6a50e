"""The limits the Ridgeback driver enforces: the base hardware limits (REFERENCE.md, "Robot").

The twist is (vx, vy, wz) in the base frame. No yaw acceleration figure is published: it follows from
the linear one at the wheels, whose rim speed from yaw is ``WHEEL_LEVER_M * wz`` in the mecanum kinematics.
"""

from drivers.axis_limits import AxisLimits

MAX_SPEED_M_S = 1.1
"""|vx|, |vy| [m/s]."""
MAX_YAW_RATE_RAD_S = 2.0
"""|wz| [rad/s]."""
MAX_ACCELERATION_M_S2 = 2.5
"""|dvx/dt|, |dvy/dt| [m/s^2]."""
WHEEL_LEVER_M = (0.638 + 0.551) / 2
"""Mecanum kinematics k: half wheelbase plus half track [m] (PROTOCOLS.md, Ridgeback)."""
MAX_YAW_ACCELERATION_RAD_S2 = MAX_ACCELERATION_M_S2 / WHEEL_LEVER_M
"""|dwz/dt| [rad/s^2] (about 4.2)."""

RIDGEBACK_LIMITS = AxisLimits(
    names=("vx", "vy", "wz"),
    max_velocity=(MAX_SPEED_M_S, MAX_SPEED_M_S, MAX_YAW_RATE_RAD_S),
    max_acceleration=(MAX_ACCELERATION_M_S2, MAX_ACCELERATION_M_S2, MAX_YAW_ACCELERATION_RAD_S2),
)
"""Base twist bounds [m/s, m/s, rad/s] and their rates [m/s^2, m/s^2, rad/s^2]."""
