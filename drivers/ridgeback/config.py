"""Typed settings of the Ridgeback driver (``processes.ridgeback.settings`` of a profile)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from drivers.config import DriverConfig
from drivers.ridgeback.backend import BASE_BACKENDS
from htmpc_stack.registry import BackendRegistry


@dataclass(frozen=True, kw_only=True)
class RidgebackConfig(DriverConfig):
    """Ridgeback driver settings; ``settings: {backend: sim}`` suffices.

    rate_hz: command forwarding and odometry publication rate [Hz] in real time (50, the Ridgeback's control
    rate); in lockstep, commands and odometry are forwarded as they arrive (see :class:`DriverConfig`).
    """

    BACKENDS: ClassVar[BackendRegistry] = BASE_BACKENDS

    rate_hz: float = 50.0
