"""Wheel speeds [rad/s] <-> the motor RPM and revolutions the Puma drivers speak.

Facts:

- ``GEAR_RATIO`` 34.97 and ``ENCODER_COUNTS_PER_REV`` 1024: PROTOCOLS.md ("Ridgeback base and Puma motor
  drivers"); the real driver writes the counts with CONFIG_ENCODER_LINES and takes the gear ratio as a
  parameter (``puma_motor_driver/src/multi_puma_node.cpp``).
- The status speed and the speed set-point are motor RPM (before the gearbox) and the status position is
  motor revolutions: wheel rad/s = RPM * 2 pi / (60 * gear), wheel rad = revs * 2 pi / gear
  (``puma_motor_driver/src/driver.cpp``). The encoder counts do not enter the conversion: the driver
  itself counts encoder lines into revolutions.
- The real driver multiplies the gear ratio by a per-joint direction (+1/-1, ``joint_directions``) to
  mirror the motors of one side (``src/multi_puma_node.cpp``; ``config/dingo_o.yaml`` uses
  [1, -1, 1, -1] for front-left, front-right, rear-left, rear-right).

ASSUMPTION (no Ridgeback configuration is available locally): the Ridgeback is wired like the four-wheel
Dingo-O, the right-side motors mirrored: :data:`WHEEL_DIRECTION` = FL +1, FR -1, RL +1, RR -1. It is the
one place to change if the real robot differs. The kinematics (``mm_description.mecanum``) stays in wheel
terms (positive = rolling forward); only :func:`wheel_to_motor_rpm` and :func:`motor_rpm_to_wheel` apply it.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Final

from mm_description.mecanum import Wheel
from protocols.puma.errors import PumaProtocolError

GEAR_RATIO: Final = 34.97
"""Motor revolutions per wheel revolution (PROTOCOLS.md)."""
ENCODER_COUNTS_PER_REV: Final = 1024
"""Encoder counts (lines) per motor revolution, written with CONFIG_ENCODER_LINES (PROTOCOLS.md)."""

WHEEL_DIRECTION: Final = MappingProxyType({Wheel.FL: 1, Wheel.FR: -1, Wheel.RL: 1, Wheel.RR: -1})
"""Sign from a wheel's forward rotation to its motor's positive rotation (the assumption above)."""

RAD_S_PER_RPM: Final = 2.0 * math.pi / 60.0


def _finite(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise PumaProtocolError(f"{what} must be finite, got {value!r}")
    return value


def wheel_rad_s_to_motor_rpm(wheel_rad_s: float, gear_ratio: float = GEAR_RATIO) -> float:
    """Wheel angular speed [rad/s] -> motor speed [RPM] through the gearbox (no direction)."""
    return _finite(wheel_rad_s, "a wheel speed") * gear_ratio / RAD_S_PER_RPM


def motor_rpm_to_wheel_rad_s(motor_rpm: float, gear_ratio: float = GEAR_RATIO) -> float:
    """Motor speed [RPM] -> wheel angular speed [rad/s] through the gearbox (no direction)."""
    return _finite(motor_rpm, "a motor speed") * RAD_S_PER_RPM / gear_ratio


def motor_revs_to_wheel_rad(motor_revs: float, gear_ratio: float = GEAR_RATIO) -> float:
    """Motor position [revolutions] -> wheel angle [rad] (no direction)."""
    return _finite(motor_revs, "a motor position") * 2.0 * math.pi / gear_ratio


def wheel_rad_to_motor_revs(wheel_rad: float, gear_ratio: float = GEAR_RATIO) -> float:
    """Wheel angle [rad] -> motor position [revolutions] (no direction)."""
    return _finite(wheel_rad, "a wheel angle") * gear_ratio / (2.0 * math.pi)


def motor_revs_to_counts(motor_revs: float, counts_per_rev: int = ENCODER_COUNTS_PER_REV) -> float:
    """Motor position [revolutions] -> encoder counts."""
    return _finite(motor_revs, "a motor position") * counts_per_rev


def wheel_to_motor_rpm(wheel: Wheel, wheel_rad_s: float) -> float:
    """The speed set-point [motor RPM] of one wheel's driver, with the wheel's mounting direction."""
    return WHEEL_DIRECTION[Wheel(wheel)] * wheel_rad_s_to_motor_rpm(wheel_rad_s)


def motor_rpm_to_wheel(wheel: Wheel, motor_rpm: float) -> float:
    """A driver's status speed [motor RPM] as the wheel's speed [rad/s], with the mounting direction."""
    return WHEEL_DIRECTION[Wheel(wheel)] * motor_rpm_to_wheel_rad_s(motor_rpm)


def motor_revs_to_wheel(wheel: Wheel, motor_revs: float) -> float:
    """A driver's status position [motor revolutions] as the wheel's angle [rad], with the direction."""
    return WHEEL_DIRECTION[Wheel(wheel)] * motor_revs_to_wheel_rad(motor_revs)
