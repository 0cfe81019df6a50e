"""Conversion between the base twist in the base frame (what a Ridgeback accepts and its wheel
odometry reports) and the world-frame base rates that are the plant's velocity coordinates.

body twist (vx, vy, wz): linear velocity [m/s] along the base x and y axes, yaw rate [rad/s];
world rates (xdot, ydot, yawdot): [m/s, m/s, rad/s]; yaw: base heading in the world [rad].
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from simplant.errors import PlantError


def body_twist_to_world_rates(twist_body: ArrayLike, yaw: float) -> NDArray[np.float64]:
    """World-frame base rates (xdot, ydot, yawdot) of a base-frame twist (vx, vy, wz)."""
    vx, vy, wz = _as_vec3(twist_body, "twist_body")
    c, s = _cos_sin(yaw)
    return np.array([c * vx - s * vy, s * vx + c * vy, wz])


def world_rates_to_body_twist(rates_world: ArrayLike, yaw: float) -> NDArray[np.float64]:
    """Base-frame twist (vx, vy, wz) of world-frame base rates (xdot, ydot, yawdot)."""
    xdot, ydot, yawdot = _as_vec3(rates_world, "rates_world")
    c, s = _cos_sin(yaw)
    return np.array([c * xdot + s * ydot, -s * xdot + c * ydot, yawdot])


def _as_vec3(values: ArrayLike, name: str) -> NDArray[np.float64]:
    vec = np.asarray(values, dtype=np.float64)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise PlantError(f"{name} must be 3 finite numbers, got {values!r}")
    return vec


def _cos_sin(yaw: float) -> tuple[float, float]:
    if not math.isfinite(yaw):
        raise PlantError(f"yaw must be finite, got {yaw}")
    return math.cos(yaw), math.sin(yaw)
