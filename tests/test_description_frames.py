"""Planar frame helpers of the robot description: base twist <-> world rates, points base <-> world."""

import math

import numpy as np
import pytest

from mm_description.frames import (
    base_to_world,
    body_twist_to_world_rates,
    world_rates_to_body_twist,
    world_to_base,
    wrap_angle,
)
from stackbase.errors import InputError


def test_round_trip() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        twist, yaw = rng.uniform(-2, 2, 3), rng.uniform(-10, 10)
        world = body_twist_to_world_rates(twist, yaw)
        np.testing.assert_allclose(world_rates_to_body_twist(world, yaw), twist, atol=1e-12)
        assert np.linalg.norm(world[:2]) == pytest.approx(np.linalg.norm(twist[:2]))
        assert world[2] == twist[2]


def test_forward_at_quarter_turn_is_world_y() -> None:
    np.testing.assert_allclose(
        body_twist_to_world_rates((1.0, 0.0, 0.5), math.pi / 2), (0.0, 1.0, 0.5), atol=1e-15
    )


@pytest.mark.parametrize(
    "twist, yaw", [((1.0, 0.0), 0.0), ((math.nan, 0.0, 0.0), 0.0), ((0.0, 0.0, 0.0), math.inf)]
)
def test_bad_input_raises(twist: tuple[float, ...], yaw: float) -> None:
    with pytest.raises(InputError):
        body_twist_to_world_rates(twist, yaw)
    with pytest.raises(InputError):
        world_rates_to_body_twist(twist, yaw)


def test_points_round_trip_and_keep_height() -> None:
    rng = np.random.default_rng(2)
    for _ in range(50):
        pose, point = rng.uniform(-5, 5, 3), rng.uniform(-3, 3, 3)
        world = base_to_world(pose, point)
        assert world[2] == point[2]
        np.testing.assert_allclose(world_to_base(pose, world), point, atol=1e-12)
    # A point 1 m ahead of a base at (1, 2) facing +y is at (1, 3).
    np.testing.assert_allclose(base_to_world((1.0, 2.0, math.pi / 2), (1.0, 0.0)), (1.0, 3.0), atol=1e-15)


def test_bad_points_raise() -> None:
    with pytest.raises(InputError, match="2 or 3 finite"):
        base_to_world((0.0, 0.0, 0.0), (1.0, math.nan))
    with pytest.raises(InputError, match="base_pose"):
        world_to_base((0.0, 0.0), (1.0, 0.0))


@pytest.mark.parametrize(
    "angle, wrapped", [(0.0, 0.0), (math.pi, -math.pi), (3 * math.pi / 2, -math.pi / 2), (-7.0, -7.0 + 2 * math.pi)]
)
def test_wrap_angle(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
