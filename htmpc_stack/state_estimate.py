"""The robot's state x = [q, v] from the state messages: one rule for every node that needs it.

Layout (as the controller's model): q = [x, y, yaw, arm joints (6)] [m, m, rad, rad], v = [x', y', yaw',
joint rates (6)] with world-frame base rates [m/s, rad/s]. The odometry measures a body-frame twist
(v_x forward, v_y left, w_z); with R(yaw) the planar rotation, [x', y'] = R(yaw) [v_x, v_y] and w_z = yaw'.
Pure: no bus, no clock.
"""

from __future__ import annotations

import math

import numpy as np

from htmpc_stack.messages import ARM_DOF, ArmJointState, BaseOdometry, BasePose

BASE_DOF = 3
"""Base coordinates x, y, yaw."""
NQ = BASE_DOF + ARM_DOF
"""Generalised coordinates (9)."""
NX = 2 * NQ
"""State size (18): coordinates and their rates."""
ARM = slice(BASE_DOF, NQ)
"""The arm joints within q (and, offset by NQ, within v)."""


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped to [-π, π)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def body_to_world(yaw: float, vx: float, vy: float) -> tuple[float, float]:
    """Planar body-frame velocity (v_x, v_y) [m/s] of a base at ``yaw`` [rad] in the world frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx - s * vy, s * vx + c * vy


def world_to_body(yaw: float, vx: float, vy: float) -> tuple[float, float]:
    """Planar world-frame velocity (x', y') [m/s] of a base at ``yaw`` [rad] in the body frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx + s * vy, -s * vx + c * vy


def state_vector(pose: BasePose, arm: ArmJointState, odom: BaseOdometry) -> np.ndarray:
    """The state x = [q, v] (18) from the mocap pose, the arm joints and the wheel odometry.

    The yaw is wrapped to [-π, π) (the EE kinematics are periodic in it; this keeps it far from the
    ±2π bounds); the odometry twist is rotated to world-frame base rates with the mocap yaw.
    """
    yaw = wrap_angle(pose.yaw)
    xdot, ydot = body_to_world(pose.yaw, odom.vx, odom.vy)
    x = np.empty(NX)
    x[0:3] = pose.x, pose.y, yaw
    x[ARM] = arm.q
    x[NQ:NQ + 3] = xdot, ydot, odom.wz
    x[NQ + 3:] = arm.qd
    return x
