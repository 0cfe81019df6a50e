"""Joints and dimensions of the 9-DoF robot, and its home pose.

Generalised coordinates q = [base x [m], base y [m], base yaw [rad], six UR10 joint angles [rad]]; the
base coordinates are world-frame (a planar holonomic base: slide x, slide y, hinge about world z).
Generalised velocities are the world-frame base rates and the joint rates; the controller's inputs are
their time derivatives (accelerations).
"""

from __future__ import annotations

import numpy as np

BASE_JOINTS: tuple[str, ...] = ("base_x", "base_y", "base_yaw")
"""Planar base coordinates, world frame."""
ARM_JOINTS: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
"""UR10 joints, base to wrist (the names of the UR URDF and of RTDE's joint order)."""
JOINT_NAMES: tuple[str, ...] = BASE_JOINTS + ARM_JOINTS

NUM_BASE_DOF = len(BASE_JOINTS)
NUM_ARM_DOF = len(ARM_JOINTS)
NQ = NUM_BASE_DOF + NUM_ARM_DOF
"""Generalised coordinates."""
NV = NQ
"""Generalised velocities: world-frame base rates (x, y, yaw), then the six joint rates."""
NX = NQ + NV
"""State [q, v]."""
NU = NV
"""Inputs are generalised accelerations."""

BASE = slice(0, NUM_BASE_DOF)
"""Base entries of a q, v or u vector."""
ARM = slice(NUM_BASE_DOF, NQ)
"""Arm entries of a q, v or u vector."""

Q_HOME = np.array([0.0, 0.0, 0.0, np.pi / 2, -np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 2, 0.417 * np.pi])
"""Home configuration [m, m, rad, rad x 6] (the authors' configuration, REFERENCE.md "Robot"): base at
the world origin, arm in its home pose. With it the EE point is at about (1.48985, 0.17431, 0.7079) m."""
Q_HOME.setflags(write=False)
