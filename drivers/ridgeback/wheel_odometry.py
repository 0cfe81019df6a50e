"""The Ridgeback's readings from its wheels: the twist of four matched speeds, the pose of matched positions.

Pure arithmetic on the driver's settings (gear ratio, wheel radius, lever): motor RPM and revolutions in the wheel
order (FL, FR, RL, RR), as :mod:`drivers.ridgeback.wiring` turns them into wheel speeds and angles; the pose is the
body displacement of the wheel angle increments, integrated on SE(2) from the pose at start.
"""

from __future__ import annotations

import logging
from typing import Final

import numpy as np

from drivers.ridgeback.backend import BaseReading
from drivers.ridgeback.can_settings import CanSettings
from drivers.ridgeback.wiring import motor_revs_to_wheel, motor_rpm_to_wheel
from mm_description.mecanum import WHEEL_ORDER, integrate_twist, twist_from_wheel_speeds

ODOMETRY_LOG_S: Final = 10.0
"""The integrated odometry is logged at most this often [s]."""


class WheelOdometry:
    """The twist and the integrated pose of the four wheels (see the module docstring)."""

    def __init__(self, config: CanSettings, log: logging.Logger, now_s: float) -> None:
        self._config = config
        self._log = log
        self._last_angles: list[float] | None = None
        self._pose = np.zeros(3)
        self._last_log_s = now_s

    @property
    def pose(self) -> tuple[float, float, float]:
        """(x [m], y [m], yaw [rad]) from the pose at start."""
        x, y, yaw = (float(v) for v in self._pose)
        return x, y, yaw

    def twist(self, speeds_rpm: tuple[float, ...], stamp_ns: int) -> BaseReading:
        """The base twist of the four motor speeds [RPM], stamped ``stamp_ns``."""
        c = self._config
        speeds = [motor_rpm_to_wheel(w, rpm, c.gear_ratio) for w, rpm in zip(WHEEL_ORDER, speeds_rpm, strict=True)]
        vx, vy, wz = twist_from_wheel_speeds(speeds, radius=c.wheel_radius_m, lever=c.wheel_lever_m)
        return BaseReading(stamp_ns=stamp_ns, vx=float(vx), vy=float(vy), wz=float(wz))

    def positions(self, revs: tuple[float, ...], now_s: float) -> None:
        """The four motor positions [revolutions, unwrapped] at one instant: integrate the displacement since the
        previous ones."""
        c = self._config
        angles = [motor_revs_to_wheel(w, r, c.gear_ratio) for w, r in zip(WHEEL_ORDER, revs, strict=True)]
        if self._last_angles is not None:
            increments = np.subtract(angles, self._last_angles)
            displacement = twist_from_wheel_speeds(increments, radius=c.wheel_radius_m, lever=c.wheel_lever_m)
            self._pose = integrate_twist(self._pose, displacement, 1.0)
        self._last_angles = angles
        if now_s - self._last_log_s >= ODOMETRY_LOG_S:
            self._last_log_s = now_s
            self._log.info("wheel odometry: x %.3f m, y %.3f m, yaw %.3f rad", *self._pose)

    def reset(self) -> None:
        """The drivers were configured again: their positions start anew (the pose is kept)."""
        self._last_angles = None
