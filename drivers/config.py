"""Settings every driver shares; each driver's configuration extends :class:`DriverConfig`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from drivers.logic import AFTER_COMMAND_LOSS, MAX_COMMAND_AGE_S
from htmpc_stack.node import NodeConfig
from htmpc_stack.registry import BackendRegistry, BackendSettings, NoSettings
from stackbase.checks import boolean, choice, number, positive


@dataclass(frozen=True, kw_only=True)
class DriverConfig(NodeConfig):
    """A driver process: its backend, its command watchdog and its timing mode.

    backend: name of the backend in the driver's registry (``sim``, ...); required, so that a profile
    always says what it drives. The backend's own settings are a section named after it (``rtde: {...}``,
    the backend class's ``Settings``; see :mod:`htmpc_stack.registry`); in Python, ``backend_settings``
    (the backend's settings, or its section as a mapping). watchdog_s: in real time, a command older than this
    is stale [s]; the driver then decelerates to zero. rate_hz: the loop rate [Hz]; in real time commands are
    forwarded at it and readings published at it, decimated by their stamps. lockstep: the plant (simplant with
    ``lockstep: true``) advances only on the controller's step requests and stamps are simulated time;
    the driver then forwards each command and each reading as it arrives, limits by the time between
    command stamps, and applies no wall-clock watchdog (simulated time stands still between steps; the
    plant holds zero after its own ``command_timeout_s`` of plant time). Only a backend that supports it
    (``sim``).
    max_command_age_s: a command stamped more than this before or after the driver's clock is not executed
    [s] (the watchdog then ramps to zero as for a missing command); the clock is the stack clock (wall time)
    in real time and the newest plant stamp the driver has seen in lockstep.
    after_command_loss: ``resume`` (the default: a command stream that stops is a watchdog trip, and the driver
    follows the stream again when it comes back) or ``hold`` (the multi-host profiles: the driver holds the robot
    until an operator resumes, ``htmpc-stack plan resume``, so that a cut link restored never moves the robot by
    itself). A second source on the command key always holds, whatever this says.
    """

    BACKENDS: ClassVar[BackendRegistry]

    backend: str
    backend_settings: BackendSettings | Mapping[str, Any] | None = None
    watchdog_s: float = 0.2
    lockstep: bool = False
    max_command_age_s: float = MAX_COMMAND_AGE_S
    after_command_loss: str = "resume"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.BACKENDS.check(self.backend)
        number("watchdog_s", self.watchdog_s, lo=1.0 / self.rate_hz, unit="s")  # at least one period
        boolean("lockstep", self.lockstep)
        positive("max_command_age_s", self.max_command_age_s, unit="s")
        choice("after_command_loss", self.after_command_loss, AFTER_COMMAND_LOSS)
        self.BACKENDS.check_lockstep(self.backend, self.lockstep)
        object.__setattr__(self, "backend_settings", self.BACKENDS.settings(self.backend, self.backend_settings, self))

    @property
    def settings(self) -> BackendSettings:
        """The backend's own settings (checked: a :class:`BackendSettings` once constructed)."""
        settings = self.backend_settings
        return settings if isinstance(settings, BackendSettings) else NoSettings()

    @classmethod
    def profile_settings(cls, settings: Mapping[str, Any]) -> dict[str, Any]:
        """A profile's ``settings:`` as keywords (:meth:`BackendRegistry.sections`): the backend's section under
        its name, old flat keys refused with the new form."""
        return cls.BACKENDS.sections(settings, {f.name for f in dataclasses.fields(cls)})
