"""Fixed-rate tick times and the phase lock that keeps a tick just ahead of a periodic input (pure: no clock)."""

from __future__ import annotations

import math
from collections import deque


class TickSchedule:
    """Fixed-rate tick times ``start_s + k * period_s`` [s, monotonic clock]: no drift.

    A tick whose work ends after the next tick is due has overrun: a deadline miss. The schedule
    then skips the ticks already past instead of bursting to catch up.
    """

    def __init__(self, period_s: float, start_s: float) -> None:
        self.period_s = period_s
        self.start_s = start_s
        self._k = 0

    @property
    def due_s(self) -> float:
        """When the current tick is (or was) due [s]."""
        return self.start_s + self._k * self.period_s

    def done(self, end_s: float) -> bool:
        """The current tick's work ended at ``end_s`` [s]: move to the next tick; True if it overran."""
        return self.skip_to(end_s) > 0

    def skip_to(self, end_s: float) -> int:
        """Like :meth:`done`, returning how many ticks were skipped because the work ended after them."""
        k = self._k
        overran = end_s > self.start_s + (k + 1) * self.period_s
        self._k = math.ceil((end_s - self.start_s) / self.period_s) if overran else k + 1
        return self._k - k - 1

    def shift(self, delay_s: float) -> None:
        """Move every tick from now on ``delay_s`` [s] later (>= 0): a phase correction, never a burst."""
        if not 0.0 <= delay_s < math.inf:
            raise ValueError(f"a tick schedule moves only later, by a finite time: {delay_s!r}")
        self.start_s += delay_s


class PhaseLock:
    """Keeps a fixed-rate tick just ahead of a periodic input, so that waiting for it costs little.

    A tick that waits for the first input sample after it is due observes ``wait_s``, the time from the
    due time to that sample's arrival. Where the tick and input periods are not multiples of each other
    the waits repeat in a short pattern; the smallest of the last ``window`` waits is how late the grid
    could be moved with every one of them still arriving after its tick. :meth:`observe` returns the
    correction (move the grid later) that brings that smallest wait to ``target_s``; waits within
    ``tolerance_s`` of the target need none. Corrections only ever delay ticks (a tick that came after
    its sample would wait a whole input period), so the grid stays put once locked.
    """

    def __init__(self, target_s: float, tolerance_s: float, window: int = 4) -> None:
        if not 0.0 <= target_s < math.inf or not 0.0 < tolerance_s < math.inf or window < 1:
            raise ValueError("PhaseLock: target_s >= 0, tolerance_s > 0 and window >= 1 expected")
        self.target_s = target_s
        self.tolerance_s = tolerance_s
        self._waits: deque[float] = deque(maxlen=window)

    def observe(self, wait_s: float | None) -> float:
        """Record one tick's wait [s] (None: no sample came); the delay to apply to the grid [s], or 0."""
        if wait_s is None or not math.isfinite(wait_s):
            self._waits.clear()  # the input paused: relearn its phase
            return 0.0
        self._waits.append(max(0.0, wait_s))
        if len(self._waits) < (self._waits.maxlen or 1):
            return 0.0
        excess = min(self._waits) - self.target_s
        if excess <= self.tolerance_s:
            return 0.0
        self._waits.clear()  # the pattern after the correction is a new one
        return excess
