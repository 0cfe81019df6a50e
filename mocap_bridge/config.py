"""Typed settings of the motion-capture bridge (``processes.mocap.settings`` of a profile)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from htmpc_stack.node import NodeConfig
from mocap_bridge.backend import MOCAP_BACKENDS
from mocap_bridge.errors import MocapError

LOCKSTEP_BACKENDS = ("sim",)
"""The backends that run on the plant's simulated time, so can run in lockstep."""


@dataclass(frozen=True, kw_only=True)
class MocapConfig(NodeConfig):
    """Bridge settings; ``settings: {backend: sim}`` suffices.

    rate_hz: frame rate [Hz]. backend: name in :data:`MOCAP_BACKENDS` (required). The ``sim`` backend
    also takes: position_noise_std_m [m], orientation_noise_std_rad [rad], latency_s (capture to
    publication) [s], all 0 by default, and seed for the noise. lockstep (``sim`` only; with simplant in
    lockstep): publish exactly one frame per plant instant as its state arrives, stamped in simulated time,
    instead of the newest frame per tick.
    """

    rate_hz: float = 100.0
    backend: str
    position_noise_std_m: float = 0.0
    orientation_noise_std_rad: float = 0.0
    latency_s: float = 0.0
    seed: int = 0
    lockstep: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        MOCAP_BACKENDS.check(self.backend)
        for name in ("position_noise_std_m", "orientation_noise_std_rad", "latency_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= value < math.inf:
                raise MocapError(f"{name} {value!r}: expected a finite number >= 0")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise MocapError(f"seed {self.seed!r}: expected an integer >= 0")
        if not isinstance(self.lockstep, bool):
            raise MocapError(f"lockstep {self.lockstep!r}: expected true or false")
        if self.lockstep and self.backend not in LOCKSTEP_BACKENDS:
            names = ", ".join(LOCKSTEP_BACKENDS)
            raise MocapError(f"lockstep: only the {names} backend runs on simulated time, not {self.backend!r}")

    @property
    def latency_ns(self) -> int:
        """Capture-to-publication latency [ns]."""
        return round(self.latency_s * 1e9)
