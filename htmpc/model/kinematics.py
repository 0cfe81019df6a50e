"""CasADi forward kinematics generated from the Pinocchio model.

The ``pin`` wheel has no ``pinocchio.casadi``, so the kinematic tree is walked here: every joint's
fixed placement (from the Pinocchio model) times its motion (revolute or prismatic about a principal
or arbitrary axis). The result is checked against Pinocchio numerically in ``tests/test_kinematics.py``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from htmpc.errors import ModelError
from htmpc.model.robot import RobotModel
from htmpc.params import NQ

_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _axis_rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rodrigues rotation about a unit ``axis`` by a symbolic ``angle`` [rad]."""
    x, y, z = (float(a) for a in axis)
    c, s = ca.cos(angle), ca.sin(angle)
    t = 1 - c
    return ca.vertcat(
        ca.horzcat(t * x * x + c, t * x * y - s * z, t * x * z + s * y),
        ca.horzcat(t * x * y + s * z, t * y * y + c, t * y * z - s * x),
        ca.horzcat(t * x * z - s * y, t * y * z + s * x, t * z * z + c),
    )


def _joint_motion(joint: pin.JointModel, qj: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Rotation and translation of a 1-DoF joint at symbolic position ``qj``."""
    name = joint.shortname()
    if name.startswith("JointModelR") and name[-1] in _AXES:
        return _axis_rotation(np.array(_AXES[name[-1]]), qj), ca.SX.zeros(3)
    if name.startswith("JointModelP") and name[-1] in _AXES:
        return ca.SX.eye(3), ca.SX(np.array(_AXES[name[-1]])) * qj
    if name == "JointModelRevoluteUnaligned":
        return _axis_rotation(np.asarray(joint.axis), qj), ca.SX.zeros(3)
    if name == "JointModelPrismaticUnaligned":
        return ca.SX.eye(3), ca.SX(np.asarray(joint.axis)) * qj
    raise ModelError(f"joint type {name} is not supported by the CasADi kinematics (1-DoF joints only)")


class Kinematics:
    """Symbolic world placements of every joint and frame of a :class:`RobotModel`.

    ``q`` is a CasADi SX symbol of length 9. ``position(frame, offset)`` returns the symbolic world
    position [m] of a point fixed in a frame; ``function(...)`` wraps expressions as CasADi functions.
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        model = robot.model
        self.q = ca.SX.sym("q", NQ)
        rot: list[ca.SX] = [ca.SX.eye(3)]
        pos: list[ca.SX] = [ca.SX.zeros(3)]
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            if joint.nq != 1:
                raise ModelError(f"joint {model.names[jid]} has nq={joint.nq}; only 1-DoF joints supported")
            placement = model.jointPlacements[jid]
            parent = model.parents[jid]
            r_fixed = rot[parent] @ ca.SX(placement.rotation)
            p_fixed = pos[parent] + rot[parent] @ ca.SX(placement.translation)
            r_joint, p_joint = _joint_motion(joint, self.q[joint.idx_q])
            rot.append(r_fixed @ r_joint)
            pos.append(p_fixed + r_fixed @ p_joint)
        self._rot = rot
        self._pos = pos

    def placement(self, frame: str) -> tuple[ca.SX, ca.SX]:
        """Symbolic world rotation (3x3) and position (3) of a Pinocchio frame."""
        f = self.robot.model.frames[self.robot.frame_id(frame)]
        r_parent, p_parent = self._rot[f.parentJoint], self._pos[f.parentJoint]
        return (
            r_parent @ ca.SX(f.placement.rotation),
            p_parent + r_parent @ ca.SX(f.placement.translation),
        )

    def position(self, frame: str, offset: np.ndarray | None = None) -> ca.SX:
        """Symbolic world position [m] of the point ``offset`` [m] expressed in ``frame``."""
        r, p = self.placement(frame)
        if offset is None:
            return p
        return p + r @ ca.SX(np.asarray(offset, dtype=float))

    def function(self, name: str, expr: ca.SX) -> ca.Function:
        """CasADi function of ``q`` returning ``expr``."""
        return ca.Function(name, [self.q], [expr], ["q"], ["value"])
