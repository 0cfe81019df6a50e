"""Seeded Gaussian noise on motion-capture frames, as a real system's measurement error."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mocap_bridge.errors import MocapError
from mocap_bridge.frame import BodyPose, MocapFrame, Quaternion


class PoseNoise:
    """Adds zero-mean Gaussian noise to every pose of a frame; the truth it is given is not changed.

    position_std_m: per-axis standard deviation of positions [m] (x, y of the base; x, y, z of bodies).
    orientation_std_rad: per-axis standard deviation of a small rotation [rad] applied in the body frame
    (about z only for the base, whose yaw is then wrapped to [-pi, pi]). seed: the generator's seed, so
    that runs repeat. Zero deviations return exactly the input.
    """

    def __init__(self, position_std_m: float, orientation_std_rad: float, seed: int) -> None:
        for name, value in (("position_std_m", position_std_m), ("orientation_std_rad", orientation_std_rad)):
            if not (math.isfinite(value) and value >= 0.0):
                raise MocapError(f"{name} must be finite and >= 0, got {value}")
        self.position_std_m = position_std_m
        self.orientation_std_rad = orientation_std_rad
        self._rng = np.random.default_rng(seed)

    def apply(self, frame: MocapFrame) -> MocapFrame:
        """``frame`` with noise drawn for each pose, in the frame's body order."""
        x, y, yaw = frame.base
        dx, dy = self._rng.normal(0.0, self.position_std_m, 2)
        dyaw = self._rng.normal(0.0, self.orientation_std_rad)
        bodies = {name: self._body(pose) for name, pose in frame.bodies.items()}
        base = (float(x + dx), float(y + dy), math.remainder(yaw + dyaw, 2 * math.pi))
        return MocapFrame(stamp_ns=frame.stamp_ns, base=base, bodies=bodies)

    def _body(self, pose: BodyPose) -> BodyPose:
        position = np.asarray(pose.position) + self._rng.normal(0.0, self.position_std_m, 3)
        rotation = _rotation_vector_to_quaternion(self._rng.normal(0.0, self.orientation_std_rad, 3))
        px, py, pz = (float(v) for v in position)
        return BodyPose(position=(px, py, pz), quaternion=_multiply(pose.quaternion, rotation))


def _rotation_vector_to_quaternion(rotation: NDArray[np.float64]) -> Quaternion:
    """The unit quaternion (x, y, z, w) of a rotation vector [rad]."""
    angle = float(np.linalg.norm(rotation))
    if angle == 0.0:
        return (0.0, 0.0, 0.0, 1.0)
    ax, ay, az = (float(v) for v in rotation * (math.sin(0.5 * angle) / angle))
    return (ax, ay, az, math.cos(0.5 * angle))


def _multiply(q1: Quaternion, q2: Quaternion) -> Quaternion:
    """Hamilton product q1 q2 of quaternions (x, y, z, w)."""
    x1, y1, z1, w1 = q1
    x2, y2, z2, w2 = q2
    return (
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    )
