"""Planar frame helpers: the base twist in the base frame and the world-frame base rates.

body twist (vx, vy, wz): linear velocity [m/s] along the base x and y axes and the yaw rate [rad/s],
what a Ridgeback accepts and its wheel odometry reports; world rates (xdot, ydot, yawdot) [m/s, m/s,
rad/s]: the velocity coordinates of the controller's model and the plant; yaw: heading [rad].
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stackbase.errors import InputError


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


def base_to_world(base_pose: ArrayLike, point_base: ArrayLike) -> NDArray[np.float64]:
    """World coordinates of a point given in the frame of the base at ``base_pose`` (x [m], y [m], yaw [rad]).

    The point has two (x, y) or three (x, y, z) coordinates [m]; z is unchanged (the base is planar).
    """
    point, (x, y, yaw) = _as_point(point_base), _as_vec3(base_pose, "base_pose")
    c, s = _cos_sin(yaw)
    out = point.copy()
    out[0], out[1] = x + c * point[0] - s * point[1], y + s * point[0] + c * point[1]
    return out


def world_to_base(base_pose: ArrayLike, point_world: ArrayLike) -> NDArray[np.float64]:
    """Base-frame coordinates of a world point; the inverse of :func:`base_to_world`."""
    point, (x, y, yaw) = _as_point(point_world), _as_vec3(base_pose, "base_pose")
    c, s = _cos_sin(yaw)
    dx, dy = point[0] - x, point[1] - y
    out = point.copy()
    out[0], out[1] = c * dx + s * dy, -s * dx + c * dy
    return out


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped into [-pi, pi)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def _as_vec3(values: ArrayLike, name: str) -> NDArray[np.float64]:
    vec = np.asarray(values, dtype=np.float64)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise InputError(f"{name} must be 3 finite numbers, got {values!r}")
    return vec


def _as_point(values: ArrayLike) -> NDArray[np.float64]:
    vec = np.array(values, dtype=np.float64)
    if vec.shape not in ((2,), (3,)) or not np.all(np.isfinite(vec)):
        raise InputError(f"a point must be 2 or 3 finite numbers [m], got {values!r}")
    return vec


def _cos_sin(yaw: float) -> tuple[float, float]:
    if not math.isfinite(yaw):
        raise InputError(f"yaw must be finite, got {yaw}")
    return float(np.cos(yaw)), float(np.sin(yaw))
