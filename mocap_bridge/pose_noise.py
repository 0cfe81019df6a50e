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
    (about z only for the base, whose yaw is then wrapped to [-pi, pi]). seed: the generators' seed, so
    that runs repeat. The base and each body (by name) draw from their own stream, so the noise of a pose
    depends only on the seed and how many frames held that pose: not on which other bodies a frame holds
    (in simulation, body poses arrive on their own schedule). Zero deviations return exactly the input.
    """

    def __init__(self, position_std_m: float, orientation_std_rad: float, seed: int) -> None:
        for name, value in (("position_std_m", position_std_m), ("orientation_std_rad", orientation_std_rad)):
            if not (math.isfinite(value) and value >= 0.0):
                raise MocapError(f"{name} must be finite and >= 0, got {value}")
        self.position_std_m = position_std_m
        self.orientation_std_rad = orientation_std_rad
        self._seed = seed
        self._rng = np.random.default_rng(seed)
        self._body_rngs: dict[str, np.random.Generator] = {}

    def apply(self, frame: MocapFrame) -> MocapFrame:
        """``frame`` with noise drawn for each pose, from that pose's stream."""
        dx, dy = self._rng.normal(0.0, self.position_std_m, 2)
        dyaw = self._rng.normal(0.0, self.orientation_std_rad)
        bodies = {name: self._body(name, pose) for name, pose in frame.bodies.items()}
        base = None
        if frame.base is not None:
            x, y, yaw = frame.base
            base = (float(x + dx), float(y + dy), math.remainder(yaw + dyaw, 2 * math.pi))
        return MocapFrame(stamp_ns=frame.stamp_ns, base=base, bodies=bodies, lost=frame.lost)

    def _body(self, name: str, pose: BodyPose) -> BodyPose:
        rng = self._body_rngs.get(name)
        if rng is None:  # a stream of its own, derived from the seed and the name
            rng = np.random.default_rng(np.random.SeedSequence(self._seed, spawn_key=(1, *name.encode())))
            self._body_rngs[name] = rng
        position = np.asarray(pose.position) + rng.normal(0.0, self.position_std_m, 3)
        rotation = _rotation_vector_to_quaternion(rng.normal(0.0, self.orientation_std_rad, 3))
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
