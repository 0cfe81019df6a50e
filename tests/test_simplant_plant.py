"""The Plant: reset, velocity servo tracking, command validation and clipping, bodies, determinism."""

import logging
import math

import numpy as np
import pytest

from simplant import (
    BASE_BODY,
    CHAIR_NAMES,
    DELIVERY_EE_TARGETS_M,
    PERSON_NAMES,
    Q_HOME,
    VELOCITY_BOUNDS,
    MeasurementNoise,
    Plant,
    PlantConfig,
    PlantError,
)
from simplant.scene import CHAIR_POSITIONS_M, PERSON_STANDOFF_M

STEPS_PER_SECOND = 500


@pytest.fixture
def plant() -> Plant:
    return Plant()


def _raw_state(plant: Plant) -> tuple[np.ndarray, ...]:
    data = plant.mj_data
    return (data.qpos.copy(), data.qvel.copy(), data.act.copy(), data.ctrl.copy(), np.array([data.time]))


def _assert_tracks(plant: Plant, command: np.ndarray, rel_tol: float) -> None:
    """After a 0.3 s transient, the measured velocity stays within rel_tol of the command for 0.3 s."""
    plant.apply_velocity_command(command)
    plant.step(int(0.3 * STEPS_PER_SECOND))
    for _ in range(6):
        plant.step(int(0.05 * STEPS_PER_SECOND))
        np.testing.assert_allclose(plant.state().v, command, rtol=rel_tol, atol=1e-3)


def test_holds_home_under_gravity(plant: Plant) -> None:
    plant.step(STEPS_PER_SECOND)
    state = plant.state()
    assert state.t == pytest.approx(1.0)
    np.testing.assert_allclose(state.q, Q_HOME, atol=1e-6)
    np.testing.assert_allclose(state.v, 0.0, atol=1e-6)


def test_base_tracks_velocity(plant: Plant) -> None:
    command = np.array([0.5, -0.3, 0.8, 0, 0, 0, 0, 0, 0])
    _assert_tracks(plant, command, rel_tol=0.01)


def test_arm_tracks_velocity(plant: Plant) -> None:
    command = np.array([0, 0, 0, 0.3, -0.3, 0.4, 0.5, -0.5, 1.0])
    _assert_tracks(plant, command, rel_tol=0.03)


def test_base_moves_along_world_axes_whatever_the_yaw(plant: Plant) -> None:
    plant.reset(np.array(Q_HOME) + np.array([0, 0, math.pi / 2, 0, 0, 0, 0, 0, 0]))
    plant.apply_velocity_command([0.4, 0, 0, 0, 0, 0, 0, 0, 0])
    plant.step(STEPS_PER_SECOND)
    x, y, yaw = plant.base_pose()
    assert x > 0.3 and abs(y) < 1e-6 and yaw == pytest.approx(math.pi / 2, abs=1e-6)
    np.testing.assert_allclose(plant.base_twist_body(), (0.0, -0.4, 0.0), atol=1e-3)  # base y axis = world -x


@pytest.mark.parametrize(
    "command",
    [
        [math.nan] + [0.0] * 8,
        [0.0] * 8 + [math.inf],
        [0.0] * 8,
        [[0.0] * 9],
        "fast",
        None,
    ],
    ids=["nan", "inf", "short", "2d", "text", "none"],
)
def test_bad_command_raises_and_changes_nothing(plant: Plant, command: object) -> None:
    plant.apply_velocity_command([0.1] * 9)
    plant.step(10)
    before = _raw_state(plant)
    with pytest.raises(PlantError):
        plant.apply_velocity_command(command)  # type: ignore[arg-type]
    for a, b in zip(before, _raw_state(plant), strict=True):
        np.testing.assert_array_equal(a, b)


