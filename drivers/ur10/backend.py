"""What a UR10 backend is: joint velocities in, joint state readings out; and the registry of backends."""

from __future__ import annotations

from dataclasses import dataclass

from drivers.backend import VelocityBackend
from htmpc_stack.registry import BackendRegistry


@dataclass(frozen=True)
class ArmReading:
    """Measured joint state: ``stamp_ns`` [ns, stack clock], ``q`` [rad] and ``qd`` [rad/s], base joint first."""

    stamp_ns: int
    q: tuple[float, ...]
    qd: tuple[float, ...]


ArmBackend = VelocityBackend[ArmReading]
"""A UR10 backend: ``send`` takes the 6 joint velocities [rad/s]."""

ARM_BACKENDS = BackendRegistry(
    "UR10 backend",
    {"sim": "drivers.ur10.sim_backend:SimArmBackend", "rtde": "drivers.ur10.rtde_backend:RTDEArmBackend"},
)
"""Backends by the profile's ``backend`` setting; each is built as ``cls(node, config)``."""
