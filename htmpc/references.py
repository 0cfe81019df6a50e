"""Reference signals r(t) for tracking tasks, sampled on the prediction horizon.

Every reference maps a control time t [s] to a point (m, world frame). ``sample(times)`` returns an
array of shape (len(times), dim). ``preview=False`` on a task makes the controller hold r(t) over the
whole horizon instead (the waypoint baseline, HTMPC_WPT).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from htmpc.errors import ConfigError


def _points(points: object, name: str) -> np.ndarray:
    arr = np.atleast_2d(np.asarray(points, dtype=float))
    if arr.ndim != 2 or arr.shape[0] == 0 or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: expected a non-empty (n, dim) array of finite numbers, got {points!r}")
    return arr


def _times(times: object, count: int, name: str) -> np.ndarray:
    arr = np.asarray(times, dtype=float).ravel()
    if arr.shape != (count,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: expected {count} finite times, got {times!r}")
    if np.any(np.diff(arr) <= 0):
        raise ConfigError(f"{name}: times must be strictly increasing, got {arr.tolist()}")
    return arr


class Reference(ABC):
    """A reference trajectory of fixed dimension."""

    dim: int

    @abstractmethod
    def sample(self, times: np.ndarray) -> np.ndarray:
        """Reference points at ``times`` [s], shape (len(times), dim) [m]."""

    def at(self, t: float) -> np.ndarray:
        """Reference point at one time [s]."""
        return self.sample(np.array([t]))[0]


@dataclass(frozen=True)
class ConstantReference(Reference):
    """A fixed waypoint [m]."""

    point: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _points(self.point, "ConstantReference.point")[0].copy())
        object.__setattr__(self, "dim", self.point.shape[0])

    def sample(self, times: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.point, (len(times), self.dim)).copy()


@dataclass(frozen=True)
class PiecewiseConstantReference(Reference):
    """``points[i]`` from ``times[i]`` [s] until ``times[i+1]``; before ``times[0]`` the first point.

    A square wave is two points: the peak from 0 s, the valley from 8 s.
    """

    times: np.ndarray
    points: np.ndarray

    def __post_init__(self) -> None:
        pts = _points(self.points, "PiecewiseConstantReference.points")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "times", _times(self.times, pts.shape[0], "PiecewiseConstantReference"))
        object.__setattr__(self, "dim", pts.shape[1])

    def sample(self, times: np.ndarray) -> np.ndarray:
        idx = np.clip(np.searchsorted(self.times, np.asarray(times), side="right") - 1, 0, None)
        return self.points[idx]


@dataclass(frozen=True)
class PiecewiseLinearReference(Reference):
    """Linear interpolation between ``points`` at ``times`` [s]; held constant outside."""

    times: np.ndarray
    points: np.ndarray

    def __post_init__(self) -> None:
        pts = _points(self.points, "PiecewiseLinearReference.points")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "times", _times(self.times, pts.shape[0], "PiecewiseLinearReference"))
        object.__setattr__(self, "dim", pts.shape[1])

    def sample(self, times: np.ndarray) -> np.ndarray:
        t = np.asarray(times, dtype=float)
        return np.stack([np.interp(t, self.times, self.points[:, d]) for d in range(self.dim)], axis=1)


def square_wave(peak: np.ndarray, valley: np.ndarray, switch_time: float = 8.0) -> PiecewiseConstantReference:
    """Peak for t < ``switch_time`` [s], then the valley (the paper's 16 s square-wave test)."""
    return PiecewiseConstantReference(np.array([0.0, switch_time]), np.vstack([peak, valley]))


def straight_line(
    start: np.ndarray, goal: np.ndarray, speed: float, start_time: float = 0.0
) -> PiecewiseLinearReference:
    """From ``start`` to ``goal`` [m] at constant ``speed`` [m/s] from ``start_time`` [s], then hold."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    if not speed > 0:
        raise ConfigError(f"straight_line: speed must be > 0 m/s, got {speed}")
    duration = float(np.linalg.norm(goal - start)) / speed
    if duration == 0.0:
        return PiecewiseLinearReference(np.array([start_time, start_time + 1.0]), np.vstack([start, goal]))
    return PiecewiseLinearReference(np.array([start_time, start_time + duration]), np.vstack([start, goal]))
