"""Decimation by stamps: which readings of a faster stream a driver publishes to keep its own rate.

The choice depends on the readings' stamps only, never on when they arrive, so transport and scheduling
jitter in the driver cannot change it: behind the 250 Hz plant, the 125 Hz UR10 driver publishes every
2nd reading and the 50 Hz Ridgeback driver every 5th (exactly while the plant keeps its pace; its late or
missing samples change single choices, not the mean rate on its clock).
"""

from __future__ import annotations

import statistics
from collections import deque

from drivers.errors import DriverError

GAP_HISTORY = 15
"""Stamp gaps between successive readings kept to estimate the input interval (median)."""


class StampDecimator:
    """Picks readings at one per ``period_ns`` [ns] of their own clock, each as it arrives.

    Slots are due every period from the first reading. A reading is picked for the current slot if
    its stamp is at least the slot's due time minus a tolerance: half the input interval (the median
    of the recent gaps between stamps), so that the reading nearest the due time is picked, but at
    most a quarter period (before the interval is known, and for inputs no faster than the period).
    Due times advance by whole periods, so a late reading delays no later pick and the mean rate is
    exact; a reading picked before its due time moves the slots back to it (readings come late, never
    early). A gap of a period or more restarts the slots from the reading that ends it, and so does a
    stamp that goes backwards (the source restarted).
    """

    def __init__(self, period_ns: int) -> None:
        if period_ns <= 0:
            raise DriverError(f"decimation period must be > 0 ns, got {period_ns}")
        self.period_ns = period_ns
        self._gaps: deque[int] = deque(maxlen=GAP_HISTORY)
        self._previous_ns: int | None = None
        self._due_ns = 0

    @property
    def tolerance_ns(self) -> int:
        """How long before its due time a reading may fill a slot [ns]."""
        quarter = self.period_ns // 4
        return min(quarter, int(statistics.median(self._gaps)) // 2) if self._gaps else quarter

    def pick(self, stamp_ns: int) -> bool:
        """True if the reading stamped ``stamp_ns`` [ns] is to be published; call it for every reading, in order."""
        previous, self._previous_ns = self._previous_ns, stamp_ns
        if previous is None or stamp_ns < previous:  # the first reading, or its clock went back: restart
            self._gaps.clear()
            self._due_ns = stamp_ns + self.period_ns
            return True
        if stamp_ns > previous:
            self._gaps.append(stamp_ns - previous)
        if stamp_ns < self._due_ns - self.tolerance_ns:
            return False
        # Readings come late, never early: one before its due time shows that the slots run late.
        self._due_ns = min(self._due_ns, stamp_ns) + self.period_ns
        if self._due_ns <= stamp_ns:  # a period or more without readings: the slots restart here
            self._due_ns = stamp_ns + self.period_ns
        return True
