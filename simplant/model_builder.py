"""Build the compiled MuJoCo model of the robot in its world from a ``PlantConfig``.

The model is assembled programmatically with ``mujoco.MjSpec`` (angles in radians, no generated
files): ground plane, robot (``robot_model``), optionally the delivery scene (``scene``), implicit-fast
integration so the stiff servo damping stays stable at the 2 ms step, then servo gains.
"""

import mujoco
import numpy as np

from simplant import collision_groups
from simplant.config import PlantConfig
from simplant.errors import PlantError
from simplant.robot import BASE_ACCELERATION_LIMITS, JOINT_NAMES, NUM_DOF, Q_HOME
from simplant.robot_model import add_robot
from simplant.scene import add_delivery_scene
from simplant.servo_tuning import tune_servos
from simplant.ur10_description import load_ur10_description

MODEL_NAME = "htmpc_mobile_manipulator"
_GROUND_RGBA = (0.8, 0.8, 0.78, 1.0)


def build_spec(config: PlantConfig) -> mujoco.MjSpec:
    """The uncompiled model; ``spec.to_xml()`` shows it as MJCF."""
    spec = mujoco.MjSpec()
    spec.modelname = MODEL_NAME
    spec.compiler.degree = False
    spec.option.timestep = config.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    ground = collision_groups.GROUND
    spec.worldbody.add_geom(
        name="ground",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=(0.0, 0.0, 0.05),
        rgba=_GROUND_RGBA,
        contype=ground.contype,
        conaffinity=ground.conaffinity,
    )
    spec.worldbody.add_light(
        pos=(0.0, 0.0, 6.0), dir=(0.0, 0.0, -1.0), type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    add_robot(spec, load_ur10_description())
    if config.scene:
        add_delivery_scene(spec)
    return spec


def build_model(config: PlantConfig) -> mujoco.MjModel:
    """Compile the model and tune its servos.

    Servo kp is ``model.actuator_gainprm[:, 0]``, kv is ``-model.actuator_biasprm[:, 2]``.
    """
    try:
        model = build_spec(config).compile()
    except ValueError as exc:  # MuJoCo reports compile errors as ValueError
        raise PlantError(f"MuJoCo could not compile the plant model: {exc}") from exc
    _check_layout(model)
    tune_servos(
        model,
        np.asarray(Q_HOME),
        config.servo_frequency_rad_s,
        config.servo_damping_ratio,
        np.asarray(BASE_ACCELERATION_LIMITS),
    )
    return model


def _check_layout(model: mujoco.MjModel) -> None:
    """q, v and ctrl must all be ordered as ``JOINT_NAMES``, one scalar per DoF."""
    names = tuple(model.joint(i).name for i in range(model.njnt))
    servo_joints = tuple(model.joint(j).name for j in model.actuator_trnid[:, 0])
    layout_ok = (
        model.nq == model.nv == model.nu == NUM_DOF
        and names == JOINT_NAMES
        and servo_joints == JOINT_NAMES
        and list(model.jnt_qposadr) == list(range(NUM_DOF))
        and list(model.jnt_dofadr) == list(range(NUM_DOF))
    )
    if not layout_ok:
        raise PlantError(f"plant model layout {names} / servos {servo_joints} does not match {JOINT_NAMES}")
