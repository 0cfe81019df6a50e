"""Plausibility bounds of the message fields, and the field types built from them.

The range bounds below are plausibility bounds from the robot description (twice its hardware
figures): a value beyond them is corrupt, not merely fast. The drivers enforce the real limits.
"""

from __future__ import annotations

from htmpc_stack.keys import NAME_PATTERN
from htmpc_stack.messages.schema import Array, Float, Str
from mm_description.joints import NUM_ARM_DOF
from mm_description.limits import (
    PLAUSIBLE_ANGLE_RAD,
    PLAUSIBLE_BASE_SPEED_M_S,
    PLAUSIBLE_BASE_YAW_RATE_RAD_S,
    PLAUSIBLE_COORDINATE_M,
    PLAUSIBLE_JOINT_SPEED_RAD_S,
)

ARM_DOF = NUM_ARM_DOF
"""UR10 joints."""

# The plausibility bounds are the robot description's (twice the hardware figures).
ANGLE_BOUND_RAD = PLAUSIBLE_ANGLE_RAD
"""|joint angle| and |yaw| [rad]."""
JOINT_SPEED_BOUND_RAD_S = PLAUSIBLE_JOINT_SPEED_RAD_S
"""|joint velocity| [rad/s]."""
BASE_SPEED_BOUND_M_S = PLAUSIBLE_BASE_SPEED_M_S
"""|vx|, |vy| of the base [m/s]."""
BASE_YAW_RATE_BOUND_RAD_S = PLAUSIBLE_BASE_YAW_RATE_RAD_S
"""|wz| of the base [rad/s]."""
WORLD_BOUND_M = PLAUSIBLE_COORDINATE_M
"""|world coordinate| [m]."""
DURATION_BOUND_S = 3600.0
"""Longest trajectory, hold time or other duration carried in a message [s]."""
MAX_WINDOW_TASKS = 8
"""Most tasks in one task window."""
MAX_REFERENCE_SAMPLES = 20_000
"""Most samples in one reference trajectory (200 s at 0.01 s)."""
QUATERNION_NORM_TOL = 1e-3
"""Allowed deviation of a quaternion's norm from 1."""

# ---------------------------------------------------------------------------------------------
# Field types shared by several messages.

NAME = Str(pattern=NAME_PATTERN.pattern)
JOINT_POSITIONS = Array(Float(-ANGLE_BOUND_RAD, ANGLE_BOUND_RAD), ARM_DOF, ARM_DOF)
JOINT_VELOCITIES = Array(Float(-JOINT_SPEED_BOUND_RAD_S, JOINT_SPEED_BOUND_RAD_S), ARM_DOF, ARM_DOF)
BASE_SPEED = Float(-BASE_SPEED_BOUND_M_S, BASE_SPEED_BOUND_M_S)
BASE_YAW_RATE = Float(-BASE_YAW_RATE_BOUND_RAD_S, BASE_YAW_RATE_BOUND_RAD_S)
COORDINATE = Float(-WORLD_BOUND_M, WORLD_BOUND_M)
ANGLE = Float(-ANGLE_BOUND_RAD, ANGLE_BOUND_RAD)
DURATION = Float(0.0, DURATION_BOUND_S)

SOURCE_STAMP = ("provenance: stamp_ns of the newest state sample the plan behind this was computed from "
                "[ns, stack clock], 0 = none")
