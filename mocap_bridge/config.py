"""Typed settings of the motion-capture bridge (``processes.mocap.settings`` of a profile)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from htmpc_stack.node import RATE, NodeConfig
from htmpc_stack.registry import BackendChoice, BackendRegistry, BackendSettings
from mocap_bridge.backend import MOCAP_BACKENDS
from mocap_bridge.backend_settings import RENAMED
from stackbase.checks import Boolean, Text
from stackbase.errors import SettingError
from stackbase.settings import setting


@dataclass(frozen=True, kw_only=True)
class MocapConfig(NodeConfig, BackendChoice):
    """Bridge settings; ``settings: {backend: sim}`` suffices.

    The backend's own settings are its section, named after it (:mod:`mocap_bridge.backend_settings`):
    ``sim: {latency_s: 0.02}``, ``natnet: {host: 192.168.1.20, base_body: base}``, ``vrpn: {host: vicon-pc, port:
    3883}``; in Python, ``backend_settings`` (the settings, or the section as a mapping).
    """

    BACKENDS: ClassVar[BackendRegistry] = MOCAP_BACKENDS

    rate_hz: float = setting(RATE, 100.0,
                             "frame rate")
    backend: str = setting(Text(), doc="the backend's name in the bridge's registry (sim, natnet, vrpn); required")
    backend_settings: BackendSettings | Mapping[str, Any] | None = None
    lockstep: bool = setting(Boolean(), False,
                             "with simplant in lockstep (a backend on simulated time, sim): publish exactly one frame "
                             "per plant instant as its state arrives, stamped in simulated time, instead of the "
                             "newest frame per tick")

    def _check(self) -> None:
        """The backend registered, lockstep only with a backend on simulated time, and the backend's own settings
        (its section) checked."""
        self._check_backend()

    @classmethod
    def profile_settings(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """A profile's ``settings:`` as keywords: the backend's section under its name; the flat settings of before
        the sections refused with their new form (:meth:`~htmpc_stack.registry.BackendRegistry.sections`)."""
        for old in sorted(RENAMED.keys() & settings.keys()):
            (backend, new), value = RENAMED[old], json.dumps(settings[old], default=str)
            raise SettingError(old, f"{value}: a setting of the {backend!r} backend, now {new!r} in its own "
                                    f"section: settings: {{backend: {backend}, {backend}: {{{new}: {value}}}}}")
        return cls.BACKENDS.sections(settings, {f.name for f in dataclasses.fields(cls)})
