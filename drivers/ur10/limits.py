"""The limits the UR10 driver enforces: the arm's joint limits from the robot description."""

from drivers.position_guard import PositionBounds
from mm_description.joints import ARM, ARM_JOINTS
from mm_description.limits import ARM_JOINT_LIMITS, RobotLimits

UR10_LIMITS = ARM_JOINT_LIMITS
"""Joint velocity [rad/s] and acceleration [rad/s^2] bounds, base joint first."""

UR10_POSITION_BOUNDS = PositionBounds.of(ARM_JOINTS, RobotLimits().q_lower[ARM], RobotLimits().q_upper[ARM])
"""Joint position bounds [rad], base joint first: the arm part of the box the controller plans in, so the
driver never drives a joint out of the range the controller can plan from."""
