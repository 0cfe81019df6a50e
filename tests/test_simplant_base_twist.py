"""Base twist conversion between the base frame (Ridgeback) and world-frame base rates."""

import math

import numpy as np
import pytest

from simplant import PlantError, body_twist_to_world_rates, world_rates_to_body_twist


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
    with pytest.raises(PlantError):
        body_twist_to_world_rates(twist, yaw)
    with pytest.raises(PlantError):
        world_rates_to_body_twist(twist, yaw)
