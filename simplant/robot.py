"""Facts about the 9-DoF mobile manipulator as the plant uses them, from the robot description.

Generalised coordinates q = [base x [m], base y [m], base yaw [rad], 6 UR10 joint angles [rad]];
the base coordinates are world-frame (planar holonomic: slide x, slide y, hinge about world z).
Everything here is read from :mod:`mm_description`; the plant states no limit of its own.
"""

from mm_description import geometry, joints, limits

BASE_JOINT_NAMES: tuple[str, ...] = joints.BASE_JOINTS
ARM_JOINT_NAMES: tuple[str, ...] = joints.ARM_JOINTS
JOINT_NAMES: tuple[str, ...] = joints.JOINT_NAMES
NUM_BASE_DOF = joints.NUM_BASE_DOF
NUM_DOF = joints.NQ

Q_HOME: tuple[float, ...] = tuple(float(v) for v in joints.Q_HOME)
"""Home configuration [m, m, rad, rad x 6]: base at the world origin, arm in its home pose."""

VELOCITY_BOUNDS: tuple[float, ...] = tuple(float(v) for v in limits.RobotLimits().v_max)
"""Symmetric velocity bounds [m/s, m/s, rad/s, rad/s x 6], world-frame base rates: commands beyond
them are clipped (the controller's planning box)."""

ARM_MOUNT_POSITION_M: tuple[float, ...] = tuple(float(v) for v in geometry.ARM_MOUNT_XYZ_M)
"""Position of the UR10 URDF ``base_link`` in the mobile-base frame [m]."""
ARM_MOUNT_YAW_RAD = geometry.ARM_MOUNT_YAW_RAD
"""Rotation of the UR10 URDF ``base_link`` about the mobile-base z axis [rad]."""

TOOL_FRAME = geometry.TOOL_FRAME
EE_OFFSET_M = geometry.EE_OFFSET_M
"""Distance of the end-effector point (the gripped object) along the tool0 z axis [m]."""

RIDGEBACK_SIZE_M = geometry.RIDGEBACK_SIZE_M
RIDGEBACK_GROUND_CLEARANCE_M = geometry.RIDGEBACK_GROUND_CLEARANCE_M
RIDGEBACK_MASS_KG = geometry.RIDGEBACK_MASS_KG
BASE_ACCELERATION_LIMITS: tuple[float, float, float] = (
    limits.BASE_MAX_ACCELERATION_M_S2,
    limits.BASE_MAX_ACCELERATION_M_S2,
    limits.BASE_MAX_YAW_ACCELERATION_RAD_S2,
)
"""What the base drive can produce [m/s^2, m/s^2, rad/s^2]: the Ridgeback's hardware limits."""
