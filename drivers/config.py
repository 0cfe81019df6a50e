"""Settings every driver shares; each driver's configuration extends :class:`DriverConfig`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from drivers.logic import AFTER_COMMAND_LOSS, MAX_COMMAND_AGE_S
from htmpc_stack.node import NodeConfig
from htmpc_stack.registry import BackendChoice, BackendRegistry, BackendSettings
from stackbase.checks import Boolean, Choice, Number, Text, number
from stackbase.settings import setting


@dataclass(frozen=True, kw_only=True)
class DriverConfig(NodeConfig, BackendChoice):
    """A driver process: its backend, its command watchdog and its timing mode.

    The backend's own settings are a section named after it (``rtde: {...}``, the backend class's ``Settings``;
    see :mod:`htmpc_stack.registry`); in Python, ``backend_settings`` (the backend's settings, or its section as a
    mapping). In lockstep the driver forwards each command and each reading as it arrives, limits by the time
    between command stamps, and applies no wall-clock watchdog (simulated time stands still between steps; the
    plant holds zero after its own ``command_timeout_s`` of plant time). A second source on the command key always
    holds, whatever ``after_command_loss`` says.
    """

    BACKENDS: ClassVar[BackendRegistry]

    backend: str = setting(Text(), doc="the backend's name in the driver's registry (sim, ...); required, so that a "
                                       "profile always says what it drives")
    backend_settings: BackendSettings | Mapping[str, Any] | None = None
    watchdog_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 0.2,
                                "in real time, a command older than this is stale and the driver decelerates to zero; "
                                "at least one period (1/rate_hz)")
    lockstep: bool = setting(Boolean(), False,
                             "the plant (simplant with lockstep: true) advances only on the controller's step "
                             "requests and stamps are simulated time; only a backend that supports it (sim)")
    max_command_age_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), MAX_COMMAND_AGE_S,
                                       "a command stamped more than this before or after the driver's clock (wall "
                                       "time; in lockstep the newest plant stamp seen) is not executed: the watchdog "
                                       "ramps to zero")
    after_command_loss: str = setting(Choice(AFTER_COMMAND_LOSS), "resume",
                                      "resume: a stream that stops is a watchdog trip and the driver follows it again "
                                      "when it comes back; hold: the driver holds the robot until an operator resumes "
                                      "(htmpc-stack plan resume), as in the multi-host profiles")

    def _check(self) -> None:
        """The backend registered, the watchdog at least one period, lockstep only with a backend that supports
        it, and the backend's own settings (its section) checked."""
        number("watchdog_s", self.watchdog_s, lo=1.0 / self.rate_hz, unit="s")  # at least one period
        self._check_backend()

    @classmethod
    def profile_settings(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """A profile's ``settings:`` as keywords (:meth:`BackendRegistry.sections`): the backend's section under
        its name, old flat keys refused with the new form."""
        return cls.BACKENDS.sections(settings, {f.name for f in dataclasses.fields(cls)})
