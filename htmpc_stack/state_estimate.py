"""The robot's state x = [q, v] from the state messages: one rule for every node that needs it.

Layout (the robot description's, :mod:`mm_description.joints`): q = [x, y, yaw, arm joints (6)]
[m, m, rad, rad], v = [x', y', yaw', joint rates (6)] with world-frame base rates [m/s, rad/s]. The
odometry measures a body-frame twist (v_x forward, v_y left, w_z), turned into world-frame base rates
with the mocap yaw (:func:`mm_description.frames.body_twist_to_world_rates`). Pure: no bus, no clock.
"""

from __future__ import annotations

import numpy as np

from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose
from mm_description.frames import body_twist_to_world_rates, wrap_angle
from mm_description.joints import ARM, BASE, NQ, NX


def state_vector(pose: BasePose, arm: ArmJointState, odom: BaseOdometry) -> np.ndarray:
    """The state x = [q, v] (18) from the mocap pose, the arm joints and the wheel odometry.

    The yaw is wrapped to [-π, π) (the EE kinematics are periodic in it; this keeps it far from the
    ±2π bounds); the odometry twist is rotated to world-frame base rates with the mocap yaw.
    """
    x = np.empty(NX)
    x[BASE] = pose.x, pose.y, wrap_angle(pose.yaw)
    x[ARM] = arm.q
    x[NQ + BASE.start:NQ + BASE.stop] = body_twist_to_world_rates((odom.vx, odom.vy, odom.wz), pose.yaw)
    x[NQ + ARM.start:NQ + ARM.stop] = arm.qd
    return x
