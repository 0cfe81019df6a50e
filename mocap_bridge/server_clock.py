"""A capture server's clock mapped onto the stack clock: the least-delay offset over a sliding window.

A VRPN report carries the server's time of capture (its wall clock, which need not agree with ours). It
arrives some transport delay later; the smallest ``arrival - server time`` over the last ``window`` reports
is the offset (the least delayed report), so a report is stamped ``server time + offset``: the capture
instants on the stack clock, free of transport jitter. The same idea as the UR10 driver's clock mapping
(the bridge may not import the drivers).
"""

from __future__ import annotations

from collections import deque


class ServerClock:
    """Server time [ns] -> stack time [ns], the offset the least delay over the last ``window`` reports."""

    def __init__(self, window: int = 200) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self._window = window
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new connection: the server may have restarted, its clock with it)."""
        self._n = 0
        self._min: deque[tuple[int, int]] = deque()  # (index, delta), deltas increasing

    def stamp(self, server_ns: int, arrival_ns: int) -> int:
        """The stack stamp [ns] of a report made at ``server_ns`` [server clock] that arrived at ``arrival_ns``."""
        delta = arrival_ns - server_ns
        i = self._n
        self._n += 1
        while self._min and self._min[-1][1] >= delta:
            self._min.pop()
        self._min.append((i, delta))
        while self._min[0][0] <= i - self._window:
            self._min.popleft()
        return server_ns + self._min[0][1]

    @property
    def offset_ns(self) -> int | None:
        """Stack time minus server time [ns]; None before the first report."""
        return self._min[0][1] if self._min else None
