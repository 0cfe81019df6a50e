"""Self-collision model: spheres fixed to robot frames and the pairs that must stay apart.

Sizes and pairs follow the authors' configuration (REFERENCE.md): base sphere r 0.6 at z -0.08;
equipment rack, a vertical cylinder r 0.325 at (-0.45, 0, 0.75) in the base frame; upper arm 4 spheres,
forearm 3, wrist 1 and wrist 3 one each (r 0.15); the gripped object r 0.26 at the EE point. Centres are
placed on the link axes of the example-robot-data URDF frames (its upper arm and forearm extend along
their local z axes). Safety margin 0.05 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from htmpc.model.kinematics import Kinematics
from mm_description.geometry import BASE_FRAME, EE_FRAME


@dataclass(frozen=True)
class Sphere:
    """A collision body: a sphere, or a vertical (world z) cylinder of infinite height.

    Attributes:
        name: unique name, e.g. ``upper_arm_2``.
        group: body group used to declare pairs, e.g. ``upper_arm``.
        frame: Pinocchio frame the centre is fixed to.
        offset: centre in that frame [m].
        radius: [m].
        vertical_cylinder: distances are measured in the horizontal plane only.
    """

    name: str
    group: str
    frame: str
    offset: tuple[float, float, float]
    radius: float
    vertical_cylinder: bool = False


_UPPER_ARM_TUBE_Y = 0.168 - 0.220941  # tube offset along the lift axis, from the shoulder-lift joint [m]

DEFAULT_SPHERES: tuple[Sphere, ...] = (
    Sphere("base", "base", BASE_FRAME, (0.0, 0.0, -0.08), 0.6),
    Sphere("rack", "rack", BASE_FRAME, (-0.45, 0.0, 0.75), 0.325, vertical_cylinder=True),
    Sphere("upper_arm_0", "upper_arm", "upper_arm_link", (0.0, -0.220941, 0.0), 0.15),
    Sphere("upper_arm_1", "upper_arm", "upper_arm_link", (0.0, _UPPER_ARM_TUBE_Y, 0.0), 0.15),
    Sphere("upper_arm_2", "upper_arm", "upper_arm_link", (0.0, _UPPER_ARM_TUBE_Y, 0.2), 0.15),
    Sphere("upper_arm_3", "upper_arm", "upper_arm_link", (0.0, _UPPER_ARM_TUBE_Y, 0.4), 0.15),
    Sphere("forearm_0", "forearm", "forearm_link", (0.0, 0.0, 0.0), 0.15),
    Sphere("forearm_1", "forearm", "forearm_link", (0.0, 0.0, 0.2), 0.15),
    Sphere("forearm_2", "forearm", "forearm_link", (0.0, 0.0, 0.4), 0.15),
    Sphere("wrist_1", "wrist", "wrist_1_link", (0.0, 0.0, 0.0), 0.15),
    Sphere("wrist_3", "wrist", "wrist_3_link", (0.0, 0.0, 0.0), 0.15),
    Sphere("tool", "tool", EE_FRAME, (0.0, 0.0, 0.0), 0.26),
)

DEFAULT_GROUP_PAIRS: tuple[tuple[str, str], ...] = (
    ("forearm", "base"),
    ("base", "wrist"),
    ("base", "tool"),
    ("upper_arm", "wrist"),
    ("upper_arm", "tool"),
    ("forearm", "tool"),
    ("forearm", "rack"),
)


class CollisionModel:
    """Signed distances of the declared sphere pairs as a symbolic function of q.

    ``distances(kin)`` returns an SX vector, one entry per pair, of centre distance minus both radii
    [m]; the constraint is ``distance >= margin``.
    """

    def __init__(
        self,
        spheres: tuple[Sphere, ...] = DEFAULT_SPHERES,
        group_pairs: tuple[tuple[str, str], ...] = DEFAULT_GROUP_PAIRS,
    ) -> None:
        groups = {s.group for s in spheres}
        unknown = {g for pair in group_pairs for g in pair} - groups
        if unknown:
            raise ValueError(f"collision pairs name unknown groups {sorted(unknown)}; known {sorted(groups)}")
        self.spheres = spheres
        self.pairs: list[tuple[Sphere, Sphere]] = [
            (a, b) for ga, gb in group_pairs for a in spheres if a.group == ga for b in spheres if b.group == gb
        ]

    @property
    def pair_names(self) -> list[str]:
        return [f"{a.name}-{b.name}" for a, b in self.pairs]

    def distances(self, kin: Kinematics) -> ca.SX:
        centres = {s.name: kin.position(s.frame, np.array(s.offset)) for s in self.spheres}
        out = []
        for a, b in self.pairs:
            diff = centres[a.name] - centres[b.name]
            if a.vertical_cylinder or b.vertical_cylinder:
                diff = diff[:2]
            out.append(ca.sqrt(ca.sumsqr(diff)) - a.radius - b.radius)
        return ca.vertcat(*out)
