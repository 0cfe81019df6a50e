"""Settings every driver shares; each driver's configuration extends :class:`DriverConfig`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from drivers.errors import DriverError
from drivers.registry import BackendRegistry
from htmpc_stack.node import NodeConfig


@dataclass(frozen=True, kw_only=True)
class DriverConfig(NodeConfig):
    """A driver process: its backend and its command watchdog.

    backend: name of the backend in the driver's registry (``sim``, ...); required, so that a profile
    always says what it drives. watchdog_s: a command older than this is stale [s]; the driver then
    decelerates to zero. rate_hz: the loop rate [Hz], at which commands are forwarded and state published.
    """

    BACKENDS: ClassVar[BackendRegistry]

    backend: str
    watchdog_s: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        self.BACKENDS.check(self.backend)
        if isinstance(self.watchdog_s, bool) or not isinstance(self.watchdog_s, int | float):
            raise DriverError(f"watchdog_s {self.watchdog_s!r}: expected a number [s]")
        if not (math.isfinite(self.watchdog_s) and 1.0 / self.rate_hz <= self.watchdog_s):
            period_s = 1.0 / self.rate_hz
            raise DriverError(f"watchdog_s {self.watchdog_s!r}: expected a finite time >= one period, {period_s} s")
