"""The delivery scene: six chairs around the origin and three people to serve (REFERENCE.md, "Delivery
tasks").

Each person stands ``PERSON_STANDOFF_M`` beyond its delivery EE target, on the line from the origin
through the target, facing the origin, so the target is in front of them. People are MuJoCo mocap
bodies (``Plant.set_mocap_pose`` moves them); chairs are static. Body frames sit on the ground.
"""

import math

import mujoco

from simplant import collision_groups
from simplant.pose import Pose

CHAIR_POSITIONS_M: tuple[tuple[float, float], ...] = (
    (0.0, -3.0),
    (-3.25, -1.0),
    (-3.25, 1.0),
    (0.0, 3.0),
    (3.25, 1.0),
    (3.25, -1.0),
)
"""Chair centres on the ground (x, y) [m]."""
DELIVERY_EE_TARGETS_M: tuple[tuple[float, float, float], ...] = (
    (0.0, 2.0, 0.8),
    (2.5, -1.0, 0.8),
    (-2.5, -1.0, 0.8),
)
"""EE delivery targets (x, y, z) [m], in serving order."""
PERSON_STANDOFF_M = 0.35
"""Distance of a person's vertical axis beyond their EE target, away from the origin [m]; it leaves
0.2 m between the target and the person and keeps the person clear of the chair behind them."""

CHAIR_NAMES: tuple[str, ...] = tuple(f"chair_{i + 1}" for i in range(len(CHAIR_POSITIONS_M)))
PERSON_NAMES: tuple[str, ...] = tuple(f"person_{i + 1}" for i in range(len(DELIVERY_EE_TARGETS_M)))

_SEAT_HALF_M = (0.2, 0.2, 0.225)
_BACKREST_HALF_M = (0.025, 0.2, 0.225)
_PERSON_RADIUS_M = 0.15
_PERSON_TORSO_TOP_M = 1.45
_HEAD_RADIUS_M = 0.11
_CHAIR_RGBA = (0.55, 0.4, 0.25, 1.0)
_PERSON_RGBA = (0.2, 0.45, 0.8, 1.0)


def _facing_origin(x: float, y: float) -> Pose:
    """A ground placement at (x, y) whose +x axis points at the origin."""
    return Pose.from_xy_yaw(x, y, math.atan2(-y, -x))


def person_pose(target: tuple[float, float, float]) -> Pose:
    """Where the person served at EE ``target`` [m] stands: ground placement facing the origin."""
    x, y, _ = target
    scale = 1.0 + PERSON_STANDOFF_M / math.hypot(x, y)
    return _facing_origin(scale * x, scale * y)


PERSON_POSES: tuple[Pose, ...] = tuple(person_pose(target) for target in DELIVERY_EE_TARGETS_M)
"""Initial (reset) placement of each person, in ``PERSON_NAMES`` order."""


def add_delivery_scene(spec: mujoco.MjSpec) -> None:
    """Add the chairs (static boxes) and the people (mocap capsules) to ``spec``."""
    group = collision_groups.SCENE
    for name, (x, y) in zip(CHAIR_NAMES, CHAIR_POSITIONS_M, strict=True):
        pose = _facing_origin(x, y)
        chair = spec.worldbody.add_body(name=name, pos=pose.position, quat=pose.quat_wxyz)
        seat_top = 2 * _SEAT_HALF_M[2]
        for geom_pos, half in (
            ((0.0, 0.0, _SEAT_HALF_M[2]), _SEAT_HALF_M),
            ((_BACKREST_HALF_M[0] - _SEAT_HALF_M[0], 0.0, seat_top + _BACKREST_HALF_M[2]), _BACKREST_HALF_M),
        ):
            chair.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=geom_pos,
                size=half,
                rgba=_CHAIR_RGBA,
                contype=group.contype,
                conaffinity=group.conaffinity,
            )
    torso_half_length = 0.5 * _PERSON_TORSO_TOP_M - _PERSON_RADIUS_M
    for name, pose in zip(PERSON_NAMES, PERSON_POSES, strict=True):
        person = spec.worldbody.add_body(name=name, mocap=True, pos=pose.position, quat=pose.quat_wxyz)
        person.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            pos=(0.0, 0.0, 0.5 * _PERSON_TORSO_TOP_M),
            size=(_PERSON_RADIUS_M, torso_half_length, 0.0),
            rgba=_PERSON_RGBA,
            contype=group.contype,
            conaffinity=group.conaffinity,
        )
        person.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=(0.0, 0.0, _PERSON_TORSO_TOP_M + _HEAD_RADIUS_M),
            size=(_HEAD_RADIUS_M, 0.0, 0.0),
            rgba=_PERSON_RGBA,
            contype=group.contype,
            conaffinity=group.conaffinity,
        )
