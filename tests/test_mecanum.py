"""Mecanum kinematics and planar odometry of the base (mm_description.mecanum)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mm_description.geometry import WHEEL_LEVER_M, WHEEL_RADIUS_M
from mm_description.mecanum import (
    WHEEL_ORDER,
    Wheel,
    integrate_twist,
    twist_from_wheel_speeds,
    wheel_speeds_from_twist,
)
from stackbase.errors import InputError

R, K = WHEEL_RADIUS_M, WHEEL_LEVER_M


def test_geometry_of_protocols_md() -> None:
    assert R == 0.0759 and K == pytest.approx(0.5945)
    assert [w.name for w in WHEEL_ORDER] == ["FL", "FR", "RL", "RR"]


def test_inverse_then_forward_returns_the_twist() -> None:
    rng = np.random.default_rng(7)
    for twist in rng.uniform(-2.0, 2.0, size=(200, 3)):
        assert np.allclose(twist_from_wheel_speeds(wheel_speeds_from_twist(twist)), twist, atol=1e-12, rtol=0)


def test_the_formulas_of_protocols_md() -> None:
    vx, vy, wz = 0.3, -0.2, 0.7
    w = wheel_speeds_from_twist([vx, vy, wz])
    assert w[Wheel.FL] == pytest.approx((vx - vy - K * wz) / R)
    assert w[Wheel.RL] == pytest.approx((vx + vy - K * wz) / R)
    assert w[Wheel.RR] == pytest.approx((vx - vy + K * wz) / R)
    assert w[Wheel.FR] == pytest.approx((vx + vy + K * wz) / R)


def test_pure_forward_turns_all_wheels_equally() -> None:
    w = wheel_speeds_from_twist([0.5, 0.0, 0.0])
    assert np.allclose(w, 0.5 / R)


def test_pure_sideways_left() -> None:
    w = wheel_speeds_from_twist([0.0, 0.4, 0.0])
    s = 0.4 / R
    assert np.allclose(w, [-s, s, s, -s])  # FL and RR backward, FR and RL forward


def test_pure_rotation_counter_clockwise() -> None:
    w = wheel_speeds_from_twist([0.0, 0.0, 1.0])
    s = K / R
    assert np.allclose(w, [-s, s, -s, s])  # left side backward, right side forward


def test_diagonal_forward_left_stops_two_wheels() -> None:
    w = wheel_speeds_from_twist([0.3, 0.3, 0.0])
    assert w[Wheel.FL] == pytest.approx(0.0, abs=1e-12) and w[Wheel.RR] == pytest.approx(0.0, abs=1e-12)
    assert w[Wheel.FR] == pytest.approx(0.6 / R) and w[Wheel.RL] == pytest.approx(0.6 / R)


def test_forward_is_least_squares_for_inconsistent_wheels() -> None:
    twist = twist_from_wheel_speeds([1.0, 0.0, 0.0, 0.0])
    assert np.allclose(twist, [R / 4, -R / 4, -R / (4 * K)])


def test_bad_inputs() -> None:
    with pytest.raises(InputError):
        wheel_speeds_from_twist([0.0, math.nan, 0.0])
    with pytest.raises(InputError):
        wheel_speeds_from_twist([0.0, 0.0])
    with pytest.raises(InputError):
        twist_from_wheel_speeds([0.0, 0.0, 0.0, math.inf])
    with pytest.raises(InputError):
        integrate_twist([0, 0, 0], [0, 0, 0], -1.0)


def test_odometry_straight_and_sideways_in_a_rotated_frame() -> None:
    pose = integrate_twist([1.0, 2.0, math.pi / 2], [0.5, 0.0, 0.0], 2.0)
    assert np.allclose(pose, [1.0, 3.0, math.pi / 2])
    pose = integrate_twist([0.0, 0.0, 0.0], [0.0, 0.25, 0.0], 4.0)
    assert np.allclose(pose, [0.0, 1.0, 0.0])


def test_odometry_arc_is_exact() -> None:
    # vx = 1, wz = 1 for pi/2 s: a quarter circle of radius 1 around (0, 1)
    pose = integrate_twist([0.0, 0.0, 0.0], [1.0, 0.0, 1.0], math.pi / 2)
    assert np.allclose(pose, [1.0, 1.0, math.pi / 2], atol=1e-12)
    # many small steps agree with one step (the exponential composes)
    many = np.zeros(3)
    for _ in range(1000):
        many = integrate_twist(many, [0.3, -0.2, 0.8], 0.002)
    assert np.allclose(many, integrate_twist([0.0, 0.0, 0.0], [0.3, -0.2, 0.8], 2.0), atol=1e-9)


def test_odometry_yaw_wraps() -> None:
    pose = integrate_twist([0.0, 0.0, 3.0], [0.0, 0.0, 1.0], 1.0)
    assert -math.pi <= pose[2] < math.pi and pose[2] == pytest.approx(4.0 - 2 * math.pi)
