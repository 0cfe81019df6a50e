"""Every limit is stated once, in the robot description; every consumer reports the same value.

Nothing here changes the description: each test reads a consumer's own copy (the controller's model,
its configuration, HTIDKC, the drivers, the plant, the message bounds) and compares it with
:mod:`mm_description.limits`.
"""

from __future__ import annotations

import numpy as np
import pytest

from mm_description import geometry, joints, limits
from stackbase.errors import ConfigError


def test_description_imports_nothing_heavy() -> None:
    import subprocess
    import sys

    code = ("import sys, mm_description.limits, mm_description.frames, mm_description.urdf, mm_description.geometry;"
            "heavy = {'casadi', 'pinocchio', 'mujoco', 'zenoh', 'clarabel', 'scipy'} & set(sys.modules);"
            "print(sorted(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_planning_box_is_built_from_the_hardware_figures() -> None:
    box = limits.RobotLimits()
    np.testing.assert_array_equal(box.v_max[:2], limits.BASE_MAX_SPEED_M_S)
    assert box.v_max[2] == limits.BASE_MAX_YAW_RATE_RAD_S
    np.testing.assert_array_equal(box.a_max[:2], limits.BASE_MAX_ACCELERATION_M_S2)
    assert box.a_max[2] == limits.PLANNING_YAW_ACCELERATION_RAD_S2 <= limits.BASE_MAX_YAW_ACCELERATION_RAD_S2
    assert box.arm.max_velocity == limits.ARM_JOINT_LIMITS.max_velocity
    assert box.arm.max_acceleration == limits.ARM_JOINT_LIMITS.max_acceleration
    # The authors' published values (REFERENCE.md "Robot"), so a change to the description is seen here.
    np.testing.assert_array_equal(box.v_max, [1.1, 1.1, 2, 2, 2, 3, 3, 3, 3])
    np.testing.assert_array_equal(box.a_max, [2.5, 2.5, 1.0, 2.16, 2.16, 3.15, 3.2, 3.2, 3.2])
    np.testing.assert_array_equal(box.j_max, [10, 10, 10, 80, 80, 80, 80, 80, 80])
    assert limits.BASE_MAX_YAW_ACCELERATION_RAD_S2 == pytest.approx(2.5 / 0.5945)


def test_controller_reports_the_description_limits(robot) -> None:
    from htmpc.config import HTMPCConfig
    from htmpc.htidkc import HTIDKCConfig
    from htmpc.params import Q_HOME

    box = limits.RobotLimits()
    for consumer in (robot.limits, HTMPCConfig().limits, HTIDKCConfig().limits):
        for name in ("q_lower", "q_upper", "v_max", "a_max", "j_max"):
            np.testing.assert_array_equal(getattr(consumer, name), getattr(box, name), err_msg=name)
    np.testing.assert_array_equal(robot.model.lowerPositionLimit, box.q_lower)
    np.testing.assert_array_equal(robot.model.upperPositionLimit, box.q_upper)
    np.testing.assert_array_equal(Q_HOME, joints.Q_HOME)
    np.testing.assert_array_equal(robot.q_home, joints.Q_HOME)
    assert tuple(robot.model.names)[1:] == joints.JOINT_NAMES


def test_drivers_enforce_the_description_limits() -> None:
    from drivers.ridgeback.limits import RIDGEBACK_LIMITS
    from drivers.ur10.limits import UR10_LIMITS

    assert UR10_LIMITS == limits.ARM_JOINT_LIMITS
    assert UR10_LIMITS.names == joints.ARM_JOINTS
    assert RIDGEBACK_LIMITS == limits.BASE_TWIST_LIMITS
    assert RIDGEBACK_LIMITS.max_velocity == (1.1, 1.1, 2.0)
    assert RIDGEBACK_LIMITS.max_acceleration[:2] == (2.5, 2.5)


def test_plant_reports_the_description_limits() -> None:
    import mujoco

    from simplant import robot as plant_robot
    from simplant.config import PlantConfig
    from simplant.model_builder import build_model
    from simplant.servo_tuning import FORCE_HEADROOM

    assert plant_robot.VELOCITY_BOUNDS == tuple(limits.RobotLimits().v_max)
    assert plant_robot.BASE_ACCELERATION_LIMITS == (
        limits.BASE_MAX_ACCELERATION_M_S2, limits.BASE_MAX_ACCELERATION_M_S2, limits.BASE_MAX_YAW_ACCELERATION_RAD_S2)
    assert plant_robot.Q_HOME == tuple(joints.Q_HOME)
    assert plant_robot.JOINT_NAMES == joints.JOINT_NAMES
    model = build_model(PlantConfig(scene=False))
    # The base servos' force limits are the acceleration limits times the base inertia at home (and a headroom).
    data = mujoco.MjData(model)
    data.qpos[:] = joints.Q_HOME
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    inertia = np.diag(mass_matrix)[: joints.NUM_BASE_DOF]
    accel = model.actuator_forcerange[: joints.NUM_BASE_DOF, 1] / (FORCE_HEADROOM * inertia)
    np.testing.assert_allclose(accel, plant_robot.BASE_ACCELERATION_LIMITS, rtol=1e-9)
    assert geometry.ARM_MOUNT_YAW_RAD == plant_robot.ARM_MOUNT_YAW_RAD


def test_axis_limits_reject_bad_values() -> None:
    with pytest.raises(ConfigError, match="AxisLimits.max_acceleration"):
        limits.AxisLimits(("a",), (1.0,), (0.0,))
    with pytest.raises(ConfigError, match="q_lower >= q_upper"):
        limits.RobotLimits(q_lower=np.zeros(9), q_upper=np.zeros(9))


def test_message_bounds_are_twice_the_hardware_figures() -> None:
    import json

    from htmpc_stack.messages import ArmJointState, BaseOdometry, BaseTwistCommand, schema_json

    arm = json.loads(schema_json(ArmJointState))["properties"]
    assert arm["q"]["items"]["maximum"] == 2 * limits.ARM_JOINT_RANGE_RAD == limits.PLAUSIBLE_ANGLE_RAD
    assert arm["qd"]["items"]["maximum"] == 2 * limits.ARM_RATED_MAX_JOINT_SPEED_RAD_S
    assert max(limits.ARM_MAX_VELOCITY_RAD_S) <= arm["qd"]["items"]["maximum"]
    for message in (BaseTwistCommand, BaseOdometry):
        twist = json.loads(schema_json(message))["properties"]
        assert twist["vx"]["maximum"] == twist["vy"]["maximum"] == 2 * limits.BASE_MAX_SPEED_M_S
        assert twist["wz"]["maximum"] == 2 * limits.BASE_MAX_YAW_RATE_RAD_S
