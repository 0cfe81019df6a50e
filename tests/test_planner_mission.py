"""Planner mission types: validation, frames, activation anchoring and completion checks."""

from __future__ import annotations

import numpy as np
import pytest

from htmpc.errors import ConfigError, InputError
from htmpc.params import NQ, Q_HOME
from htmpc.tasks import BasePositionTask, EEPositionTask
from mm_description.frames import base_to_world, world_to_base, wrap_angle
from planner.mission import (
    BaseLine,
    BasePoseTarget,
    Completion,
    EETarget,
    Measurement,
    Mission,
)


def _m(t: float, ee=(0.0, 0.0, 0.0), base=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0)) -> Measurement:
    return Measurement(t, np.array(ee, dtype=float), np.array(base, dtype=float), np.array(velocity, dtype=float))


def test_bad_specs_raise_clear_errors():
    with pytest.raises(ConfigError, match="tolerance"):
        Completion(-0.1)
    with pytest.raises(ConfigError, match="tolerance"):
        Completion(0.0)
    with pytest.raises(ConfigError, match="hold_time"):
        Completion(0.1, hold_time=-1.0)
    with pytest.raises(ConfigError, match="stop_speed"):
        Completion(0.1, stop_speed=0.0)
    with pytest.raises(ConfigError, match="finite"):
        EETarget("ee", Completion(0.02), (1.0, np.nan, 0.8))
    with pytest.raises(ConfigError, match="3 finite"):
        EETarget("ee", Completion(0.02), (1.0, 0.8))
    with pytest.raises(ConfigError, match="frame"):
        EETarget("ee", Completion(0.02), (1.0, 0.0, 0.8), frame="tool")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="speed"):
        BaseLine("base", Completion(0.8), (1.0, 0.0), speed=0.0)
    with pytest.raises(ConfigError, match="name"):
        BaseLine("", Completion(0.8), (1.0, 0.0))


def test_bad_missions_raise_clear_errors():
    ee = EETarget("ee", Completion(0.02), (1.0, 0.0, 0.8))
    with pytest.raises(ConfigError, match="at least one task"):
        Mission((), window_size=2)
    with pytest.raises(ConfigError, match="window_size"):
        Mission((ee,), window_size=0)
    with pytest.raises(ConfigError, match="unique"):
        Mission((ee, ee), window_size=1)
    with pytest.raises(ConfigError, match="no task 'missing'"):
        Mission((ee,), window_size=1).index("missing")


def test_bad_measurements_raise_input_error():
    with pytest.raises(InputError, match="non-finite"):
        _m(0.0, ee=(np.nan, 0.0, 0.0))
    with pytest.raises(InputError, match="shape"):
        Measurement(0.0, np.zeros(2), np.zeros(3))
    with pytest.raises(InputError, match="finite"):
        _m(float("inf"))


def test_measurement_from_state_uses_forward_kinematics(robot):
    x = np.concatenate([Q_HOME + 0.1, np.arange(NQ, dtype=float)])
    m = Measurement.from_state(2.0, x, robot)
    np.testing.assert_allclose(m.ee_position, robot.ee_position(x[:NQ]))
    np.testing.assert_allclose(m.base_pose, x[0:3])
    np.testing.assert_allclose(m.base_velocity, [0.0, 1.0, 2.0])


def test_frames_round_trip(rng):
    pose = np.array([1.0, -2.0, 2.5])
    point = rng.normal(size=3)
    np.testing.assert_allclose(world_to_base(pose, base_to_world(pose, point)), point, atol=1e-12)
    np.testing.assert_allclose(base_to_world(np.array([1.0, 2.0, np.pi / 2]), np.array([1.0, 0.0, 0.8])),
                               [1.0, 3.0, 0.8], atol=1e-12)
    assert wrap_angle(3 * np.pi / 2) == pytest.approx(-np.pi / 2)


def test_base_line_starts_at_the_base_position_at_activation():
    spec = BaseLine("base", Completion(0.8), (3.0, 4.0), speed=0.5)
    active = spec.activate(5, _m(10.0, base=(0.0, 0.0, 1.0)))
    assert isinstance(active.task, BasePositionTask) and active.task.name == "base"
    ref = active.task.reference
    np.testing.assert_allclose(ref.at(10.0), [0.0, 0.0])
    np.testing.assert_allclose(ref.at(12.0), [0.6, 0.8])  # 1 m along the line after 2 s at 0.5 m/s
    np.testing.assert_allclose(ref.at(100.0), [3.0, 4.0])
    assert active.index == 5 and active.activated_at == 10.0


def test_base_pose_turns_the_short_way_at_its_yaw_rate():
    spec = BasePoseTarget("base", Completion(0.05, yaw_tolerance=0.05, stop_speed=0.01), (1.0, 0.0, -3.0), 0.5, 0.5)
    active = spec.activate(0, _m(2.0, base=(0.0, 0.0, 3.0)))
    turn = wrap_angle(-3.0 - 3.0)  # +0.283 rad through ±π, not -6 rad
    assert active.yaw_reference is not None
    assert active.yaw_reference.at(2.0)[0] == pytest.approx(3.0)
    assert active.yaw_reference.at(2.2)[0] == pytest.approx(3.1)
    assert active.yaw_reference.at(10.0)[0] == pytest.approx(3.0 + turn)
    assert active.goal_yaw == -3.0


def test_base_frame_ee_target_is_placed_with_the_measured_base_pose():
    spec = EETarget("ee", Completion(0.05, 0.75), (0.0, 0.8, 0.8), frame="base")
    active = spec.activate(1, _m(0.0, base=(1.0, 1.0, -np.pi / 2)))
    assert isinstance(active.task, EEPositionTask)
    np.testing.assert_allclose(active.goal, [1.8, 1.0, 0.8], atol=1e-12)
    np.testing.assert_allclose(active.task.reference.at(5.0), active.goal)


def test_pose_completion_needs_position_heading_and_stopped():
    spec = BasePoseTarget("base", Completion(0.05, yaw_tolerance=0.05, stop_speed=0.01), (1.0, 0.0, 0.5), 0.5, 0.5)
    active = spec.activate(0, _m(0.0))
    assert active.satisfied(_m(1.0, base=(1.03, 0.0, 0.5)))
    assert not active.satisfied(_m(1.0, base=(1.06, 0.0, 0.5)))  # position
    assert not active.satisfied(_m(1.0, base=(1.0, 0.0, 0.6)))  # heading
    assert not active.satisfied(_m(1.0, base=(1.0, 0.0, 0.5), velocity=(0.02, 0.0, 0.0)))  # moving
    assert active.satisfied(_m(1.0, base=(1.0, 0.0, 0.5), velocity=(0.005, 0.0, 0.005)))
