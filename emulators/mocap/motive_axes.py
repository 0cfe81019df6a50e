"""The emulators' statement of Motive's axes: how Motive streams a pose of the stack's world (z up, metres).

Motive's "Up Axis" streaming setting is Y up by default, Z up the alternative; a NatNet client can ask the
server which with the "UpAxis" request (1 = Y, 2 = Z; NatNet SDK SampleClient3D,
mje-nz/natnet-sdk-mirror@5a8a379 ``Samples/SampleClient3D/SampleClient3D.cpp:81-82, 698-701``). Both frames are
right-handed and share X; the SDK's sample states the relation between them (SampleClient3D.cpp:374-391)::

    X_yup = X_zup      Y_yup = Z_zup      Z_yup = -Y_zup

The stack's world is Motive's Z-up frame (ros-drivers/mocap_optitrack@4da94f0
``src/rigid_body_publisher.cpp:61-68`` converts Motive >= 2.0 poses to z-up the same way). A body's
orientation is the same rotation written in the other basis, so its quaternion's vector part maps like a
position and ``w`` is unchanged: a level body facing the world's +x streams at identity in both settings.

This module is the emulators' own: the bridge states the same facts separately (``mocap_bridge.axes``) and
the emulators never import it.
"""

from __future__ import annotations

from collections.abc import Sequence

UP_AXES = ("y", "z")
"""Motive's streaming up-axis settings."""
UP_AXIS_CODES = {"y": 1, "z": 2}
"""The answer to the "UpAxis" request for each setting (SampleClient3D.cpp:81-82)."""


def world_to_motive(position: Sequence[float], quaternion: Sequence[float], up_axis: str
                    ) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
    """A world pose (z up; position [m], quaternion (x, y, z, w)) as Motive streams it with ``up_axis`` up."""
    if up_axis not in UP_AXES:
        raise ValueError(f"up_axis must be 'y' or 'z', got {up_axis!r}")
    x, y, z = (float(v) for v in position)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    if up_axis == "z":
        return (x, y, z), (qx, qy, qz, qw)
    return (x, z, -y), (qx, qz, -qy, qw)
