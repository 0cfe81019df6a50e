"""The simulated plant's own messages: lockstep stepping, the true base state for the sim backends, and the
fault injection of the hardware emulators."""

from __future__ import annotations

import math
from dataclasses import dataclass

from htmpc_stack.messages.fields import BASE_SPEED, BASE_YAW_RATE, COORDINATE
from htmpc_stack.messages.message import COUNT, STAMP, Message
from htmpc_stack.messages.schema import Float, Int, Str, spec


@dataclass(frozen=True, kw_only=True)
class PlantStepRequest(Message):
    """Lockstep: advance the simulated plant by ``duration_ns``, then acknowledge."""

    duration_ns: int = spec(Int(1, 10**10), "simulated time to advance [ns]")
    commands_stamp_ns: int = spec(
        STAMP, "step only once both plant commands are stamped at least this [ns]: the commands computed for "
        "the current instant have arrived; 0 steps at once", default=0)


@dataclass(frozen=True, kw_only=True)
class PlantStepAck(Message):
    """Lockstep: the plant has stepped; ``stamp_ns`` is its simulated time after the step."""

    request_seq: int = spec(COUNT, "seq of the PlantStepRequest acknowledged")


@dataclass(frozen=True, kw_only=True)
class PlantBaseState(Message):
    """Simulated plant: true base pose in the world frame and true twist in the base frame.

    Read only by the sim backends (wheel odometry, motion capture); the stack sees their outputs.
    """

    x: float = spec(COORDINATE, "x in the world [m]")
    y: float = spec(COORDINATE, "y in the world [m]")
    yaw: float = spec(Float(-math.pi, math.pi), "heading about world z, wrapped to [-pi, pi] [rad]")
    vx: float = spec(BASE_SPEED, "forward velocity in the base frame [m/s]")
    vy: float = spec(BASE_SPEED, "leftward velocity in the base frame [m/s]")
    wz: float = spec(BASE_YAW_RATE, "yaw rate [rad/s]")


@dataclass(frozen=True, kw_only=True)
class EmulatorControl(Message):
    """A fault to inject into a hardware emulator, in words (each emulator lists what it understands, e.g. the
    UR controller's ``protective-stop``, the Ridgeback's ``silence FL``, the motion capture's ``lose base``)."""

    command: str = spec(Str(pattern=r"[ -~]{1,120}"), "the command, one line of printable ASCII")
