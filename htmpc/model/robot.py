"""Pinocchio model of the mobile manipulator: planar holonomic base carrying a UR10.

The UR10 comes from the example-robot-data URDF (nominal kinematics). The mount and the end-effector
point follow the authors' robot description (REFERENCE.md): the arm's ``base_link`` sits at
(0.27, 0.01, 0.6658) m in the mobile-base frame, rotated Rz(-pi/2) (this URDF's ``base_link`` already
includes the usual UR Rz(pi) to the DH frame); the end-effector point is 0.29 m along ``tool0``'s z axis.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin

from htmpc.errors import ModelError
from htmpc.params import NQ, Q_HOME, RobotLimits
from mm_description.geometry import ARM_MOUNT_XYZ_M, ARM_MOUNT_YAW_RAD, BASE_FRAME, EE_FRAME, EE_OFFSET_M, TOOL_FRAME
from mm_description.joints import ARM_JOINTS, BASE_JOINTS
from mm_description.urdf import ur10_urdf_path
from stackbase.errors import DescriptionError

__all__ = ["ARM_JOINTS", "BASE_FRAME", "BASE_JOINTS", "EE_FRAME", "RobotModel", "ur10_urdf_path"]


class RobotModel:
    """The 9-DoF model: q = [x, y, yaw, 6 UR10 joints]; base joints are world-frame PX, PY, RZ.

    Attributes:
        model: the Pinocchio model (nq = nv = 9).
        limits: box limits used by the controller.
        q_home: home configuration.
    """

    def __init__(self, limits: RobotLimits | None = None) -> None:
        self.limits = limits or RobotLimits()
        self.model = _build_model(self.limits)
        self.data = self.model.createData()
        self.q_home = Q_HOME.copy()
        self.ee_frame_id = self.model.getFrameId(EE_FRAME)
        self.base_frame_id = self.model.getFrameId(BASE_FRAME)

    def frame_id(self, name: str) -> int:
        """Frame index of ``name``; the error lists the known frames."""
        if not self.model.existFrame(name):
            known = ", ".join(f.name for f in self.model.frames)
            raise ModelError(f"unknown frame {name!r}; known frames: {known}")
        return self.model.getFrameId(name)

    def frame_position(self, q: np.ndarray, frame: str | int) -> np.ndarray:
        """World position [m] of a frame at configuration ``q`` (Pinocchio, numeric)."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.updateFramePlacement(self.model, self.data, fid).translation.copy()

    def frame_jacobian(self, q: np.ndarray, frame: str | int) -> np.ndarray:
        """3x9 Jacobian d(frame position)/dq (Pinocchio, numeric; nq == nv so q-dot == v)."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        q = np.asarray(q, dtype=float)
        jac = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        return jac[:3].copy()

    def ee_position(self, q: np.ndarray) -> np.ndarray:
        """World position of the end-effector point [m]."""
        return self.frame_position(q, self.ee_frame_id)


@functools.lru_cache(maxsize=4)
def _arm_model() -> pin.Model:
    try:
        path = ur10_urdf_path()
    except DescriptionError as exc:
        raise ModelError(str(exc)) from exc
    try:
        return pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(f"cannot load UR10 URDF {path}: {exc}") from exc


def _build_model(limits: RobotLimits) -> pin.Model:
    arm = _arm_model()
    missing = [j for j in ARM_JOINTS if not arm.existJointName(j)]
    if missing:
        raise ModelError(f"UR10 URDF lacks joints {missing}; has {list(arm.names)[1:]}")

    base = pin.Model()
    base.name = "ridgeback"
    joint_id = 0
    for name, joint in zip(
        BASE_JOINTS, (pin.JointModelPX(), pin.JointModelPY(), pin.JointModelRZ()), strict=True
    ):
        joint_id = base.addJoint(joint_id, joint, pin.SE3.Identity(), name)
        base.appendBodyToJoint(joint_id, pin.Inertia.Zero(), pin.SE3.Identity())
    base.addFrame(pin.Frame(BASE_FRAME, joint_id, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    # pin 4 requires the limits of the first model to be set before appendModel.
    base.lowerPositionLimit = limits.q_lower[:3].copy()
    base.upperPositionLimit = limits.q_upper[:3].copy()
    base.lowerVelocityLimit = -limits.v_max[:3].copy()
    base.upperVelocityLimit = limits.v_max[:3].copy()

    mount = pin.SE3(pin.utils.rotate("z", ARM_MOUNT_YAW_RAD), np.array(ARM_MOUNT_XYZ_M))
    model = pin.appendModel(base, arm, base.getFrameId(BASE_FRAME), mount)
    if model.nq != NQ or model.nv != NQ:
        raise ModelError(f"expected nq = nv = {NQ}, built nq={model.nq}, nv={model.nv}")
    model.lowerPositionLimit = limits.q_lower.copy()
    model.upperPositionLimit = limits.q_upper.copy()

    tool0 = model.getFrameId(TOOL_FRAME)
    tool_frame = model.frames[tool0]
    ee_placement = tool_frame.placement * pin.SE3(np.eye(3), np.array([0.0, 0.0, EE_OFFSET_M]))
    model.addFrame(
        pin.Frame(EE_FRAME, tool_frame.parentJoint, tool0, ee_placement, pin.FrameType.OP_FRAME)
    )
    return model
