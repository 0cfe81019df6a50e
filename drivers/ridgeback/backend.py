"""What a Ridgeback backend is: base-frame twists in, wheel odometry readings out; and the registry."""

from __future__ import annotations

from dataclasses import dataclass

from drivers.backend import VelocityBackend
from htmpc_stack.registry import BackendRegistry


@dataclass(frozen=True)
class BaseReading:
    """Wheel odometry: ``stamp_ns`` [ns, stack clock]; twist in the base frame ``vx``, ``vy`` [m/s], ``wz`` [rad/s]."""

    stamp_ns: int
    vx: float
    vy: float
    wz: float


BaseBackend = VelocityBackend[BaseReading]
"""A Ridgeback backend: ``send`` takes the base-frame twist (vx [m/s], vy [m/s], wz [rad/s])."""

BASE_BACKENDS = BackendRegistry("Ridgeback backend", {"sim": "drivers.ridgeback.sim_backend:SimBaseBackend",
                                                     "can": "drivers.ridgeback.can_backend:CanBaseBackend"})
"""Backends by the profile's ``backend`` setting; each is built as ``cls(node, config)``."""
