"""The limits the UR10 driver enforces: the arm bounds HTMPC plans with (REFERENCE.md, "Robot")."""

from drivers.axis_limits import AxisLimits
from htmpc.model.robot import ARM_JOINTS
from htmpc.params import ARM, RobotLimits

_BOUNDS = RobotLimits()

UR10_LIMITS = AxisLimits.of(ARM_JOINTS, _BOUNDS.v_max[ARM], _BOUNDS.a_max[ARM])
"""Joint velocity [rad/s] and acceleration [rad/s^2] bounds, base joint first."""
