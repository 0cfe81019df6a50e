"""Rigid-body placements in the conventions MuJoCo and URDF use.

Quaternions are ``(w, x, y, z)`` (MuJoCo's order) unless a name says ``xyzw`` (the ROS order that the
plant publishes).
"""

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class Pose:
    """A placement of a child frame in its parent frame.

    position: origin of the child frame [m]; quat_wxyz: its orientation, unit quaternion (w, x, y, z).
    """

    position: Vec3 = (0.0, 0.0, 0.0)
    quat_wxyz: Quat = (1.0, 0.0, 0.0, 0.0)

    @classmethod
    def from_xyz_rpy(cls, xyz: Vec3, rpy: Vec3) -> "Pose":
        """A URDF ``<origin xyz rpy>``: fixed-axis roll, pitch, yaw [rad], i.e. R = Rz(y) Ry(p) Rx(r)."""
        hr, hp, hy = (0.5 * a for a in rpy)
        cr, sr = math.cos(hr), math.sin(hr)
        cp, sp = math.cos(hp), math.sin(hp)
        cy, sy = math.cos(hy), math.sin(hy)
        quat = (
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        )
        return cls(position=xyz, quat_wxyz=quat)

    @classmethod
    def from_xy_yaw(cls, x: float, y: float, yaw: float, z: float = 0.0) -> "Pose":
        """A placement at (x, y, z) [m] rotated by ``yaw`` [rad] about the parent z axis."""
        return cls(position=(x, y, z), quat_wxyz=(math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)))

    def rotation_matrix(self) -> NDArray[np.float64]:
        """The 3x3 rotation matrix of ``quat_wxyz``."""
        w, x, y, z = self.quat_wxyz
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )

    def transform_point(self, point: Vec3) -> Vec3:
        """A point given in the child frame, expressed in the parent frame [m]."""
        p = self.rotation_matrix() @ np.asarray(point, dtype=float) + np.asarray(self.position)
        return (float(p[0]), float(p[1]), float(p[2]))


def wxyz_to_xyzw(quat_wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """Reorder a quaternion (w, x, y, z) to (x, y, z, w)."""
    return np.roll(np.asarray(quat_wxyz, dtype=float), -1)


def xyzw_to_wxyz(quat_xyzw: NDArray[np.float64]) -> NDArray[np.float64]:
    """Reorder a quaternion (x, y, z, w) to (w, x, y, z)."""
    return np.roll(np.asarray(quat_xyzw, dtype=float), 1)
