"""Command stamps: a driver executes only commands stamped close to its own clock.

Arrival time alone (the watchdog) cannot tell a command stamped in 1970, or in 2255, from a fresh one: a
replayed, misconfigured or hostile publisher gets its commands executed. :class:`StampCheck` compares each
command's ``stamp_ns`` with the driver's reference time and refuses one older than ``max_age_s`` or ahead of
it by more than ``max_age_s``. Logic only: the caller passes the reference time.
"""

from __future__ import annotations

import logging
import math

from stackbase.units import NS_PER_S


class StampCheck:
    """Accepts command stamps within ``max_age_s`` [s] of the reference time, both ways; counts the rest.

    Each rejected command is counted once (a command seen again at the next tick is not a new one); the 1st,
    2nd, 4th, ... rejection is logged, so a flood of bad stamps never floods the log.
    """

    def __init__(self, max_age_s: float, what: str, log: logging.Logger) -> None:
        self.max_age_ns = round(max_age_s * NS_PER_S)
        self._what = what
        self._log = log
        self._rejected = 0
        self._last_rejected: tuple[int, int] | None = None  # (stamp, seq) of the command rejected last

    @property
    def rejected(self) -> int:
        """Commands refused for their stamp, since start."""
        return self._rejected

    def accepts(self, stamp_ns: int, seq: int, reference_ns: int, clock: str) -> bool:
        """True if a command stamped ``stamp_ns`` [ns] may be executed at ``reference_ns`` [ns, the driver's
        ``clock``, named in the log]; else it is counted (once per command) and logged sparingly."""
        offset_ns = stamp_ns - reference_ns
        if abs(offset_ns) <= self.max_age_ns:
            return True
        if self._last_rejected != (stamp_ns, seq):
            self._last_rejected = (stamp_ns, seq)
            self._rejected += 1
            if math.log2(self._rejected).is_integer():
                self._log.warning(
                    "%s %d not executed: stamped %.3f s %s %s (bound %.3f s each way; %d refused so far)",
                    self._what, seq, abs(offset_ns) / NS_PER_S, "before" if offset_ns < 0 else "after",
                    clock, self.max_age_ns / NS_PER_S, self._rejected)
        return False
