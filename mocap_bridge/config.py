"""Typed settings of the motion-capture bridge (``processes.mocap.settings`` of a profile)."""

from __future__ import annotations

from dataclasses import dataclass

from htmpc_stack.node import NodeConfig
from mm_description.errors import ConfigError
from mm_description.validate import boolean, integer, non_negative
from mocap_bridge.backend import MOCAP_BACKENDS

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
        non_negative("position_noise_std_m", self.position_noise_std_m, unit="m")
        non_negative("orientation_noise_std_rad", self.orientation_noise_std_rad, unit="rad")
        non_negative("latency_s", self.latency_s, unit="s")
        integer("seed", self.seed, lo=0)
        boolean("lockstep", self.lockstep)
        if self.lockstep and self.backend not in LOCKSTEP_BACKENDS:
            names = ", ".join(LOCKSTEP_BACKENDS)
            raise ConfigError(f"lockstep: only the {names} backend runs on simulated time, not {self.backend!r}")

    @property
    def latency_ns(self) -> int:
        """Capture-to-publication latency [ns]."""
        return round(self.latency_s * 1e9)
