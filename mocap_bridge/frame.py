"""One motion-capture frame: every tracked pose at one capture time."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

Position = tuple[float, ...]
"""(x, y, z) in the world [m]."""
Quaternion = tuple[float, ...]
"""Orientation (x, y, z, w), unit norm."""


@dataclass(frozen=True)
class BodyPose:
    """A tracked body's pose in the world frame."""

    position: Position
    quaternion: Quaternion


@dataclass(frozen=True)
class MocapFrame:
    """What the motion-capture system saw at ``stamp_ns`` [ns, stack clock].

    base: the robot base's planar pose (x [m], y [m], yaw [rad] in [-pi, pi]) in the world frame;
    bodies: the other tracked bodies (people, objects) by name.
    """

    stamp_ns: int
    base: tuple[float, float, float]
    bodies: Mapping[str, BodyPose]
