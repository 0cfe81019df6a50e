"""Mecanum kinematics of the Ridgeback base: body twist <-> wheel angular speeds, and planar odometry.

Conventions (REP 103, the base frame): ``vx`` forward [m/s], ``vy`` to the left [m/s], ``wz``
counter-clockwise seen from above [rad/s]. A wheel speed is the wheel joint's angular speed [rad/s],
positive when the wheel rolls the robot forward; the motor drivers' own sign (the left motors are
mounted mirrored) is the wiring's business (``drivers/ridgeback/wiring.py``), not the kinematics'.

Inverse kinematics (PROTOCOLS.md, "Ridgeback base and Puma motor drivers"; k = WHEEL_LEVER_M,
r = WHEEL_RADIUS_M)::

    w_FL = (vx - vy - k wz) / r      w_FR = (vx + vy + k wz) / r
    w_RL = (vx + vy - k wz) / r      w_RR = (vx - vy + k wz) / r

The four wheel speeds are always in :data:`WHEEL_ORDER` (FL, FR, RL, RR). The forward kinematics is the
least-squares inverse (the Moore-Penrose pseudo-inverse; the columns of the inverse map are orthogonal so
it is exact for a consistent set of wheel speeds).
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mm_description.geometry import WHEEL_LEVER_M, WHEEL_RADIUS_M
from stackbase.errors import InputError


class Wheel(IntEnum):
    """The base's four wheels; the value is the index in every four-wheel array (:data:`WHEEL_ORDER`)."""

    FL = 0
    FR = 1
    RL = 2
    RR = 3


WHEEL_ORDER: tuple[Wheel, ...] = (Wheel.FL, Wheel.FR, Wheel.RL, Wheel.RR)
"""The order of the wheels in every four-wheel array of the project."""


def _inverse_matrix(radius: float, lever: float) -> NDArray[np.float64]:
    return np.array([[1.0, -1.0, -lever],   # FL
                     [1.0, 1.0, lever],     # FR
                     [1.0, 1.0, -lever],    # RL
                     [1.0, -1.0, lever]],   # RR
                    dtype=np.float64) / radius


def _vector(value: ArrayLike, size: int, what: str) -> NDArray[np.float64]:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} is not numeric: {value!r}") from exc
    if array.shape != (size,):
        raise InputError(f"{what} must have shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{what} has a NaN or infinite entry: {array.tolist()}")
    return array


def _geometry(radius: float, lever: float) -> None:
    if not (math.isfinite(radius) and radius > 0 and math.isfinite(lever) and lever > 0):
        raise InputError(f"wheel radius and lever must be finite and positive, got {radius}, {lever}")


def wheel_speeds_from_twist(twist: ArrayLike, *, radius: float = WHEEL_RADIUS_M,
                            lever: float = WHEEL_LEVER_M) -> NDArray[np.float64]:
    """Inverse kinematics: body twist (vx, vy, wz) -> four wheel angular speeds [rad/s] in WHEEL_ORDER."""
    _geometry(radius, lever)
    return _inverse_matrix(radius, lever) @ _vector(twist, 3, "twist (vx, vy, wz)")


def twist_from_wheel_speeds(wheel_speeds: ArrayLike, *, radius: float = WHEEL_RADIUS_M,
                            lever: float = WHEEL_LEVER_M) -> NDArray[np.float64]:
    """Forward kinematics (least squares): four wheel speeds [rad/s] in WHEEL_ORDER -> twist (vx, vy, wz)."""
    _geometry(radius, lever)
    w = _vector(wheel_speeds, 4, "wheel speeds (FL, FR, RL, RR)")
    fl, fr, rl, rr = w
    return (radius / 4.0) * np.array([fl + fr + rl + rr,
                                      -fl + fr + rl - rr,
                                      (-fl + fr - rl + rr) / lever])


def integrate_twist(pose: ArrayLike, twist: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Planar odometry: the pose (x, y, yaw) after holding the body twist (vx, vy, wz) for ``dt`` seconds.

    Exact for a constant twist (the SE(2) exponential: an arc), a straight line when ``wz`` is zero; the
    returned yaw is wrapped to [-pi, pi).
    """
    x, y, yaw = _vector(pose, 3, "pose (x, y, yaw)")
    vx, vy, wz = _vector(twist, 3, "twist (vx, vy, wz)")
    if not (math.isfinite(dt) and dt >= 0):
        raise InputError(f"dt must be finite and non-negative, got {dt}")
    theta = wz * dt
    if abs(theta) < 1e-9:  # second-order series of sin(t)/t and (1 - cos(t))/t
        s, c = 1.0 - theta * theta / 6.0, theta / 2.0
    else:
        s, c = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta
    dx_body = (vx * s - vy * c) * dt
    dy_body = (vx * c + vy * s) * dt
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    new_yaw = (yaw + theta + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([x + cos_yaw * dx_body - sin_yaw * dy_body, y + sin_yaw * dx_body + cos_yaw * dy_body, new_yaw])
