"""How the Ridgeback's four Puma motor drivers sit on its wheels, as this driver states it from Clearpath's sources.

Facts (Clearpath's code, read for facts only):

- Device numbers: front-left 5, front-right 4, rear-left 2, rear-right 3
  (``ridgeback_robot@edf33be ridgeback_base/src/ridgeback_hardware.cpp:53-54``, ``joint_canids``; the ROS 2 ``r100``
  configuration has the same: ``clearpath_common@2f04d13 clearpath_control/config/r100/control.yaml:76-77``).
- Motor directions: front-left -1, front-right +1, rear-left -1, rear-right +1 (``ridgeback_hardware.cpp:55``,
  ``joint_directions``; ``control.yaml:78``). Clearpath multiplies each driver's gear ratio by its direction
  (``ridgeback_hardware.cpp:70``, ``setGearRatio(gear_ratio_ * joint_directions[i])``), and the Puma driver class
  converts with that signed ratio both ways: set-point RPM = rad/s x 60 x ratio / 2 pi
  (``puma_motor_driver@e4ca4ce src/driver.cpp:109-112, 199-203``), status speed rad/s = RPM x 2 pi / (ratio x 60),
  position rad = revs x 2 pi / ratio (``driver.cpp:616-626``). So a wheel rolling forward is a negative motor RPM
  on the left side and a positive one on the right.
- A wheel speed is the wheel joint's velocity: every wheel joint turns about its +y axis
  (``ridgeback@f38b789 ridgeback_description/urdf/ridgeback.urdf.xacro:57-61, 103-108``), so positive is rolling the
  robot forward on all four, as :mod:`mm_description.mecanum` counts it.
- Gear ratio 34.97 motor revolutions per wheel revolution and 1024 encoder counts per motor revolution
  (``ridgeback_hardware.cpp:50-51``; ``control.yaml:79-80``): the defaults of the driver's settings
  ``gear_ratio`` and ``encoder_counts``.

The emulator states the same facts in its own module (``emulators/ridgeback/wiring.py``) and never imports this one.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

from mm_description.mecanum import WHEEL_ORDER, Wheel
from protocols.puma.units import motor_revs_to_wheel_rad, motor_rpm_to_wheel_rad_s, wheel_rad_s_to_motor_rpm

DEVICE_NUMBER: Final = MappingProxyType({Wheel.FL: 5, Wheel.FR: 4, Wheel.RL: 2, Wheel.RR: 3})
"""The Puma device number of each wheel (ridgeback_hardware.cpp:53-54)."""
DEVICE_WHEEL: Final = MappingProxyType({number: wheel for wheel, number in DEVICE_NUMBER.items()})
"""The wheel of each Puma device number."""
MOTOR_DIRECTION: Final = MappingProxyType({Wheel.FL: -1, Wheel.FR: 1, Wheel.RL: -1, Wheel.RR: 1})
"""Sign from a wheel's forward rotation to its motor's positive rotation (ridgeback_hardware.cpp:55, 70)."""
GEAR_RATIO: Final = 34.97
"""Motor revolutions per wheel revolution (ridgeback_hardware.cpp:50): the ``gear_ratio`` setting's default."""
ENCODER_COUNTS: Final = 1024
"""Encoder counts per motor revolution (ridgeback_hardware.cpp:51): the ``encoder_counts`` setting's default."""
DEVICES: Final = tuple(DEVICE_NUMBER[w] for w in WHEEL_ORDER)
"""The device numbers in the wheel order (FL, FR, RL, RR): 5, 4, 2, 3."""


def signed_ratio(wheel: Wheel, gear_ratio: float = GEAR_RATIO) -> float:
    """The wheel's gear ratio times its motor direction, as Clearpath gives it to each driver
    (ridgeback_hardware.cpp:70)."""
    return gear_ratio * MOTOR_DIRECTION[Wheel(wheel)]


def wheel_to_motor_rpm(wheel: Wheel, wheel_rad_s: float, gear_ratio: float = GEAR_RATIO) -> float:
    """A wheel speed [rad/s, positive forward] as its driver's speed set-point [motor RPM]."""
    return wheel_rad_s_to_motor_rpm(wheel_rad_s, signed_ratio(wheel, gear_ratio))


def motor_rpm_to_wheel(wheel: Wheel, motor_rpm: float, gear_ratio: float = GEAR_RATIO) -> float:
    """A driver's status speed [motor RPM] as its wheel's speed [rad/s, positive forward]."""
    return motor_rpm_to_wheel_rad_s(motor_rpm, signed_ratio(wheel, gear_ratio))


def motor_revs_to_wheel(wheel: Wheel, motor_revs: float, gear_ratio: float = GEAR_RATIO) -> float:
    """A driver's status position [motor revolutions] as its wheel's angle [rad, positive forward]."""
    return motor_revs_to_wheel_rad(motor_revs, signed_ratio(wheel, gear_ratio))
