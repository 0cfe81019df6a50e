"""The limits the UR10 driver enforces: the arm's joint limits from the robot description."""

from mm_description.limits import ARM_JOINT_LIMITS

UR10_LIMITS = ARM_JOINT_LIMITS
"""Joint velocity [rad/s] and acceleration [rad/s^2] bounds, base joint first."""
