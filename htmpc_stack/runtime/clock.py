"""Clocks: where a runner gets the time it hands to node logic. Logic itself never reads a clock.

Two readings: ``monotonic_s`` [s] for periods, ages and timeouts (never jumps), and ``wall_ns`` [ns since
the Unix epoch] for message stamps. :class:`SystemClock` reads the operating system; :class:`FakeClock`
is set by a test, so logic driven with it behaves the same on any machine, however loaded.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    """A source of time for a runner or a shell."""

    def monotonic_s(self) -> float:
        """Monotonic time [s]: for periods, ages and timeouts."""
        ...

    def wall_ns(self) -> int:
        """Wall time [ns since the Unix epoch]: for stamps."""
        ...


class SystemClock:
    """The operating system's clocks (``time.monotonic``, ``time.time_ns``)."""

    def monotonic_s(self) -> float:
        return time.monotonic()

    def wall_ns(self) -> int:
        return time.time_ns()


class FakeClock:
    """A clock that moves only when told to: :meth:`advance` moves both readings by the same time."""

    def __init__(self, monotonic_s: float = 0.0, wall_ns: int = 1_700_000_000_000_000_000) -> None:
        self._monotonic_s = monotonic_s
        self._wall_ns = wall_ns

    def monotonic_s(self) -> float:
        return self._monotonic_s

    def wall_ns(self) -> int:
        return self._wall_ns

    def advance(self, seconds: float) -> None:
        """Move time forward by ``seconds`` [s] (>= 0)."""
        if not seconds >= 0.0:
            raise ValueError(f"a clock moves forward only: advance({seconds!r})")
        self._monotonic_s += seconds
        self._wall_ns += round(seconds * 1e9)
