"""Velocity commands from the controller to the drivers (and from the sim backends to the plant)."""

from __future__ import annotations

from dataclasses import dataclass

from htmpc_stack.messages.fields import BASE_SPEED, BASE_YAW_RATE, JOINT_VELOCITIES, SOURCE_STAMP
from htmpc_stack.messages.message import STAMP, Message
from htmpc_stack.messages.schema import spec


@dataclass(frozen=True, kw_only=True)
class ArmJointVelocityCommand(Message):
    """Commanded UR10 joint velocities, base joint first."""

    qd: tuple[float, ...] = spec(JOINT_VELOCITIES, "joint velocities [rad/s]")
    source_stamp_ns: int = spec(STAMP, SOURCE_STAMP, default=0)


@dataclass(frozen=True, kw_only=True)
class BaseTwistCommand(Message):
    """Commanded base twist in the base frame."""

    vx: float = spec(BASE_SPEED, "forward velocity [m/s]")
    vy: float = spec(BASE_SPEED, "leftward velocity [m/s]")
    wz: float = spec(BASE_YAW_RATE, "yaw rate [rad/s]")
    source_stamp_ns: int = spec(STAMP, SOURCE_STAMP, default=0)
