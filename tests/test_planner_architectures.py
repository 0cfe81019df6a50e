"""HT-Arch and ST-Arch task sequences, the stand-off and passing-waypoint rules, retargeting."""

from __future__ import annotations

import numpy as np
import pytest

from htmpc.errors import ConfigError
from mm_description.frames import base_to_world
from planner.architectures import (
    EEWaypoint,
    HierarchicalTaskArchitecture,
    SingleTaskArchitecture,
    passing_waypoint,
    standoff_point,
)
from planner.mission import BaseLine, BasePoseTarget, EETarget
from planner.scenarios import (
    DELIVERY_EE_TARGETS,
    PATH_TEST_EE1_XY,
    PATH_TEST_EE2,
    PATH_TEST_START,
    delivery_headings,
    delivery_waypoints,
)

REFERENCE_BASE_TARGETS = np.array([[0.0, 1.2], [1.75, -0.703], [-1.75, -0.703]])
"""REFERENCE.md, "Delivery tasks": the authors' base targets, each 0.8 m from its EE target toward the origin."""


def test_delivery_base_targets_are_the_reference_ones():
    mission = HierarchicalTaskArchitecture().mission(delivery_waypoints(rounds=1))
    bases = np.array([t.position for t in mission.tasks[0::2]])
    ees = np.array([t.position for t in mission.tasks[1::2]])
    # The rule itself: 0.8 m from the EE target, on the segment toward the origin.
    np.testing.assert_allclose(np.linalg.norm(bases - ees[:, :2], axis=1), 0.8, atol=1e-12)
    np.testing.assert_allclose(bases[:, 0] * ees[:, 1] - bases[:, 1] * ees[:, 0], 0.0, atol=1e-12)  # collinear
    assert np.all(np.linalg.norm(bases, axis=1) < np.linalg.norm(ees[:, :2], axis=1))  # ... and nearer the origin
    np.testing.assert_allclose(bases[0], REFERENCE_BASE_TARGETS[0], atol=1e-3)
    np.testing.assert_allclose(bases[:, 1], REFERENCE_BASE_TARGETS[:, 1], atol=1e-3)
    # The authors' list rounds x to 1.75 (that point is 0.807 m from its target); the rule gives 1.7572.
    np.testing.assert_allclose(np.abs(bases[1:, 0]), 1.7572, atol=1e-4)
    np.testing.assert_allclose(bases[:, 0], REFERENCE_BASE_TARGETS[:, 0], atol=1e-2)


def test_ht_mission_alternates_base_lines_and_ee_targets():
    waypoints = delivery_waypoints(rounds=4)
    waypoints[1] = EEWaypoint(waypoints[1].position, tolerance=0.01, hold_time=3.0, name=waypoints[1].name)
    mission = HierarchicalTaskArchitecture().mission(waypoints)
    assert len(mission) == 24 and mission.window_size == 2
    assert all(isinstance(t, BaseLine) for t in mission.tasks[0::2])
    assert all(isinstance(t, EETarget) and t.frame == "world" for t in mission.tasks[1::2])
    base, ee = mission.tasks[0], mission.tasks[1]
    assert base.speed == 0.5 and base.completion.tolerance == 0.8 and base.serves == ee.name
    assert base.completion.stop_speed is None and base.completion.hold_time == 0.0
    assert ee.completion.tolerance == 0.02 and ee.completion.hold_time == 1.0
    assert mission.tasks[3].completion.tolerance == 0.01 and mission.tasks[3].completion.hold_time == 3.0
    assert mission.tasks[7].position == DELIVERY_EE_TARGETS[0]  # second round, first person


def test_st_mission_poses_stop_and_ee_targets_are_in_the_base_frame():
    mission = SingleTaskArchitecture().mission(delivery_waypoints(rounds=1), delivery_headings(rounds=1))
    assert len(mission) == 6 and mission.window_size == 1
    poses = np.array([t.pose for t in mission.tasks[0::2]])
    np.testing.assert_allclose(poses[:, 2], [0.0, -1.57, 1.57])
    np.testing.assert_allclose(poses[0, :2], REFERENCE_BASE_TARGETS[0], atol=1e-3)
    for base, ee, world in zip(mission.tasks[0::2], mission.tasks[1::2], DELIVERY_EE_TARGETS, strict=True):
        assert isinstance(base, BasePoseTarget) and isinstance(ee, EETarget)
        c = base.completion
        assert (c.tolerance, c.stop_speed, base.speed, base.yaw_rate) == (0.05, 0.01, 0.5, 0.5)
        assert ee.frame == "base" and ee.completion.tolerance == 0.05 and ee.completion.hold_time == 0.75
        np.testing.assert_allclose(base_to_world(np.array(base.pose), np.array(ee.position)), world, atol=1e-12)
    with pytest.raises(ConfigError, match="headings"):
        SingleTaskArchitecture().mission(delivery_waypoints(rounds=1), [0.0])


