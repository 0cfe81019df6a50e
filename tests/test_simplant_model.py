"""The MuJoCo model: layout, kinematics against Pinocchio, inertias, contact filtering, scene."""

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from simplant import JOINT_NAMES, Q_HOME, VELOCITY_BOUNDS, Plant, PlantConfig
from simplant.pose import Pose
from simplant.robot import ARM_MOUNT_POSITION_M, ARM_MOUNT_YAW_RAD, EE_OFFSET_M, RIDGEBACK_MASS_KG
from simplant.robot_model import BASE_BODY, EE_SITE
from simplant.scene import CHAIR_NAMES, PERSON_NAMES
from simplant.ur10_description import load_ur10_description

EE_HOME_M = (1.4896, 0.1739, 0.7055)


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant()


def test_model_layout(plant: Plant) -> None:
    model = plant.mj_model
    assert (model.nq, model.nv, model.nu) == (9, 9, 9)
    assert tuple(model.joint(i).name for i in range(model.njnt)) == JOINT_NAMES
    assert tuple(model.actuator(i).name for i in range(model.nu)) == JOINT_NAMES
    assert model.opt.timestep == 0.002
    np.testing.assert_allclose(model.opt.gravity, (0.0, 0.0, -9.81))
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], VELOCITY_BOUNDS)


def test_ee_at_home(plant: Plant) -> None:
    np.testing.assert_allclose(plant.state().q, Q_HOME)
    np.testing.assert_allclose(plant.ee_position(), EE_HOME_M, atol=1e-4)


def _pinocchio_reference(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """tool0 rotation and EE position in the world, from the URDF with Pinocchio."""
    arm = pin.buildModelFromUrdf(str(load_ur10_description().urdf_path))
    data = arm.createData()
    pin.framesForwardKinematics(arm, data, q[3:])
    world_base = pin.SE3(pin.utils.rotate("z", q[2]), np.array([q[0], q[1], 0.0]))
    base_mount = pin.SE3(pin.utils.rotate("z", ARM_MOUNT_YAW_RAD), np.array(ARM_MOUNT_POSITION_M))
    tool0 = world_base * base_mount * data.oMf[arm.getFrameId("tool0")]
    return tool0.rotation, tool0.act(np.array([0.0, 0.0, EE_OFFSET_M]))


def test_kinematics_match_pinocchio(plant: Plant) -> None:
    model = plant.mj_model
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = np.concatenate([rng.uniform(-3, 3, 2), rng.uniform(-math.pi, math.pi, 7)])
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        rotation, ee = _pinocchio_reference(q)
        np.testing.assert_allclose(data.site(EE_SITE).xpos, ee, atol=1e-9)
        np.testing.assert_allclose(data.site("tool0").xmat.reshape(3, 3), rotation, atol=1e-9)


def test_tool0_placement_from_urdf() -> None:
    expected = Pose.from_xyz_rpy((0.0, 0.0922, 0.0), (-math.pi / 2, 0.0, 0.0))
    tool0 = load_ur10_description().tool0
    np.testing.assert_allclose(tool0.position, expected.position)
    np.testing.assert_allclose(tool0.quat_wxyz, expected.quat_wxyz, atol=1e-12)


def test_inertials_from_urdf(plant: Plant) -> None:
    model = plant.mj_model
    for link in load_ur10_description().links:
        body = model.body(link.name)
        assert body.mass[0] == pytest.approx(link.inertial.mass_kg)
        np.testing.assert_allclose(np.sort(body.inertia), np.sort(link.inertial.full_inertia[:3]))
        np.testing.assert_allclose(body.ipos, link.inertial.com.position, atol=1e-12)
    arm_mass = sum(link.inertial.mass_kg for link in load_ur10_description().links)
    assert model.body(BASE_BODY).subtreemass[0] == pytest.approx(RIDGEBACK_MASS_KG + arm_mass)


def _collide(model: mujoco.MjModel, a: int, b: int) -> bool:
    return bool(
        (model.geom_contype[a] & model.geom_conaffinity[b])
        or (model.geom_contype[b] & model.geom_conaffinity[a])
    )


def test_contact_filtering(plant: Plant) -> None:
    model = plant.mj_model
    base_id = model.body(BASE_BODY).id
    robot = [g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == base_id]
    base_geoms = [g for g in robot if model.geom_bodyid[g] == base_id]
    arm_geoms = [g for g in robot if g not in base_geoms]
    assert len(arm_geoms) == 7 and len(base_geoms) == 2
    assert not any(_collide(model, a, b) for a in robot for b in robot)
    ground = model.geom("ground").id
    assert all(_collide(model, g, ground) for g in arm_geoms)
    assert not any(_collide(model, g, ground) for g in base_geoms)
    person = model.body(PERSON_NAMES[0]).geomadr[0]
    assert all(_collide(model, g, person) for g in robot)


def test_home_is_contact_free(plant: Plant) -> None:
    assert plant.mj_data.ncon == 0


def test_people_stand_clear_of_chairs(plant: Plant) -> None:
    model, data = plant.mj_model, plant.mj_data
    people = [
        g for name in PERSON_NAMES for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(name).id
    ]
    chairs = [
        g for name in CHAIR_NAMES for g in range(model.ngeom) if model.geom_bodyid[g] == model.body(name).id
    ]
    fromto = np.zeros(6)
    for p in people:
        for c in chairs:
            assert mujoco.mj_geomDistance(model, data, p, c, 1.0, fromto) > 0.0


def test_scene_can_be_left_out() -> None:
    plant = Plant(PlantConfig(scene=False))
    assert set(plant.bodies()) == {BASE_BODY}
