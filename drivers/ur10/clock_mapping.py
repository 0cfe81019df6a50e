"""Mapping the UR controller's clock onto the stack clock: offset and jitter over a sliding window.

The controller stamps every RTDE data package with its own time (``timestamp``, seconds since it booted).
Each package arrives some transport delay later; the smallest ``arrival - controller time`` over the window
is the offset (the least delayed package), so a reading is stamped ``controller time + offset``: the
controller's own instants, on the stack clock, free of transport jitter. The jitter reported is the spread
(max - min) of ``arrival - controller time`` over the window.
"""

from __future__ import annotations

from collections import deque


class ClockMapping:
    """Controller time [s] -> stack time [ns]; ``window`` packages (e.g. 2 s of them) define the offset."""

    def __init__(self, window: int) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self._window = window
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new connection: the controller may have rebooted and restarted its clock)."""
        self._n = 0
        self._min: deque[tuple[int, int]] = deque()  # (index, delta) increasing deltas
        self._max: deque[tuple[int, int]] = deque()  # (index, delta) decreasing deltas
        self._last_stamp_ns: int | None = None

    def stamp(self, controller_s: float, arrival_ns: int) -> int:
        """The stack stamp [ns] of a package stamped ``controller_s`` [s] that arrived at ``arrival_ns``."""
        controller_ns = round(controller_s * 1e9)
        delta = arrival_ns - controller_ns
        i = self._n
        self._n += 1
        while self._min and self._min[-1][1] >= delta:
            self._min.pop()
        self._min.append((i, delta))
        while self._max and self._max[-1][1] <= delta:
            self._max.pop()
        self._max.append((i, delta))
        for q in (self._min, self._max):
            while q[0][0] <= i - self._window:
                q.popleft()
        stamp = controller_ns + self._min[0][1]
        if self._last_stamp_ns is not None and stamp <= self._last_stamp_ns:
            stamp = self._last_stamp_ns + 1  # a smaller offset entered the window: never go back in time
        self._last_stamp_ns = stamp
        return stamp

    @property
    def samples(self) -> int:
        return self._n

    @property
    def offset_ns(self) -> int | None:
        """Stack time minus controller time [ns]; None before the first package."""
        return self._min[0][1] if self._min else None

    @property
    def jitter_ns(self) -> int | None:
        """Spread of the arrival delay over the window [ns]; None before the first package."""
        return self._max[0][1] - self._min[0][1] if self._min else None
