"""Settings every driver shares; each driver's configuration extends :class:`DriverConfig`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from drivers.errors import DriverError
from htmpc_stack.node import NodeConfig
from htmpc_stack.registry import BackendRegistry

LOCKSTEP_BACKEND = "sim"
"""The only backend that can run in lockstep: simulated time exists only in the simulated plant."""


@dataclass(frozen=True, kw_only=True)
class DriverConfig(NodeConfig):
    """A driver process: its backend, its command watchdog and its timing mode.

    backend: name of the backend in the driver's registry (``sim``, ...); required, so that a profile
    always says what it drives. watchdog_s: in real time, a command older than this is stale [s]; the
    driver then decelerates to zero. rate_hz: the loop rate [Hz]; in real time commands are forwarded
    at it and readings published at it, decimated by their stamps. lockstep: the plant (simplant with
    ``lockstep: true``) advances only on the controller's step requests and stamps are simulated time;
    the driver then forwards each command and each reading as it arrives, limits by the time between
    command stamps, and applies no wall-clock watchdog (simulated time stands still between steps; the
    plant holds zero after its own ``command_timeout_s`` of plant time). Only the ``sim`` backend.
    """

    BACKENDS: ClassVar[BackendRegistry]

    backend: str
    watchdog_s: float = 0.2
    lockstep: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        self.BACKENDS.check(self.backend)
        if isinstance(self.watchdog_s, bool) or not isinstance(self.watchdog_s, int | float):
            raise DriverError(f"watchdog_s {self.watchdog_s!r}: expected a number [s]")
        if not (math.isfinite(self.watchdog_s) and 1.0 / self.rate_hz <= self.watchdog_s):
            period_s = 1.0 / self.rate_hz
            raise DriverError(f"watchdog_s {self.watchdog_s!r}: expected a finite time >= one period, {period_s} s")
        if not isinstance(self.lockstep, bool):
            raise DriverError(f"lockstep {self.lockstep!r}: expected true or false")
        if self.lockstep and self.backend != LOCKSTEP_BACKEND:
            raise DriverError(
                f"lockstep: only the {LOCKSTEP_BACKEND!r} backend runs on simulated time, not {self.backend!r}"
            )
