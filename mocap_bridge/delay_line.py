"""A delay line on timestamps: items come out once the clock has passed their stamp plus the latency."""

from __future__ import annotations

from collections import deque
from typing import Generic, TypeVar

from mocap_bridge.errors import MocapError

T = TypeVar("T")


class DelayLine(Generic[T]):
    """Holds stamped items for ``latency_ns`` [ns] of the caller's clock; zero latency passes them at once.

    The clock is whatever stamps the items (wall time in real time, simulated time in lockstep), so a
    delay is the same in both. Items must be pushed in stamp order and come out in that order, one per
    :meth:`pop`. A caller that pushes and pops once per period sees every item, each delayed by the
    latency plus at most one period: when sampling jitter makes two items due at once, the newer one
    waits for the next call, and any older still (only after a stall) are dropped, so delay never builds up.
    A caller that calls once per clock instant (lockstep) wants what is due then: :meth:`pop_newest`.
    """

    def __init__(self, latency_ns: int) -> None:
        if isinstance(latency_ns, bool) or not isinstance(latency_ns, int) or latency_ns < 0:
            raise MocapError(f"latency must be an integer >= 0 ns, got {latency_ns!r}")
        self.latency_ns = latency_ns
        self._items: deque[tuple[int, T]] = deque()

    def __len__(self) -> int:
        return len(self._items)

    def push(self, stamp_ns: int, item: T) -> None:
        """Add ``item`` stamped ``stamp_ns`` [ns]; raises MocapError if it is older than the newest held."""
        if self._items and stamp_ns < self._items[-1][0]:
            raise MocapError(f"stamp {stamp_ns} ns is older than the newest held, {self._items[-1][0]} ns")
        self._items.append((stamp_ns, item))

    def pop(self, now_ns: int) -> T | None:
        """The oldest item due at ``now_ns`` [ns] (stamp + latency <= now), or None if none is due."""
        due = 0
        for stamp_ns, _ in self._items:
            if stamp_ns + self.latency_ns > now_ns:
                break
            due += 1
        for _ in range(due - 2):
            self._items.popleft()
        return self._items.popleft()[1] if due else None

    def pop_newest(self, now_ns: int) -> T | None:
        """The newest item due at ``now_ns`` [ns], dropping the older due ones, or None if none is due."""
        newest = None
        while self._items and self._items[0][0] + self.latency_ns <= now_ns:
            newest = self._items.popleft()[1]
        return newest