def test_passing_waypoint_is_beside_ee1_toward_the_path():
    """Fig. 10: the ST base stops at EE1 + 0.75 n, n normal to the line start -> EE2, on the path side."""
    waypoint = passing_waypoint(PATH_TEST_EE1_XY, PATH_TEST_START, PATH_TEST_EE2[:2])
    direction = np.array(PATH_TEST_EE2[:2]) - np.array(PATH_TEST_START)
    offset = waypoint - np.array(PATH_TEST_EE1_XY)
    assert np.linalg.norm(offset) == pytest.approx(0.75)
    assert offset @ direction == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(waypoint, [1.5 + 0.75 / np.hypot(1, 3.5), -2.0 + 0.75 * 3.5 / np.hypot(1, 3.5)])
    # Mirrored target: the normal flips so the base still stops between the target and the path.
    mirrored = passing_waypoint((1.0, 2.0), PATH_TEST_START, (3.0, 0.0))
    np.testing.assert_allclose(mirrored, [1.0, 1.25])
    with pytest.raises(ConfigError, match="coincide"):
        passing_waypoint((1.0, 1.0), (0.0, 0.0), (0.0, 0.0))


def test_standoff_rejects_targets_closer_than_the_standoff():
    np.testing.assert_allclose(standoff_point(np.array([0.0, 2.0]), np.zeros(2), 0.8), [0.0, 1.2])
    with pytest.raises(ConfigError, match="within 0.8 m"):
        standoff_point(np.array([0.5, 0.0]), np.zeros(2), 0.8)


def test_retarget_changes_only_the_moved_ee_task_and_its_base():
    ht = HierarchicalTaskArchitecture()
    mission = ht.mission(delivery_waypoints(rounds=2))
    moved = ht.retarget(mission, "ee_1_2", (2.0, -2.0, 0.9))
    changed = [i for i, (a, b) in enumerate(zip(mission.tasks, moved.tasks, strict=True)) if a != b]
    assert changed == [2, 3]
    assert moved.tasks[3].position == (2.0, -2.0, 0.9)
    np.testing.assert_allclose(moved.tasks[2].position, standoff_point(np.array([2.0, -2.0]), np.zeros(2), 0.8))

    st = SingleTaskArchitecture()
    mission = st.mission(delivery_waypoints(rounds=1), delivery_headings(rounds=1))
    moved = st.retarget(mission, "ee_1_3", (-2.0, -2.0, 0.8))
    changed = [i for i, (a, b) in enumerate(zip(mission.tasks, moved.tasks, strict=True)) if a != b]
    assert changed == [4, 5]
    assert moved.tasks[4].pose[2] == 1.57  # heading kept
    np.testing.assert_allclose(base_to_world(np.array(moved.tasks[4].pose), np.array(moved.tasks[5].position)),
                               [-2.0, -2.0, 0.8], atol=1e-12)


def test_retarget_rejects_bad_input():
    ht = HierarchicalTaskArchitecture()
    mission = ht.mission(delivery_waypoints(rounds=1))
    with pytest.raises(ConfigError, match="finite"):
        ht.retarget(mission, "ee_1_1", (np.nan, 0.0, 0.8))
    with pytest.raises(ConfigError, match="not an EE target"):
        ht.retarget(mission, "base_to_ee_1_1", (0.0, 2.0, 0.8))
    with pytest.raises(ConfigError, match="no task"):
        ht.retarget(mission, "ee_9", (0.0, 2.0, 0.8))
    with pytest.raises(ConfigError, match="at least one task"):
        ht.mission([])
    with pytest.raises(ConfigError, match="tolerance"):
        ht.mission([EEWaypoint((0.0, 2.0, 0.8), tolerance=-0.01)])
    with pytest.raises(ConfigError, match="base_tolerance"):
        HierarchicalTaskArchitecture(base_tolerance=-0.8)
