"""A device's clock mapped onto the stack clock: the least-delay offset over a sliding window, and the jitter.

A device (a UR controller, a motion-capture server) stamps what it sends with its own clock (seconds since it
booted, or a wall clock that need not agree with ours). Each message arrives some transport delay later; the
smallest ``arrival - device time`` over the last ``window`` messages is the offset (the least delayed one), so
a message is stamped ``device time + offset``: the device's own instants, on the stack clock, free of
transport jitter. The jitter reported is the spread (max - min) of ``arrival - device time`` over the window.
Stamps never go back when a smaller offset enters the window (strictly increasing for a device that stamps
each message once, non-decreasing for one that sends several messages per instant).
"""

from __future__ import annotations

from collections import deque


class ClockMapping:
    """Device time [ns] -> stack time [ns]; ``window`` messages (e.g. 2 s of them) define the offset."""

    def __init__(self, window: int, *, strictly_increasing: bool = True) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self._window = window
        self._strict = strictly_increasing
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new connection: the device may have restarted, its clock with it)."""
        self._n = 0
        self._min: deque[tuple[int, int]] = deque()  # (index, delta) increasing deltas
        self._max: deque[tuple[int, int]] = deque()  # (index, delta) decreasing deltas
        self._last_stamp_ns: int | None = None

    def stamp(self, device_ns: int, arrival_ns: int) -> int:
        """The stack stamp [ns] of a message stamped ``device_ns`` [ns, device clock] that arrived at
        ``arrival_ns`` [ns, stack clock]."""
        delta = arrival_ns - device_ns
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
        stamp = device_ns + self._min[0][1]
        last = self._last_stamp_ns
        if last is not None and (stamp <= last if self._strict else stamp < last):
            stamp = last + 1 if self._strict else last  # a smaller offset entered the window: never go back
        self._last_stamp_ns = stamp
        return stamp

    @property
    def samples(self) -> int:
        """Messages mapped since the last reset."""
        return self._n

    @property
    def offset_ns(self) -> int | None:
        """Stack time minus device time [ns]; None before the first message."""
        return self._min[0][1] if self._min else None

    @property
    def jitter_ns(self) -> int | None:
        """Spread of the arrival delay over the window [ns]; None before the first message."""
        return self._max[0][1] - self._min[0][1] if self._min else None
