"""Command watchdog: a command is acted on only while it is fresh."""

from __future__ import annotations

import logging
import math

from drivers.errors import DriverError

logger = logging.getLogger(__name__)


class CommandWatchdog:
    """Decides whether the newest command is fresh enough to act on.

    A command older than ``timeout_s`` [s] is stale: the driver then decelerates to zero within its
    acceleration limits and holds zero until a fresh command arrives. Each fresh-to-stale transition
    is a trip, counted and logged; the start-up wait for a first command is not a trip.
    """

    def __init__(self, timeout_s: float, *, what: str = "command") -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise DriverError(f"watchdog timeout must be finite and > 0 s, got {timeout_s}")
        self.timeout_s = timeout_s
        self._what = what
        self._fresh = False
        self._trips = 0

    @property
    def trips(self) -> int:
        """Fresh-to-stale transitions since construction."""
        return self._trips

    def fresh(self, age_s: float) -> bool:
        """True if a command received ``age_s`` [s] ago may be acted on; logs the transitions."""
        fresh = age_s <= self.timeout_s
        if self._fresh and not fresh:
            self._trips += 1
            logger.warning(
                "no fresh %s for %.3f s (timeout %.3f s, trip %d): decelerating to zero",
                self._what,
                age_s,
                self.timeout_s,
                self._trips,
            )
        elif fresh and not self._fresh:
            logger.info("%s stream fresh: acting on commands", self._what)
        self._fresh = fresh
        return fresh
