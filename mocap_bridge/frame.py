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

    base: the robot base's planar pose (x [m], y [m], yaw [rad] in [-pi, pi]) in the world frame, or None
    while the capture system does not track it (the bridge then withholds the pose and reports it);
    bodies: the other tracked bodies (people, objects) by name; lost: the names of configured bodies the
    system does not track in this frame (the base's name included when ``base`` is None).
    """

    stamp_ns: int
    base: tuple[float, float, float] | None
    bodies: Mapping[str, BodyPose]
    lost: tuple[str, ...] = ()
