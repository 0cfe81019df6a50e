"""How the emulated Ridgeback's motors turn its wheels: the emulator's own statement of the wiring.

The emulator is the device as Clearpath describes it; it states these facts itself and never imports the driver's
(``drivers/ridgeback/wiring.py`` states them separately, so that a test of one against the other can fail):

- The Puma drivers' device numbers: front-left 5, front-right 4, rear-left 2, rear-right 3
  (``ridgeback_robot@edf33be ridgeback_base/src/ridgeback_hardware.cpp:53-54``; ``clearpath_common@2f04d13
  clearpath_control/config/r100/control.yaml:76-77``).
- The left motors are mounted mirrored: a positive motor speed turns the front-left and rear-left wheels backward
  and the right wheels forward. Clearpath's host gives each driver the gear ratio times -1 (left) or +1 (right)
  (``ridgeback_hardware.cpp:55, 70``; ``control.yaml:78``), and its driver class turns a forward wheel speed into
  ``rad/s x 60 x ratio / 2 pi`` motor RPM (``puma_motor_driver@e4ca4ce src/driver.cpp:109-112, 199-203``): a
  forward wheel is a negative RPM on the left. A wheel's speed counts positive when it rolls the robot forward
  (all four wheel joints turn about +y: ``ridgeback@f38b789 ridgeback_description/urdf/ridgeback.urdf.xacro:57-61``).
- The gearbox: 34.97 motor revolutions per wheel revolution (``ridgeback_hardware.cpp:50``); the encoder: 1024
  counts per motor revolution (``ridgeback_hardware.cpp:51``). The firmware's speed is motor RPM and its position
  motor revolutions, both 16.16 (``driver.cpp:616-626``).
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Final

from mm_description.mecanum import Wheel

DEVICE_NUMBER: Final = MappingProxyType({Wheel.FL: 5, Wheel.FR: 4, Wheel.RL: 2, Wheel.RR: 3})
"""The Puma device on each wheel."""
MOTOR_SENSE: Final = MappingProxyType({Wheel.FL: -1, Wheel.FR: 1, Wheel.RL: -1, Wheel.RR: 1})
"""The wheel's forward rotation per positive motor rotation: the left motors are mounted mirrored."""
GEARBOX_RATIO: Final = 34.97
"""Motor revolutions per wheel revolution."""
ENCODER_LINES: Final = 1024
"""Encoder counts per motor revolution."""


def wheel_rad_s(wheel: Wheel, motor_rpm: float) -> float:
    """The wheel speed [rad/s, positive forward] of its motor turning at ``motor_rpm``."""
    return MOTOR_SENSE[wheel] * motor_rpm * 2.0 * math.pi / (60.0 * GEARBOX_RATIO)


def motor_rpm(wheel: Wheel, wheel_rad_s: float) -> float:
    """The motor speed [RPM] of its wheel turning at ``wheel_rad_s`` [rad/s, positive forward]."""
    return MOTOR_SENSE[wheel] * wheel_rad_s * 60.0 * GEARBOX_RATIO / (2.0 * math.pi)


def motor_revs(wheel: Wheel, wheel_rad: float) -> float:
    """The motor position [revolutions] of its wheel at ``wheel_rad`` [rad, positive forward]."""
    return MOTOR_SENSE[wheel] * wheel_rad * GEARBOX_RATIO / (2.0 * math.pi)
