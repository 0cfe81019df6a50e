"""The bridge's statement of the capture system's up axis: a capture-frame pose in the stack's world (z up).

Motive streams y-up by default (its "Up Axis" streaming setting; Z up is the other choice). Its y-up frame
relates to the z-up world as ros-drivers/mocap_optitrack does it for Motive >= 2.0
(mocap_optitrack@4da94f0 ``src/rigid_body_publisher.cpp:61-68``)::

    x_world = x_motive      y_world = -z_motive      z_world = y_motive

An orientation is the same rotation written in the other basis (a change of basis ``C R C^T``, not a
rotation of the body): its quaternion's vector part maps like a position and ``w`` is unchanged,
``(qx, qy, qz, qw) -> (qx, -qz, qy, qw)``. A body at identity in Motive (level, facing Motive's +X) is at
identity in the world. With ``up_axis: z`` (Motive's Z-up streaming, or a Vicon/VRPN z-up server) poses pass
unchanged. The emulators state Motive's convention separately, in ``emulators.mocap.motive_axes``.
"""

from __future__ import annotations

from collections.abc import Sequence

UP_AXES = ("y", "z")


def capture_to_world(position: Sequence[float], quaternion: Sequence[float], up_axis: str
                     ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """A capture-frame pose (``up_axis`` up; position [m], quaternion (x, y, z, w)) in the world frame (z up)."""
    if up_axis not in UP_AXES:
        raise ValueError(f"up_axis must be 'y' or 'z', got {up_axis!r}")
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    if up_axis == "z":
        return (x, y, z), (qx, qy, qz, qw)
    return (x, -z, y), (qx, -qz, qy, qw)
