"""The mobile manipulator in MuJoCo: planar holonomic Ridgeback base with the UR10 on top.

The base body carries three joints, slide x, slide y (world axes) and hinge yaw (world z), so its qpos
are the world-frame base coordinates. The UR10 bodies are the URDF links: each body frame is the URDF
link frame, placed by the URDF joint origin, with the URDF inertial; the collision STL meshes give the
shape. Sites ``tool0`` and ``ee`` (``EE_OFFSET_M`` along tool0 z) sit on the last link.

Every DoF has an integrated-velocity servo (MuJoCo ``intvelocity``): the command is a velocity, the
actuator integrates it into a position setpoint and applies kp (setpoint - q) - kv qdot, clipped to
the URDF effort limit on the arm. Integrating the command holds position against gravity without
drift. ``servo_tuning`` sets kp, kv and the base force limits once the model is compiled; the plant keeps
a saturated servo's setpoint from running ahead (anti-windup, ``Plant._limit_setpoints``).
"""

import mujoco

from simplant import collision_groups
from simplant.pose import Pose
from simplant.robot import (
    ARM_MOUNT_POSITION_M,
    ARM_MOUNT_YAW_RAD,
    BASE_JOINT_NAMES,
    EE_OFFSET_M,
    RIDGEBACK_GROUND_CLEARANCE_M,
    RIDGEBACK_MASS_KG,
    RIDGEBACK_SIZE_M,
    TOOL_FRAME,
    VELOCITY_BOUNDS,
)
from simplant.ur10_description import Ur10Description, UrdfLink

BASE_BODY = "ridgeback"
EE_SITE = "ee"

_BASE_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_BASE_JOINT_TYPES = (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE)
_BASE_RGBA = (0.25, 0.25, 0.25, 1.0)
_ARM_RGBA = (0.7, 0.72, 0.75, 1.0)
_PEDESTAL_HALF_XY_M = 0.1


def add_robot(spec: mujoco.MjSpec, ur10: Ur10Description) -> None:
    """Add the mobile base, the UR10 and one velocity servo per DoF to ``spec`` (worldbody origin)."""
    base = _add_mobile_base(spec)
    mount = Pose.from_xy_yaw(
        ARM_MOUNT_POSITION_M[0], ARM_MOUNT_POSITION_M[1], ARM_MOUNT_YAW_RAD, ARM_MOUNT_POSITION_M[2]
    )
    body = _add_link(spec, base, ur10.links[0], mount)
    for joint, link in zip(ur10.joints, ur10.links[1:], strict=True):
        body = _add_link(spec, body, link, joint.origin)
        body.add_joint(
            name=joint.name,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=joint.axis,
            range=(joint.lower_rad, joint.upper_rad),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
    body.add_site(name=TOOL_FRAME, pos=ur10.tool0.position, quat=ur10.tool0.quat_wxyz)
    body.add_site(
        name=EE_SITE,
        pos=ur10.tool0.transform_point((0.0, 0.0, EE_OFFSET_M)),
        quat=ur10.tool0.quat_wxyz,
        size=(0.02, 0.0, 0.0),
        rgba=(0.9, 0.2, 0.2, 1.0),
    )

    efforts = [None] * len(BASE_JOINT_NAMES) + [joint.effort_nm for joint in ur10.joints]
    names = list(BASE_JOINT_NAMES) + [joint.name for joint in ur10.joints]
    for name, bound, effort in zip(names, VELOCITY_BOUNDS, efforts, strict=True):
        _add_velocity_servo(spec, name, bound, effort)


def _add_mobile_base(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    length, width, height = RIDGEBACK_SIZE_M
    centre_z = RIDGEBACK_GROUND_CLEARANCE_M + 0.5 * height
    base = spec.worldbody.add_body(name=BASE_BODY)
    base.explicitinertial = True
    base.mass = RIDGEBACK_MASS_KG
    base.ipos = (0.0, 0.0, centre_z)
    base.inertia = tuple(  # solid box
        RIDGEBACK_MASS_KG / 12.0 * (a * a + b * b)
        for a, b in ((width, height), (length, height), (length, width))
    )
    for name, kind, axis in zip(BASE_JOINT_NAMES, _BASE_JOINT_TYPES, _BASE_AXES, strict=True):
        base.add_joint(name=name, type=kind, axis=axis, limited=mujoco.mjtLimited.mjLIMITED_FALSE)

    group = collision_groups.MOBILE_BASE
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=(0.0, 0.0, centre_z),
        size=(0.5 * length, 0.5 * width, 0.5 * height),
        rgba=_BASE_RGBA,
        contype=group.contype,
        conaffinity=group.conaffinity,
    )
    pedestal_bottom = RIDGEBACK_GROUND_CLEARANCE_M + height
    pedestal_half_z = 0.5 * (ARM_MOUNT_POSITION_M[2] - pedestal_bottom)
    base.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=(ARM_MOUNT_POSITION_M[0], ARM_MOUNT_POSITION_M[1], pedestal_bottom + pedestal_half_z),
        size=(_PEDESTAL_HALF_XY_M, _PEDESTAL_HALF_XY_M, pedestal_half_z),
        rgba=_BASE_RGBA,
        contype=group.contype,
        conaffinity=group.conaffinity,
    )
    return base


def _add_link(spec: mujoco.MjSpec, parent: mujoco.MjsBody, link: UrdfLink, placement: Pose) -> mujoco.MjsBody:
    body = parent.add_body(name=link.name, pos=placement.position, quat=placement.quat_wxyz)
    body.explicitinertial = True
    body.mass = link.inertial.mass_kg
    body.ipos = link.inertial.com.position
    body.iquat = link.inertial.com.quat_wxyz
    body.fullinertia = link.inertial.full_inertia
    if link.collision_mesh is not None:
        mesh = spec.add_mesh(name=f"ur10_{link.name}", file=str(link.collision_mesh))
        group = collision_groups.ARM
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            rgba=_ARM_RGBA,
            contype=group.contype,
            conaffinity=group.conaffinity,
        )
    return body


def _add_velocity_servo(spec: mujoco.MjSpec, joint: str, velocity_bound: float, effort: float | None) -> None:
    """An integrated-velocity servo on ``joint``: ctrl in [-bound, bound] [m/s or rad/s], force [N or N m]."""
    servo = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    is_arm = joint not in BASE_JOINT_NAMES
    # kp and kv are placeholders that servo_tuning overwrites; the setpoint is clamped to the joint range.
    servo.set_to_intvelocity(kp=1.0, kv=1.0, inheritrange=is_arm)
    servo.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE if is_arm else mujoco.mjtLimited.mjLIMITED_FALSE
    servo.actearly = True  # the force uses this step's integrated setpoint: no one-step command delay
    servo.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    servo.ctrlrange = (-velocity_bound, velocity_bound)
    if effort is None:
        servo.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    else:
        servo.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        servo.forcerange = (-effort, effort)
