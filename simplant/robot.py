"""Facts about the 9-DoF mobile manipulator: a holonomic Ridgeback base carrying a UR10 arm.

Sources: ``REFERENCE.md`` ("Robot"), from the authors' configuration (utiasDSL/mobile_manipulation
03bdc7e, ``mmseq_run/config/``), and the Clearpath Ridgeback datasheet for the chassis.
Generalised coordinates q = [base x [m], base y [m], base yaw [rad], 6 UR10 joint angles [rad]];
the base coordinates are world-frame (planar holonomic: slide x, slide y, hinge about world z).
"""

import math

from htmpc.model import robot as _controller_model
from htmpc.params import Q_HOME as _Q_HOME
from htmpc.params import RobotLimits

# Shared with the controller's model so that the two never drift apart.
BASE_JOINT_NAMES: tuple[str, ...] = _controller_model.BASE_JOINTS
ARM_JOINT_NAMES: tuple[str, ...] = _controller_model.ARM_JOINTS
JOINT_NAMES: tuple[str, ...] = BASE_JOINT_NAMES + ARM_JOINT_NAMES
NUM_BASE_DOF = len(BASE_JOINT_NAMES)
NUM_DOF = len(JOINT_NAMES)

Q_HOME: tuple[float, ...] = tuple(float(v) for v in _Q_HOME)
"""Home configuration [m, m, rad, rad x 6]: base at the world origin, arm in its home pose."""

VELOCITY_BOUNDS: tuple[float, ...] = tuple(float(v) for v in RobotLimits().v_max)
"""Symmetric velocity bounds [m/s, m/s, rad/s, rad/s x 6], world-frame base rates."""

ARM_MOUNT_POSITION_M: tuple[float, ...] = tuple(float(v) for v in _controller_model.ARM_MOUNT_XYZ)
"""Position of the UR10 URDF ``base_link`` in the mobile-base frame [m]."""
ARM_MOUNT_YAW_RAD = _controller_model.ARM_MOUNT_YAW
"""Rotation of the UR10 URDF ``base_link`` about the mobile-base z axis [rad]."""

TOOL_FRAME = "tool0"
EE_OFFSET_M = _controller_model.EE_OFFSET
"""Distance of the end-effector point (the gripped object) along the tool0 z axis [m]."""

RIDGEBACK_SIZE_M: tuple[float, float, float] = (0.96, 0.793, 0.296)
"""Chassis length, width and height [m] (Clearpath datasheet)."""
RIDGEBACK_GROUND_CLEARANCE_M = 0.03
"""Height of the chassis underside above the ground [m]; visual only, the base never touches it."""
RIDGEBACK_MASS_KG = 135.0
"""Chassis mass [kg] (Clearpath datasheet); the arm adds the UR10 URDF link masses."""
RIDGEBACK_MAX_ACCELERATION_M_S2 = 2.5
"""Ridgeback hardware acceleration limit [m/s^2] (REFERENCE.md, "Robot")."""
BASE_ACCELERATION_LIMITS: tuple[float, float, float] = (
    RIDGEBACK_MAX_ACCELERATION_M_S2,
    RIDGEBACK_MAX_ACCELERATION_M_S2,
    RIDGEBACK_MAX_ACCELERATION_M_S2 / (0.5 * math.hypot(RIDGEBACK_SIZE_M[0], RIDGEBACK_SIZE_M[1])),
)
"""What the base drive can produce [m/s^2, m/s^2, rad/s^2], world frame. No yaw figure is published:
yaw takes the linear limit at the chassis corners (half-diagonal lever)."""
