"""The driver and the emulator each state the Ridgeback's wiring; both agree with Clearpath's, restated in the test.

The expected numbers come from tests/clearpath_reference.py (Clearpath's ``ridgeback_hardware.cpp`` and
``driver.cpp``), never from the module under test; the emulator's module does not import the driver's.
"""

from __future__ import annotations

import ast
import math
from pathlib import Path

import clearpath_reference as clearpath
import pytest

from drivers.ridgeback import wiring as driver_wiring
from emulators.ridgeback import wiring as emulator_wiring
from mm_description.mecanum import WHEEL_ORDER, Wheel

REPO = Path(__file__).resolve().parents[1]


def test_the_wheel_order_is_front_left_front_right_rear_left_rear_right() -> None:
    assert [w.name for w in WHEEL_ORDER] == list(clearpath.WHEELS) and [int(w) for w in WHEEL_ORDER] == [0, 1, 2, 3]


def test_the_drivers_wiring_is_clearpaths() -> None:
    assert {w.name: n for w, n in driver_wiring.DEVICE_NUMBER.items()} == clearpath.DEVICE
    assert {n: w.name for n, w in driver_wiring.DEVICE_WHEEL.items()} == {n: w for w, n in clearpath.DEVICE.items()}
    assert driver_wiring.DEVICES == (5, 4, 2, 3)
    assert driver_wiring.GEAR_RATIO == clearpath.GEAR_RATIO and driver_wiring.ENCODER_COUNTS == 1024
    for wheel in WHEEL_ORDER:
        for omega in (1.0 / clearpath.WHEEL_RADIUS_M, -2.5, 0.0):
            # bit for bit: the same formula in the same order of operations as Clearpath's driver
            assert driver_wiring.wheel_to_motor_rpm(wheel, omega) == clearpath.setpoint_rpm(wheel.name, omega)
        assert driver_wiring.motor_rpm_to_wheel(wheel, 1234.5) == pytest.approx(
            clearpath.status_speed_rad_s(wheel.name, 1234.5), rel=1e-15)
        assert driver_wiring.motor_revs_to_wheel(wheel, -7.25) == pytest.approx(
            clearpath.status_position_rad(wheel.name, -7.25), rel=1e-15)
    # a forward wheel is a negative motor speed on the left (the issue's -4399.72 RPM at 1 m/s), positive on the right
    forward = 1.0 / clearpath.WHEEL_RADIUS_M
    assert driver_wiring.wheel_to_motor_rpm(Wheel.FL, forward) == pytest.approx(-4399.72, abs=0.005)
    assert driver_wiring.wheel_to_motor_rpm(Wheel.FR, forward) == pytest.approx(4399.72, abs=0.005)


def test_the_emulators_own_wiring_is_clearpaths() -> None:
    assert {w.name: n for w, n in emulator_wiring.DEVICE_NUMBER.items()} == clearpath.DEVICE
    assert emulator_wiring.GEARBOX_RATIO == clearpath.GEAR_RATIO and emulator_wiring.ENCODER_LINES == 1024
    for wheel in WHEEL_ORDER:
        rpm = clearpath.setpoint_rpm(wheel.name, 3.0)  # what Clearpath's host sends for 3 rad/s forward
        assert emulator_wiring.wheel_rad_s(wheel, rpm) == pytest.approx(3.0, rel=1e-12)
        assert emulator_wiring.motor_rpm(wheel, 3.0) == pytest.approx(rpm, rel=1e-12)
        # one wheel revolution forward reads back, through Clearpath's conversion, as +2 pi
        revs = emulator_wiring.motor_revs(wheel, 2.0 * math.pi)
        assert clearpath.status_position_rad(wheel.name, revs) == pytest.approx(2.0 * math.pi, rel=1e-12)


def test_the_emulator_never_imports_the_drivers_facts() -> None:
    for path in (REPO / "emulators" / "ridgeback").glob("*.py"):
        tree = ast.parse(path.read_text())
        names = [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        names += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        assert not [n for n in names if n.startswith("drivers")], path