def test_command_is_clipped_to_bounds(plant: Plant, caplog: pytest.LogCaptureFixture) -> None:
    bounds = np.array(VELOCITY_BOUNDS)
    with caplog.at_level(logging.WARNING, logger="simplant.plant"):
        plant.apply_velocity_command(-2.0 * bounds)
        plant.apply_velocity_command(3.0 * bounds)
    np.testing.assert_array_equal(plant.mj_data.ctrl, bounds)
    assert plant.clipped_command_count == 2
    assert (
        len(caplog.records) == 1 and "clipped" in caplog.records[0].getMessage()
    )  # one per clipping episode
    plant.apply_velocity_command(0.5 * bounds)
    np.testing.assert_array_equal(plant.mj_data.ctrl, 0.5 * bounds)
    assert plant.clipped_command_count == 2


def test_step_count_must_be_positive_integer(plant: Plant) -> None:
    for n in (0, -1, 1.5, True):
        with pytest.raises(PlantError):
            plant.step(n)  # type: ignore[arg-type]
    assert plant.time == 0.0


def test_reset_validates_and_restores(plant: Plant) -> None:
    with pytest.raises(PlantError, match="joint range"):
        plant.reset([0, 0, 0, 0, 0, 4.0, 0, 0, 0])  # elbow beyond pi
    with pytest.raises(PlantError):
        plant.reset([0.0] * 8)
    plant.apply_velocity_command([0.5] * 9)
    plant.step(100)
    plant.reset()
    assert plant.time == 0.0
    np.testing.assert_array_equal(plant.state().q, Q_HOME)
    np.testing.assert_array_equal(plant.mj_data.ctrl, 0.0)


def test_bodies_report_people_chairs_and_base(plant: Plant) -> None:
    bodies = plant.bodies()
    assert set(bodies) == {BASE_BODY, *CHAIR_NAMES, *PERSON_NAMES}
    for name, target in zip(PERSON_NAMES, DELIVERY_EE_TARGETS_M, strict=True):
        position, quat_xyzw = bodies[name]
        radial = np.array(target[:2]) / np.linalg.norm(target[:2])
        np.testing.assert_allclose(position, [*(target[:2] + PERSON_STANDOFF_M * radial), 0.0], atol=1e-12)
        facing = 2.0 * math.atan2(quat_xyzw[2], quat_xyzw[3])  # yaw of a z-rotation
        np.testing.assert_allclose([math.cos(facing), math.sin(facing)], -radial, atol=1e-12)
    for name, (x, y) in zip(CHAIR_NAMES, CHAIR_POSITIONS_M, strict=True):
        np.testing.assert_allclose(bodies[name][0], (x, y, 0.0))


def test_base_body_follows_the_base(plant: Plant) -> None:
    plant.apply_velocity_command([0.5, 0.2, 0.3, 0, 0, 0, 0, 0, 0])
    plant.step(200)
    position, quat_xyzw = plant.bodies()[BASE_BODY]
    x, y, yaw = plant.base_pose()
    np.testing.assert_allclose(position, (x, y, 0.0), atol=1e-12)
    np.testing.assert_allclose(quat_xyzw, (0, 0, math.sin(yaw / 2), math.cos(yaw / 2)), atol=1e-12)


def test_people_can_be_moved(plant: Plant) -> None:
    plant.set_mocap_pose(PERSON_NAMES[1], (1.0, 2.0, 0.0), (0.0, 0.0, 2.0, 0.0))
    position, quat_xyzw = plant.bodies()[PERSON_NAMES[1]]
    np.testing.assert_allclose(position, (1.0, 2.0, 0.0))
    np.testing.assert_allclose(quat_xyzw, (0.0, 0.0, 1.0, 0.0))
    with pytest.raises(PlantError, match="person_1"):
        plant.set_mocap_pose("chair_1", (0.0, 0.0, 0.0))
    with pytest.raises(PlantError):
        plant.set_mocap_pose(PERSON_NAMES[0], (math.nan, 0.0, 0.0))
    plant.reset()
    np.testing.assert_allclose(plant.bodies()[PERSON_NAMES[1]][0][:2], (2.825, -1.130), atol=1e-3)


