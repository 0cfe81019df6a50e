"""Where the robot can put its base and its end effector: the checks a target must pass to be tried.

Bounds, not a solver: a target outside them is certainly unreachable (refused with the bound it breaks);
one inside may still be hard to reach, which the controller's task errors then show. The EE bounds come
from the UR10 URDF's joint offsets (a chain cannot reach farther than the sum of its links):

- the shoulder-lift joint sits ``shoulder_height_m`` above the arm mount and ``shoulder_offset_m`` away
  from the mount's vertical axis (it turns with the shoulder pan);
- from there the EE point is at most ``reach_m`` away (upper arm, forearm, wrists, flange, gripped object);
- the ground (z = 0) is the only obstacle of the scene.
"""

from __future__ import annotations

import functools
import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass

from mm_description.geometry import ARM_MOUNT_XYZ_M, EE_OFFSET_M, TOOL_FRAME
from mm_description.limits import BASE_WORKSPACE_M
from mm_description.urdf import ur10_urdf_path
from stackbase.errors import DescriptionError, InputError

GROUND_Z_M = 0.0
"""Height of the floor [m]: the EE point stays above it."""


@dataclass(frozen=True)
class ArmReach:
    """Reach of the UR10 from its mount, from the URDF (see the module docstring) [m]."""

    shoulder_height_m: float
    shoulder_offset_m: float
    reach_m: float

    @property
    def max_height_m(self) -> float:
        """Highest the EE point can be above the floor [m]."""
        return float(ARM_MOUNT_XYZ_M[2]) + self.shoulder_height_m + self.reach_m

    @property
    def horizontal_reach_m(self) -> float:
        """Farthest the EE point can be from the base's (x, y), horizontally [m]."""
        return float(math.hypot(ARM_MOUNT_XYZ_M[0], ARM_MOUNT_XYZ_M[1])) + self.shoulder_offset_m + self.reach_m


@functools.cache
def arm_reach() -> ArmReach:
    """The UR10's reach, read from the joint origins of the URDF (base_link to tool0), plus the EE offset."""
    path = ur10_urdf_path()
    try:
        joints = list(ET.parse(path).getroot().iter("joint"))
    except ET.ParseError as exc:
        raise DescriptionError(f"cannot parse the UR10 URDF {path}: {exc}") from exc
    parent: dict[str, str] = {}
    offset: dict[str, float] = {}
    for joint in joints:
        child, up, origin = joint.find("child"), joint.find("parent"), joint.find("origin")
        if child is None or up is None:
            continue
        xyz = (origin.get("xyz") if origin is not None else None) or "0 0 0"
        parent[child.get("link", "")] = up.get("link", "")
        offset[child.get("link", "")] = math.hypot(*(float(v) for v in xyz.split()))
    offsets: list[float] = []
    link = TOOL_FRAME
    while link in parent and link != "base_link":
        offsets.append(offset[link])
        link = parent[link]
    if link != "base_link" or len(offsets) < 3:
        raise DescriptionError(f"the UR10 URDF {path} has no joint chain from base_link to {TOOL_FRAME}")
    offsets.reverse()  # base_link outward: shoulder pan (height), shoulder lift (offset), then the links
    return ArmReach(shoulder_height_m=offsets[0], shoulder_offset_m=offsets[1], reach_m=sum(offsets[2:]) + EE_OFFSET_M)


def check_base_target(position: Sequence[float], what: str = "base target") -> None:
    """Refuse a base position (x, y) [m] outside the workspace the controller plans in."""
    x, y = position[0], position[1]
    if not (abs(x) <= BASE_WORKSPACE_M and abs(y) <= BASE_WORKSPACE_M):
        raise InputError(f"{what} ({x:g}, {y:g}) m is outside the base workspace |x|, |y| <= {BASE_WORKSPACE_M:g} m")


def check_ee_target(position: Sequence[float], frame: str = "world", what: str = "EE target") -> None:
    """Refuse an EE point (x, y, z) [m] the arm cannot reach: above its highest point, under the floor, or
    (in the world frame) farther from the base workspace, or (in the base frame) from the base, than its reach."""
    reach = arm_reach()
    x, y, z = position[0], position[1], position[2]
    if z > reach.max_height_m:
        raise InputError(f"{what} height {z:g} m is above the highest the EE can reach, {reach.max_height_m:.2f} m")
    if z < GROUND_Z_M:
        raise InputError(f"{what} height {z:g} m is under the floor (z >= {GROUND_Z_M:g} m)")
    limit = reach.horizontal_reach_m
    if frame == "base":
        if math.hypot(x, y) > limit:
            raise InputError(f"{what} ({x:g}, {y:g}) m in the base frame is farther than the arm reaches, "
                             f"{limit:.2f} m")
    elif not (abs(x) <= BASE_WORKSPACE_M + limit and abs(y) <= BASE_WORKSPACE_M + limit):
        raise InputError(f"{what} ({x:g}, {y:g}) m is beyond reach of the base workspace "
                         f"(|x|, |y| <= {BASE_WORKSPACE_M:g} + {limit:.2f} m)")
