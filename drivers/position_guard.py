"""Joint position limits at the driver: no motion that drives a joint beyond its bound, motion back is free.

The driver knows the joint positions from its backend's readings. Each axis may move toward a bound only as
fast as it can still stop before it, braking at a fraction of its acceleration bound (the rest is margin for
the reading's age and for the limiter, which shares one straight-line step among the axes):
``v_out <= sqrt(2 * BRAKING_FRACTION * a_max * distance)``. At or beyond the bound the outward component is
zero; a component toward the range is never changed. The guard only shapes the command the limiter then
follows within its acceleration bounds, so a clipped axis is decelerated, never stopped in one step.
Logic only: no clock, no bus.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stackbase.errors import ConfigError

BRAKING_FRACTION = 0.5
"""Share of each axis' acceleration bound the braking curve toward a position bound assumes."""


@dataclass(frozen=True)
class PositionBounds:
    """Position bounds of named axes: ``lower`` < ``upper`` [rad | m], one per name."""

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if len(self.lower) != n or len(self.upper) != n:
            raise ConfigError(f"PositionBounds: expected {n} lower and upper bounds for {self.names}")
        if not all(math.isfinite(lo) and math.isfinite(hi) and lo < hi
                   for lo, hi in zip(self.lower, self.upper, strict=True)):
            raise ConfigError(f"PositionBounds: expected finite lower < upper, got {self.lower}, {self.upper}")

    @classmethod
    def of(cls, names: Sequence[str], lower: ArrayLike, upper: ArrayLike) -> PositionBounds:
        return cls(tuple(names), tuple(map(float, np.ravel(lower))), tuple(map(float, np.ravel(upper))))


class PositionGuard:
    """Clips the commanded velocity so that no axis is driven beyond (or further beyond) its bound.

    :meth:`observe` takes each measured position vector (the reading's thread); :meth:`clip` shapes a
    command (the command thread). Before the first position nothing is clipped: nothing is known.
    """

    def __init__(self, bounds: PositionBounds, max_acceleration: Sequence[float], log: logging.Logger) -> None:
        if len(max_acceleration) != len(bounds.names):
            raise ConfigError(f"PositionGuard: expected {len(bounds.names)} acceleration bounds")
        self.bounds = bounds
        self._lower = np.asarray(bounds.lower)
        self._upper = np.asarray(bounds.upper)
        self._braking = BRAKING_FRACTION * np.asarray(max_acceleration, dtype=float)
        self._log = log
        self._q: NDArray[np.float64] | None = None  # replaced whole, never mutated: safe across threads
        self._clipping = np.zeros(len(bounds.names), dtype=bool)
        self._clips = 0

    @property
    def clips(self) -> int:
        """Times an axis started being held back toward its bound (counted per axis when the clipping starts)."""
        return self._clips

    @property
    def positions(self) -> NDArray[np.float64] | None:
        """The newest measured positions, if any (a copy)."""
        q = self._q
        return None if q is None else q.copy()

    def observe(self, q: ArrayLike) -> None:
        """The newest measured positions [rad | m]; a reading of the wrong length or not finite is ignored."""
        vec = np.asarray(q, dtype=np.float64)
        if vec.shape == self._lower.shape and np.all(np.isfinite(vec)):
            self._q = vec

    def outside(self) -> NDArray[np.bool_]:
        """Axes measured beyond their bounds (all False before the first position)."""
        q = self._q
        if q is None:
            return np.zeros(self._lower.shape, dtype=bool)
        return (q < self._lower) | (q > self._upper)

    def clip(self, velocity: NDArray[np.float64]) -> NDArray[np.float64]:
        """``velocity`` [per axis] with each component toward a near or passed bound cut to the braking curve."""
        q = self._q
        if q is None:
            return velocity
        up = np.sqrt(2.0 * self._braking * np.maximum(self._upper - q, 0.0))
        down = np.sqrt(2.0 * self._braking * np.maximum(q - self._lower, 0.0))
        clipped = np.clip(velocity, -down, up)
        clipping = clipped != velocity
        started = clipping & ~self._clipping
        for i in np.flatnonzero(started):
            self._clips += 1
            if math.log2(self._clips).is_integer():  # the 1st, 2nd, 4th, ...: never a flood
                side = "upper" if velocity[i] > 0 else "lower"
                bound = self._upper[i] if side == "upper" else self._lower[i]
                self._log.warning("position limit: %s at %.3f (%s bound %.3f): motion toward the bound held to "
                                  "%.3f instead of %.3f (%d times so far)", self.bounds.names[i], q[i], side,
                                  bound, clipped[i], velocity[i], self._clips)
        self._clipping = clipping
        return clipped
