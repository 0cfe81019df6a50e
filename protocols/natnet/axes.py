"""Motive's up axis and the stack's world frame (z up): one rotation, applied once each way.

Motive streams y-up by default. Its ground plane is X-Z; this project takes Motive's X as the world's x,
Motive's Y as the world's z (up) and Motive's Z as minus the world's y, which keeps both frames
right-handed::

    x_motive = x_world      y_motive = z_world      z_motive = -y_world

That is a rotation of -90 degrees about x: ``p_motive = R p_world``, ``q_motive = q_R * q_world`` with
``q_R = (-sin 45deg, 0, 0, cos 45deg)`` (x, y, z, w). With ``up_axis: z`` (Motive's "Z up" streaming
option) the poses pass unchanged. The emulator applies :func:`world_to_capture` when it encodes a frame,
the bridge's ``natnet`` backend :func:`capture_to_world` when it decodes one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

UP_AXES = ("y", "z")
_H = math.sqrt(0.5)


def _multiply(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a b of quaternions (x, y, z, w)."""
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


def _check(up_axis: str) -> None:
    if up_axis not in UP_AXES:
        raise ValueError(f"up_axis must be 'y' or 'z', got {up_axis!r}")


def world_to_capture(position: Sequence[float], quaternion: Sequence[float], up_axis: str
                     ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """A world pose (z up) in the capture system's frame (``up_axis`` up)."""
    _check(up_axis)
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    if up_axis == "z":
        return (x, y, z), (qx, qy, qz, qw)
    return (x, z, -y), _multiply((-_H, 0.0, 0.0, _H), (qx, qy, qz, qw))


def capture_to_world(position: Sequence[float], quaternion: Sequence[float], up_axis: str
                     ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """A capture-frame pose (``up_axis`` up) in the world frame (z up): the inverse of :func:`world_to_capture`."""
    _check(up_axis)
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    if up_axis == "z":
        return (x, y, z), (qx, qy, qz, qw)
    return (x, -z, y), _multiply((_H, 0.0, 0.0, _H), (qx, qy, qz, qw))
