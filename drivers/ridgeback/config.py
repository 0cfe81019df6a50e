"""Typed settings of the Ridgeback driver (``processes.ridgeback.settings`` of a profile)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from drivers.config import DriverConfig
from drivers.ridgeback.backend import BASE_BACKENDS
from drivers.ridgeback.can_settings import RENAMED
from htmpc_stack.node import RATE
from htmpc_stack.registry import BackendRegistry
from stackbase.errors import SettingError
from stackbase.settings import setting


@dataclass(frozen=True, kw_only=True)
class RidgebackConfig(DriverConfig):
    """Ridgeback driver settings; ``settings: {backend: sim}`` suffices.

    The backend's own settings are its section: ``can: {...}`` for the four Puma drivers on CAN
    (:class:`drivers.ridgeback.can_settings.CanSettings`); the ``sim`` backend has none.
    """

    BACKENDS: ClassVar[BackendRegistry] = BASE_BACKENDS

    rate_hz: float = setting(RATE, 50.0,
                             "command forwarding and odometry publication rate in real time (the Ridgeback's control "
                             "rate); in lockstep, commands and odometry are forwarded as they arrive")

    @classmethod
    def profile_settings(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """As :meth:`DriverConfig.profile_settings`; the flat ``can_*`` settings of before the ``can`` section
        refused with their new names."""
        for old in sorted(RENAMED.keys() & settings.keys()):
            new, value = RENAMED[old], json.dumps(settings[old], default=str)
            raise SettingError(old, f"{value}: a setting of the 'can' backend, now {new!r} in its own section: "
                                    f"settings: {{backend: can, can: {{{new}: {value}}}}}")
        return super().profile_settings(settings)
