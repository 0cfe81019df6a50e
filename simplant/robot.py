"""Facts about the 9-DoF mobile manipulator: a holonomic Ridgeback base carrying a UR10 arm.

Sources: ``REFERENCE.md`` ("Robot"), from the authors' configuration (utiasDSL/mobile_manipulation
03bdc7e, ``mmseq_run/config/``), and the Clearpath Ridgeback datasheet for the chassis.
Generalised coordinates q = [base x [m], base y [m], base yaw [rad], 6 UR10 joint angles [rad]];
the base coordinates are world-frame (planar holonomic: slide x, slide y, hinge about world z).
"""

import math

BASE_JOINT_NAMES: tuple[str, ...] = ("base_x", "base_y", "base_yaw")
ARM_JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
JOINT_NAMES: tuple[str, ...] = BASE_JOINT_NAMES + ARM_JOINT_NAMES
NUM_BASE_DOF = len(BASE_JOINT_NAMES)
NUM_DOF = len(JOINT_NAMES)

ARM_HOME = (math.pi / 2, -math.pi / 4, math.pi / 2, -math.pi / 4, math.pi / 2, 0.417 * math.pi)
Q_HOME: tuple[float, ...] = (0.0, 0.0, 0.0) + ARM_HOME
"""Home configuration [m, m, rad, rad x 6]: base at the world origin, arm in its home pose."""

VELOCITY_BOUNDS: tuple[float, ...] = (1.1, 1.1, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0, 3.0)
"""Symmetric velocity bounds [m/s, m/s, rad/s, rad/s x 6], world-frame base rates."""

ARM_MOUNT_POSITION_M: tuple[float, float, float] = (0.27, 0.01, 0.6658)
"""Position of the UR10 URDF ``base_link`` in the mobile-base frame [m]."""
ARM_MOUNT_YAW_RAD = -math.pi / 2
"""Rotation of the UR10 URDF ``base_link`` about the mobile-base z axis [rad]."""

TOOL_FRAME = "tool0"
EE_OFFSET_M = 0.29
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
