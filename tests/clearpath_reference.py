"""Clearpath's own formulas for the Ridgeback's four Puma drivers, restated for the golden-vector tests.

Everything here is restated from Clearpath's sources (facts, no code), each with the file and line at the mirror's
commit; nothing is taken from the project's codec or constants (``protocols.puma``, ``drivers.ridgeback``,
``emulators.ridgeback``), so that a test comparing the project against these numbers can fail.

- ``ridgeback_robot@edf33be ridgeback_base/src/ridgeback_hardware.cpp:53-55``: the joints front-left,
  front-right, rear-left, rear-right are the Puma devices 5, 4, 2, 3 with the directions -1, +1, -1, +1;
  ``:50`` the gear ratio 34.97; ``:70`` each driver's gear ratio is ``gear_ratio * direction``.
- ``puma_motor_driver@e4ca4ce (melodic-devel) src/driver.cpp:109-112`` rad/s -> RPM is ``(60 * gear) / (2 pi)``;
  ``:199-203`` the speed set-point is ``cmd * that`` sent as 16.16 (``:142-150``: ``int32(65536 * value)``,
  truncated toward zero, little-endian); ``:622-626`` the status speed reads back as ``RPM * 2 pi / (gear * 60)``,
  ``:616-620`` the position as ``revs * 2 pi / gear``. ``include/puma_motor_driver/driver.h:374`` stores the gear
  ratio as a ``float``: :func:`setpoint_raw_as_compiled` rounds it as the compiled driver does.
- ``ridgeback@f38b789 (ridgeback/ridgeback) ridgeback_control/src/mecanum_drive_controller.cpp:266-269``: the
  wheel speeds of a twist (wheel0 front-left, wheel1 rear-left, wheel2 rear-right, wheel3 front-right);
  ``:427`` k = (wheel_separation_x + wheel_separation_y) / 2 with ``config/control.yaml:17-18`` 0.638 and
  0.551 (k = 0.5945 m); the wheel radius 0.0759 m (``ridgeback_description/urdf/ridgeback.urdf.xacro:5``).
  ``src/odometry.cpp:99-101``: the body twist of the four wheel speeds.
"""

from __future__ import annotations

import math
import struct

import numpy as np

WHEELS = ("FL", "FR", "RL", "RR")
"""The project's wheel order (a name order only)."""
DEVICE = {"FL": 5, "FR": 4, "RL": 2, "RR": 3}
"""ridgeback_hardware.cpp:53-54: joint_canids {5, 4, 2, 3} for front-left, front-right, rear-left, rear-right."""
DIRECTION = {"FL": -1.0, "FR": 1.0, "RL": -1.0, "RR": 1.0}
"""ridgeback_hardware.cpp:55: joint_directions {-1, 1, -1, 1}, same order."""
GEAR_RATIO = 34.97
"""ridgeback_hardware.cpp:50: the gear_ratio parameter's default."""
WHEEL_RADIUS_M = 0.0759
"""ridgeback.urdf.xacro:5."""
K_M = (0.638 + 0.551) / 2.0
"""mecanum_drive_controller.cpp:427 with control.yaml:17-18."""


def wheel_speeds(vx: float, vy: float, wz: float, *, r: float = WHEEL_RADIUS_M, k: float = K_M) -> dict[str, float]:
    """mecanum_drive_controller.cpp:266-269: the joint velocity commands [rad/s] of a twist, by wheel."""
    return {"FL": (vx - vy - k * wz) / r,   # w0, front_left_wheel
            "RL": (vx + vy - k * wz) / r,   # w1, rear_left_wheel
            "RR": (vx - vy + k * wz) / r,   # w2, rear_right_wheel
            "FR": (vx + vy + k * wz) / r}   # w3, front_right_wheel


def setpoint_rpm(wheel: str, omega_rad_s: float, gear: float = GEAR_RATIO) -> float:
    """driver.cpp:109-112 and :199-203 with ridgeback_hardware.cpp:70: the SpeedSet value [motor RPM]."""
    ratio = gear * DIRECTION[wheel]
    return omega_rad_s * ((60 * ratio) / (2 * math.pi))


def fixed16_16(value: float) -> bytes:
    """driver.cpp:142-150: ``int32(65536 * value)`` (a C cast truncates toward zero), little-endian."""
    return struct.pack("<i", int(float(1 << 16) * value))


def setpoint_raw_as_compiled(wheel: str, omega_rad_s: float, gear: float = GEAR_RATIO) -> int:
    """The raw 16.16 integer the compiled driver sends: its gear ratio is a float (driver.h:374), ``60 * gear``
    a float product, the rest double (driver.cpp:111, :202, :147)."""
    ratio = np.float32(np.float32(gear * DIRECTION[wheel]))
    per = float(np.float32(60) * ratio) / (2 * math.pi)
    return int(float(1 << 16) * (omega_rad_s * per))


def status_speed_rad_s(wheel: str, motor_rpm: float, gear: float = GEAR_RATIO) -> float:
    """driver.cpp:622-626: a status speed [motor RPM] as the joint velocity [rad/s]."""
    return motor_rpm * ((2 * math.pi) / (gear * DIRECTION[wheel] * 60))


def status_position_rad(wheel: str, motor_revs: float, gear: float = GEAR_RATIO) -> float:
    """driver.cpp:616-620: a status position [motor revolutions] as the joint position [rad]."""
    return motor_revs * ((2 * math.pi) / (gear * DIRECTION[wheel]))


def body_twist(speeds: dict[str, float], *, r: float = WHEEL_RADIUS_M, k: float = K_M) -> tuple[float, float, float]:
    """odometry.cpp:99-101 (wheel0 FL, wheel1 RL, wheel2 RR, wheel3 FR): the body twist of four joint velocities."""
    w0, w1, w2, w3 = speeds["FL"], speeds["RL"], speeds["RR"], speeds["FR"]
    return (0.25 * r * (w0 + w1 + w2 + w3),
            0.25 * r * (-w0 + w1 - w2 + w3),
            0.25 * r / k * (-w0 - w1 + w2 + w3))


def decode_fixed16_16(data: bytes) -> float:
    """The value of 4 bytes of little-endian int32 16.16 (driver.h:354-357)."""
    return struct.unpack("<i", data)[0] / float(1 << 16)
