"""MuJoCo contact filtering: which families of geoms touch each other.

MuJoCo tests a geom pair if ``contype_a & conaffinity_b or contype_b & conaffinity_a``. Each family
below sets ``contype`` to its own bit and ``conaffinity`` to the families it touches, a symmetric
relation, so that: arm ↔ ground, arm ↔ scene and mobile base ↔ scene collide; robot links never touch
each other (the controller owns self-collision) and the mobile base, which has no vertical DoF,
never touches the ground.
"""

from dataclasses import dataclass

_ARM = 1 << 0
_MOBILE_BASE = 1 << 1
_GROUND = 1 << 2
_SCENE = 1 << 3


@dataclass(frozen=True)
class CollisionGroup:
    """The ``contype`` and ``conaffinity`` bit masks of one family of geoms."""

    contype: int
    conaffinity: int


ARM = CollisionGroup(contype=_ARM, conaffinity=_GROUND | _SCENE)
MOBILE_BASE = CollisionGroup(contype=_MOBILE_BASE, conaffinity=_SCENE)
GROUND = CollisionGroup(contype=_GROUND, conaffinity=_ARM)
SCENE = CollisionGroup(contype=_SCENE, conaffinity=_ARM | _MOBILE_BASE)
