"""Wheel speeds and angles <-> the motor RPM and revolutions the Puma drivers speak, through a gear ratio.

Facts (``puma_motor_driver@e4ca4ce src/driver.cpp``): the speed set-point and the status speed are motor RPM
(before the gearbox) and the status position is motor revolutions; the host converts with its gear ratio:
RPM = rad/s x (60 x ratio) / (2 pi) (``:109-112``, ``:199-203``), rad/s = RPM x 2 pi / (ratio x 60) (``:622-626``),
rad = revs x 2 pi / ratio (``:616-620``). The encoder counts do not enter: the firmware counts encoder lines into
revolutions.

No wheel is named here: which device drives which wheel, in which direction, and the gear ratio are facts the
driver (``drivers/ridgeback/wiring.py``) and the emulator (``emulators/ridgeback/wiring.py``) each state. A
direction enters as the sign of ``ratio``, as Clearpath's host hands ``gear_ratio * direction`` to each driver.
"""

from __future__ import annotations

import math

from protocols.puma.errors import PumaProtocolError


def _finite(value: float, what: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise PumaProtocolError(f"{what} must be finite, got {value!r}")
    return value


def _ratio(ratio: float) -> float:
    ratio = _finite(ratio, "a gear ratio")
    if ratio == 0.0:
        raise PumaProtocolError("a gear ratio must not be zero")
    return ratio


def wheel_rad_s_to_motor_rpm(wheel_rad_s: float, ratio: float) -> float:
    """Wheel angular speed [rad/s] -> motor speed [RPM] through the (signed) gear ratio, in the order of operations
    of Clearpath's driver (so that the 16.16 bytes agree with it)."""
    return _finite(wheel_rad_s, "a wheel speed") * ((60.0 * _ratio(ratio)) / (2.0 * math.pi))


def motor_rpm_to_wheel_rad_s(motor_rpm: float, ratio: float) -> float:
    """Motor speed [RPM] -> wheel angular speed [rad/s] through the (signed) gear ratio."""
    return _finite(motor_rpm, "a motor speed") * ((2.0 * math.pi) / (_ratio(ratio) * 60.0))


def motor_revs_to_wheel_rad(motor_revs: float, ratio: float) -> float:
    """Motor position [revolutions] -> wheel angle [rad] through the (signed) gear ratio."""
    return _finite(motor_revs, "a motor position") * ((2.0 * math.pi) / _ratio(ratio))


def wheel_rad_to_motor_revs(wheel_rad: float, ratio: float) -> float:
    """Wheel angle [rad] -> motor position [revolutions] through the (signed) gear ratio."""
    return _finite(wheel_rad, "a wheel angle") * _ratio(ratio) / (2.0 * math.pi)


def motor_revs_to_counts(motor_revs: float, counts_per_rev: int) -> float:
    """Motor position [revolutions] -> encoder counts."""
    return _finite(motor_revs, "a motor position") * counts_per_rev
