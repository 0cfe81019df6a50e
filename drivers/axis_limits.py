"""Velocity and acceleration bounds of a group of axes (the joints of an arm, the DoFs of a base)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drivers.errors import DriverError


@dataclass(frozen=True)
class AxisLimits:
    """Symmetric bounds per axis, enforced by a driver whatever it is commanded.

    names: axis names, for messages; max_velocity: |v| bound per axis [m/s or rad/s];
    max_acceleration: |dv/dt| bound per axis [m/s^2 or rad/s^2].
    """

    names: tuple[str, ...]
    max_velocity: tuple[float, ...]
    max_acceleration: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        for field in ("max_velocity", "max_acceleration"):
            values = getattr(self, field)
            if len(values) != n or not all(np.isfinite(v) and v > 0.0 for v in values):
                raise DriverError(f"AxisLimits.{field}: expected {n} finite values > 0 for {self.names}, got {values}")

    @classmethod
    def of(cls, names: Iterable[str], max_velocity: Iterable[float], max_acceleration: Iterable[float]) -> AxisLimits:
        """Limits from any iterables (e.g. NumPy slices), converted to tuples of floats."""
        return cls(tuple(names), tuple(map(float, max_velocity)), tuple(map(float, max_acceleration)))

    @property
    def size(self) -> int:
        """Number of axes."""
        return len(self.names)

    def stop_time_s(self, velocity: NDArray[np.float64]) -> float:
        """Shortest time to decelerate from ``velocity`` to rest within the acceleration bounds [s]."""
        return float(np.max(np.abs(velocity) / np.asarray(self.max_acceleration)))