def _run(plant: Plant, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    trace = []
    for _ in range(20):
        plant.apply_velocity_command(rng.uniform(-1.0, 1.0, 9) * np.array(VELOCITY_BOUNDS))
        plant.step(5)
        state = plant.state()
        trace += [state.q, state.v, plant.ee_position()]
    return trace


def test_deterministic() -> None:
    for a, b in zip(_run(Plant(), seed=3), _run(Plant(), seed=3), strict=True):
        np.testing.assert_array_equal(a, b)


def test_measurement_noise_is_reproducible_and_leaves_truth_alone() -> None:
    noise = MeasurementNoise(q_std=(1e-3,) * 9, v_std=(1e-2,) * 9, seed=5)
    plants = [Plant(PlantConfig(noise=noise)) for _ in range(2)]
    states = []
    for plant in plants:
        plant.step(3)
        states.append(plant.state())
        assert plant.state() is states[-1]  # one draw per timestep
    np.testing.assert_array_equal(states[0].q, states[1].q)
    error = states[0].q - plants[0].mj_data.qpos
    assert 0.0 < np.max(np.abs(error)) < 5e-3
    np.testing.assert_allclose(plants[0].ee_position(), Plant().ee_position(), atol=1e-6)


def test_state_arrays_are_read_only(plant: Plant) -> None:
    state = plant.state()
    with pytest.raises(ValueError):
        state.q[0] = 1.0
    arm = plant.arm_joint_state()
    np.testing.assert_array_equal(arm.q, Q_HOME[3:])
    assert arm.t == state.t


@pytest.mark.parametrize(
    "kwargs",
    [
        {"timestep_s": 0.0},
        {"q0": (0.0,) * 8},
        {"servo_frequency_rad_s": 400.0},
        {"servo_damping_ratio": -1.0},
    ],
)
def test_config_is_checked(kwargs: dict[str, object]) -> None:
    with pytest.raises(PlantError):
        PlantConfig(**kwargs)  # type: ignore[arg-type]


def test_base_cannot_drive_through_a_person(plant: Plant) -> None:
    plant.apply_velocity_command([0.0, 0.5, 0, 0, 0, 0, 0, 0, 0])  # towards person_1 at (0, 2.35)
    plant.step(6 * STEPS_PER_SECOND)
    x, y, _ = plant.base_pose()
    assert 1.7 < y < 1.85 and abs(x) < 1e-3
    assert np.all(np.abs(plant.mj_data.actuator_force[:2]) <= plant.mj_model.actuator_forcerange[:2, 1])


def test_a_base_held_back_resumes_at_the_commanded_speed_when_released(plant: Plant) -> None:
    """No integrator windup: while something holds the base (a force just at its drive's limit), the servo's
    setpoint does not run ahead, so on release the base speeds up to the command, not past it."""
    body = plant.mj_model.body(BASE_BODY).id
    limit = plant.mj_model.actuator_forcerange[0, 1]
    plant.apply_velocity_command([0.5, 0, 0, 0, 0, 0, 0, 0, 0])
    plant.mj_data.xfrc_applied[body, 0] = -limit
    for _ in range(300):  # 3 s held
        plant.step(5)
    assert abs(plant.state().v[0]) < 0.02  # held
    plant.mj_data.xfrc_applied[body, 0] = 0.0
    speeds = []
    for _ in range(200):  # 2 s free
        plant.step(5)
        speeds.append(plant.state().v[0])
    assert max(speeds) < 0.5 * 1.05, max(speeds)  # (with the setpoint 1.5 m ahead it reached 4.2 m/s)
    assert speeds[-1] == pytest.approx(0.5, abs=0.01)


def test_the_setpoints_of_servos_within_their_force_limits_are_untouched(plant: Plant) -> None:
    plant.apply_velocity_command([0.5, -0.3, 0.8, 0.3, -0.3, 0.4, 0.5, -0.5, 1.0])
    plant.step(10)
    before = plant.mj_data.act.copy()
    model = plant.mj_model
    limit = np.where(model.actuator_forcelimited.astype(bool), model.actuator_forcerange[:, 1], np.inf)
    force_ok = np.abs(plant.mj_data.actuator_force) < 0.99 * limit
    assert force_ok.sum() >= 6
    plant._limit_setpoints()  # a servo inside its limits: its setpoint is where the physics left it
    np.testing.assert_array_equal(plant.mj_data.act[force_ok], before[force_ok])
