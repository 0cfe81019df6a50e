"""Measured state on the bus: arm joints, base odometry, motion-capture poses of the base and of bodies."""

from __future__ import annotations

import math
from dataclasses import dataclass

from htmpc_stack.messages.fields import (
    ANGLE,
    BASE_SPEED,
    BASE_YAW_RATE,
    COORDINATE,
    JOINT_POSITIONS,
    JOINT_VELOCITIES,
    NAME,
    QUATERNION_NORM_TOL,
)
from htmpc_stack.messages.message import STAMP, Message
from htmpc_stack.messages.schema import Array, Float, MessageError, Opt, Str, spec

TRANSMIT_STAMP = ("when the motion-capture bridge sent this frame [ns, stack clock], 0 = unknown; stamp_ns is "
                  "its capture time (in lockstep: the simulated time of the plant state that released it)")


@dataclass(frozen=True, kw_only=True)
class ArmJointState(Message):
    """Measured UR10 joint positions and velocities, base joint first."""

    q: tuple[float, ...] = spec(JOINT_POSITIONS, "joint positions [rad]")
    qd: tuple[float, ...] = spec(JOINT_VELOCITIES, "joint velocities [rad/s]")


@dataclass(frozen=True, kw_only=True)
class BaseOdometry(Message):
    """Wheel-odometry twist of the base in the base frame, with the pose integrated from it if known.

    The pose fields are all numbers or all ``None``.
    """

    vx: float = spec(BASE_SPEED, "measured forward velocity [m/s]")
    vy: float = spec(BASE_SPEED, "measured leftward velocity [m/s]")
    wz: float = spec(BASE_YAW_RATE, "measured yaw rate [rad/s]")
    x: float | None = spec(Opt(COORDINATE), "integrated x in the odometry frame [m], or null")
    y: float | None = spec(Opt(COORDINATE), "integrated y in the odometry frame [m], or null")
    yaw: float | None = spec(Opt(ANGLE), "integrated yaw in the odometry frame [rad], or null")

    def _check(self) -> None:
        if len({self.x is None, self.y is None, self.yaw is None}) > 1:
            raise MessageError("x", "x, y and yaw must be all numbers or all null")


TRANSMIT_STAMP = ("when the motion-capture bridge sent this frame [ns, stack clock], 0 = unknown; stamp_ns is "
                  "its capture time (in lockstep: the simulated time of the plant state that released it)")


@dataclass(frozen=True, kw_only=True)
class BasePose(Message):
    """Motion-capture pose of the base in the world frame."""

    x: float = spec(COORDINATE, "x [m]")
    y: float = spec(COORDINATE, "y [m]")
    yaw: float = spec(ANGLE, "yaw about world z [rad]")
    transmit_stamp_ns: int = spec(STAMP, TRANSMIT_STAMP, default=0)


@dataclass(frozen=True, kw_only=True)
class TrackedBody(Message):
    """Motion-capture pose of a tracked body (person, object) in the world frame."""

    name: str = spec(NAME, "body name, as in its key")
    position: tuple[float, ...] = spec(Array(COORDINATE, 3, 3), "position (x, y, z) [m]")
    quaternion: tuple[float, ...] = spec(Array(Float(-1.0, 1.0), 4, 4), "orientation (x, y, z, w), unit norm")
    transmit_stamp_ns: int = spec(STAMP, TRANSMIT_STAMP, default=0)

    def _check(self) -> None:
        norm = math.hypot(*self.quaternion)
        if abs(norm - 1.0) > QUATERNION_NORM_TOL:
            raise MessageError("quaternion", f"norm {norm:.6g} is not 1 (±{QUATERNION_NORM_TOL})")


@dataclass(frozen=True, kw_only=True)
class StateEpoch(Message):
    """A source of state announces the epoch its readings belong to: a new epoch means they restarted.

    The plant announces one when it starts (the simulated world is back at its initial state); on hardware
    a driver or the motion-capture bridge would announce one on a discontinuity (a controller rebooted,
    odometry re-zeroed, the capture re-calibrated). Sent at start and repeated, so late joiners learn it.
    """

    source: str = spec(NAME, "who announces it (a node name, e.g. simplant)")
    epoch: str = spec(NAME, "identifier of this epoch, new at each start or discontinuity of the source")
    since_ns: int = spec(STAMP, "stack-clock time from which the source's readings belong to this epoch [ns]; "
                                "readings stamped earlier are from before it")
    reason: str = spec(Str(), "what happened, for people")
