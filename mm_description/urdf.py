"""Where the UR10 URDF is: example-robot-data 6 ships it, without a Python loader for it.

Located through the package metadata, so nothing heavy (Pinocchio) is imported to find it.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from stackbase.errors import DescriptionError

_UR10_URDF = "cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur10_robot.urdf"


def ur10_urdf_path() -> Path:
    """Path of the UR10 URDF of example-robot-data (nominal kinematics)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise DescriptionError("example-robot-data is not installed; install example-robot-data>=6") from exc
    path = Path(str(dist.locate_file(_UR10_URDF)))
    if not path.is_file():
        raise DescriptionError(f"UR10 URDF not found at {path} (example-robot-data {dist.version})")
    return path
