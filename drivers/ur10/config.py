"""Typed settings of the UR10 driver (``processes.ur10.settings`` of a profile)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from drivers.config import DriverConfig
from drivers.ur10.backend import ARM_BACKENDS
from htmpc_stack.registry import BackendRegistry


@dataclass(frozen=True, kw_only=True)
class UR10Config(DriverConfig):
    """UR10 driver settings; ``settings: {backend: sim}`` suffices, ``{backend: rtde, rtde: {host: ...}}`` for the
    arm (:class:`drivers.ur10.rtde_settings.RTDESettings`).

    rate_hz: command forwarding and joint state publication rate [Hz] in real time (125, the CB3 RTDE rate);
    in lockstep, commands and joint states are forwarded as they arrive (see :class:`DriverConfig`).
    """

    BACKENDS: ClassVar[BackendRegistry] = ARM_BACKENDS

    rate_hz: float = 125.0
