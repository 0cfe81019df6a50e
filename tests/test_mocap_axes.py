"""The bridge's statement of Motive's up axis, against the vendor's formula: ros-drivers/mocap_optitrack@4da94f0
``src/rigid_body_publisher.cpp:61-68`` (Motive >= 2.0, y-up) takes a Motive pose to a z-up ROS pose as

    position    (x, y, z)          -> (x, -z, y)
    orientation (qx, qy, qz, qw)   -> (qx, -qz, qy, qw)

a change of basis (the same rotation written in the other frame), which the expectations below compute from
those components directly, never from the project's code."""

from __future__ import annotations

import math
import random

import pytest

from mocap_bridge.axes import capture_to_world


def _rotate(q: tuple[float, float, float, float], v: tuple[float, float, float]) -> tuple[float, float, float]:
    """v rotated by the unit quaternion q (x, y, z, w): v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)."""
    x, y, z, w = q
    cx, cy, cz = y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]
    return (v[0] + 2 * (w * cx + y * cz - z * cy), v[1] + 2 * (w * cy + z * cx - x * cz),
            v[2] + 2 * (w * cz + x * cy - y * cx))


def _same_rotation(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    return abs(abs(sum(x * y for x, y in zip(a, b, strict=True))) - 1.0) < 1e-9


def test_motive_y_up_poses_convert_as_mocap_optitrack_does() -> None:
    rng = random.Random(20)
    for _ in range(50):
        q = [rng.gauss(0.0, 1.0) for _ in range(4)]
        norm = math.sqrt(sum(v * v for v in q))
        qx, qy, qz, qw = (v / norm for v in q)
        x, y, z = (rng.uniform(-5.0, 5.0) for _ in range(3))
        position, quaternion = capture_to_world((x, y, z), (qx, qy, qz, qw), "y")
        assert position == pytest.approx((x, -z, y), abs=1e-12)
        assert quaternion == pytest.approx((qx, -qz, qy, qw), abs=1e-12)


def test_a_body_level_in_motive_is_level_in_the_world() -> None:
    """Finding 4: a body at identity in Motive (level, facing Motive's +X) is at identity in the world; before,
    every body carried a fixed 90 degree roll."""
    assert capture_to_world((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), "y")[1] == pytest.approx((0.0, 0.0, 0.0, 1.0))


@pytest.mark.parametrize(("motive_axis", "world_axis"), [((1, 0, 0), (1, 0, 0)), ((0, 1, 0), (0, 0, 1)),
                                                          ((0, 0, 1), (0, -1, 0))])
def test_a_rotation_about_a_motive_axis_is_the_same_rotation_about_its_world_axis(
        motive_axis: tuple[int, int, int], world_axis: tuple[int, int, int]) -> None:
    """Motive's X is the world's x, Motive's Y (up) the world's z, Motive's Z the world's -y; a body turned by
    0.7 rad about a Motive axis turns by 0.7 rad about that axis in the world, and moves a point accordingly."""
    s, c = math.sin(0.35), math.cos(0.35)
    q_motive = (motive_axis[0] * s, motive_axis[1] * s, motive_axis[2] * s, c)
    q_world = (world_axis[0] * s, world_axis[1] * s, world_axis[2] * s, c)
    _, converted = capture_to_world((0.0, 0.0, 0.0), q_motive, "y")
    assert _same_rotation(converted, q_world)
    point_motive = (0.3, -0.2, 0.9)
    moved = capture_to_world(_rotate(q_motive, point_motive), (0.0, 0.0, 0.0, 1.0), "y")[0]
    point_world = capture_to_world(point_motive, (0.0, 0.0, 0.0, 1.0), "y")[0]
    assert moved == pytest.approx(_rotate(converted, point_world), abs=1e-12)


def test_z_up_passes_unchanged_and_bad_axes_are_refused() -> None:
    pose = ((0.3, -1.2, 0.8), (0.1, -0.2, 0.3, math.sqrt(1 - 0.14)))
    assert capture_to_world(*pose, "z") == pose
    with pytest.raises(ValueError, match="'y' or 'z'"):
        capture_to_world(*pose, "x")
