"""Geometry of the robot: arm mount, end-effector point, frames, Ridgeback chassis and wheels.

Sources: REFERENCE.md "Robot" (the authors' robot description, utiasDSL/mobile_manipulation 03bdc7e),
PROTOCOLS.md "Ridgeback" (mecanum kinematics) and the Clearpath Ridgeback datasheet (chassis).
"""

from __future__ import annotations

import numpy as np

ARM_MOUNT_XYZ_M = np.array([0.27, 0.01, 0.6658])
"""Position of the UR10 URDF ``base_link`` in the mobile-base frame [m]."""
ARM_MOUNT_XYZ_M.setflags(write=False)
ARM_MOUNT_YAW_RAD = -np.pi / 2
"""Rotation of the UR10 URDF ``base_link`` about the mobile-base z axis [rad] (this URDF's
``base_link`` already includes the usual UR Rz(pi) to the DH frame)."""
EE_OFFSET_M = 0.29
"""Distance of the end-effector point (the gripped object) along tool0's z axis [m]."""

UR10_REACH_M = 1.3
"""The UR10's reach from its base axis to the flange [m] (Universal Robots data sheet)."""
EE_REACH_M = UR10_REACH_M + float(np.hypot(ARM_MOUNT_XYZ_M[0], ARM_MOUNT_XYZ_M[1])) + EE_OFFSET_M
"""Farthest the EE point can be from the base's (x, y) [m]: reach, arm mount offset, gripped object."""

TOOL_FRAME = "tool0"
"""The UR flange frame of the URDF."""
EE_FRAME = "ee"
"""The end-effector point's frame in the controller's model."""
BASE_FRAME = "mobile_base"
"""The mobile base's frame in the controller's model (origin on the ground, z up)."""

RIDGEBACK_SIZE_M: tuple[float, float, float] = (0.96, 0.793, 0.296)
"""Chassis length, width and height [m] (Clearpath datasheet)."""
RIDGEBACK_GROUND_CLEARANCE_M = 0.03
"""Height of the chassis underside above the ground [m]."""
RIDGEBACK_MASS_KG = 135.0
"""Chassis mass [kg] (Clearpath datasheet); the arm adds the UR10 URDF link masses."""

WHEEL_RADIUS_M = 0.0759
"""Mecanum wheel radius [m] (PROTOCOLS.md)."""
WHEELBASE_M = 0.638
"""Distance between the front and rear axles [m]."""
TRACK_M = 0.551
"""Distance between the left and right wheels [m]."""
WHEEL_LEVER_M = (WHEELBASE_M + TRACK_M) / 2
"""Mecanum kinematics lever k = half wheelbase + half track [m]: a yaw rate wz moves each wheel's
rim by k * wz (PROTOCOLS.md: k = (0.638 + 0.551) / 2 = 0.5945 m)."""
