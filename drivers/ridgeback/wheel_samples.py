"""The four wheels' samples of one quantity, matched in time, and the 16.16 position's wrap.

Each Puma driver reports its speed and position on its own (streamed, or answered one request at a time), so
the four newest samples are not of one instant. :class:`MatchedSamples` keeps a short history per wheel; each time
every wheel has a sample newer than the last match it gives the four values at one instant T, the oldest of the
four newest samples' times: the wheel that reported at T gives its own value, the others are interpolated linearly
between their samples around T (the nearest one when those are more than ``max_gap_s`` apart, or when none is
older than T). The instant is the samples' arrival on the bus, so a reading says when the wheels were measured.

:func:`unwrap_revs` follows a 16.16 position [motor revolutions] across its wrap: an int32 of 1/65536 revolution
spans [-32768, 32768) revolutions (``puma_motor_driver@e4ca4ce include/puma_motor_driver/driver.h:354-357``), which
a motor at 4400 RPM (1 m/s) crosses after about 7.5 minutes.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Final

from stackbase.errors import InputError

REVS_SPAN: Final = 65536.0
"""The span of a 16.16 position [revolutions]: it wraps from +32768 to -32768."""
HISTORY: Final = 8
"""Samples kept per wheel."""


def unwrap_revs(previous_raw: float, raw: float) -> float:
    """The change [revolutions] from ``previous_raw`` to ``raw`` (both 16.16 positions), the shorter way round the
    wrap: exact while a wheel turns less than 32768 motor revolutions between two samples."""
    delta = raw - previous_raw
    return (delta + REVS_SPAN / 2.0) % REVS_SPAN - REVS_SPAN / 2.0


@dataclass(frozen=True)
class Sample:
    """One wheel's value at ``t_s`` (its arrival, monotonic [s]; ``stamp_ns`` the same on the stack clock [ns])."""

    t_s: float
    stamp_ns: int
    value: float


@dataclass(frozen=True)
class Match:
    """The wheels' values at one instant ``t_s`` [s, monotonic] (``stamp_ns`` [ns, stack clock]);
    ``spread_s``: how far the newest of the samples used lies after it [s]."""

    t_s: float
    stamp_ns: int
    values: tuple[float, ...]
    spread_s: float


class MatchedSamples:
    """Samples of ``wheels`` wheels, matched in time (see the module docstring)."""

    def __init__(self, wheels: int = 4, *, max_gap_s: float = 0.25) -> None:
        if wheels < 1 or not max_gap_s > 0.0:
            raise InputError(f"MatchedSamples needs wheels >= 1 and max_gap_s > 0, got {wheels}, {max_gap_s}")
        self._max_gap_s = max_gap_s
        self._history: list[deque[Sample]] = [deque(maxlen=HISTORY) for _ in range(wheels)]
        self._last_t_s = float("-inf")

    def reset(self) -> None:
        """Forget every sample (a driver restarted: its counts begin again)."""
        for history in self._history:
            history.clear()
        self._last_t_s = float("-inf")

    def add(self, wheel: int, sample: Sample) -> Match | None:
        """Add wheel ``wheel``'s sample; the match it completes, if any."""
        history = self._history[wheel]
        if history and sample.t_s < history[-1].t_s:  # out of order (two readers): keep the history sorted
            ordered = sorted([*history, sample], key=lambda s: s.t_s)
            history.clear()
            history.extend(ordered)
        else:
            history.append(sample)
        if not all(self._history):
            return None
        newest = [h[-1] for h in self._history]
        instant = min(newest, key=lambda s: s.t_s)
        if instant.t_s <= self._last_t_s:
            return None
        self._last_t_s = instant.t_s
        values = tuple(self._value_at(h, instant.t_s) for h in self._history)
        return Match(instant.t_s, instant.stamp_ns, values, max(s.t_s for s in newest) - instant.t_s)

    def _value_at(self, history: deque[Sample], t_s: float) -> float:
        before = next((s for s in reversed(history) if s.t_s <= t_s), None)
        after = next((s for s in history if s.t_s >= t_s), None)
        if before is None or after is None:
            return (after or before or history[-1]).value
        if after.t_s == before.t_s:
            return after.value
        if after.t_s - before.t_s > self._max_gap_s:
            return (before if t_s - before.t_s <= after.t_s - t_s else after).value
        share = (t_s - before.t_s) / (after.t_s - before.t_s)
        return before.value + share * (after.value - before.value)
