"""Typed settings of the UR10 driver (``processes.ur10.settings`` of a profile)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from drivers.config import DriverConfig
from drivers.ur10.backend import ARM_BACKENDS
from htmpc_stack.node import RATE
from htmpc_stack.registry import BackendRegistry
from stackbase.settings import setting


@dataclass(frozen=True, kw_only=True)
class UR10Config(DriverConfig):
    """UR10 driver settings; ``settings: {backend: sim}`` suffices, ``{backend: rtde, rtde: {host: ...}}`` for the
    arm."""

    BACKENDS: ClassVar[BackendRegistry] = ARM_BACKENDS

    rate_hz: float = setting(RATE, 125.0,
                             "command forwarding and joint state publication rate in real time (the CB3 RTDE rate); "
                             "in lockstep, commands and joint states are forwarded as they arrive")
