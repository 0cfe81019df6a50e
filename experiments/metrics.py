"""The random square-wave generator and the normalised base-error metric of REFERENCE.md.

Generator ("Random square-wave tests"): r = 2.08 + 0.25 U [m], θ = 2π U [rad] (two draws of one seeded
``numpy.random.Generator``, r first), peak = EE_home_xy + r (cos θ, sin θ); a peak is rejected unless
|peak| < 3 m.

Metric: the base error is split at the first sample where the reference is within 1e-3 m of its final
value; Part 1 = err[:N] / err[0], Part 2 = err[N:] / err[N], each reduced to its time average
Σ|x| Δt / (t_end - t_start), Δt the sample spacing with the last spacing repeated (the authors'
``integrate_zoh`` in utiasDSL/mobile_manipulation, ``mmseq_utils/math.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from htmpc.errors import InputError

EE_HOME_XY = np.array([1.48985, 0.17431])
"""EE position (x, y) at the home configuration with the base at the origin [m]."""
PEAK_RADIUS_MIN = 2.08
"""Smallest distance of a peak from EE_home_xy [m]."""
PEAK_RADIUS_SPAN = 0.25
"""Range of that distance [m]."""
PEAK_NORM_MAX = 3.0
"""Peaks with |peak| >= this are rejected [m]."""
SPLIT_TOLERANCE = 1e-3
"""The reference is 'at its final value' within this distance [m]."""


def random_peaks(rng: np.random.Generator, count: int, ee_home_xy: np.ndarray = EE_HOME_XY) -> np.ndarray:
    """``count`` base peak targets (count, 2) [m] drawn by rejection from ``rng``."""
    if count < 0:
        raise InputError(f"random_peaks: count must be >= 0, got {count}")
    peaks: list[np.ndarray] = []
    while len(peaks) < count:
        radius = PEAK_RADIUS_MIN + PEAK_RADIUS_SPAN * rng.random()
        theta = 2.0 * np.pi * rng.random()
        peak = np.asarray(ee_home_xy, dtype=float) + radius * np.array([np.cos(theta), np.sin(theta)])
        if np.linalg.norm(peak) < PEAK_NORM_MAX:
            peaks.append(peak)
    return np.array(peaks).reshape(count, 2)


def peak_direction(peak: np.ndarray, ee_home_xy: np.ndarray = EE_HOME_XY) -> float:
    """Direction of a peak seen from the EE home position [rad] in [-π, π] (the radial heat map's angle)."""
    d = np.asarray(peak, dtype=float) - ee_home_xy
    return float(np.arctan2(d[1], d[0]))


def split_index(reference: np.ndarray, tolerance: float = SPLIT_TOLERANCE) -> int:
    """First sample of ``reference`` (samples, dim) within ``tolerance`` [m] of its last sample."""
    reference = np.asarray(reference, dtype=float)
    if reference.ndim != 2 or len(reference) == 0:
        raise InputError(f"split_index: expected a (samples, dim) reference, got shape {reference.shape}")
    close = np.flatnonzero(np.linalg.norm(reference - reference[-1], axis=1) <= tolerance)
    return int(close[0])


def time_average(t: np.ndarray, x: np.ndarray) -> float:
    """Σ|x_i| Δt_i / (t_end - t_start), Δt_i = t_{i+1} - t_i with the last spacing repeated [unit of x]."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if t.shape != x.shape or t.size < 2:
        raise InputError(f"time_average: need >= 2 samples of matching shape, got t {t.shape}, x {x.shape}")
    dts = np.append(np.diff(t), t[-1] - t[-2])
    return float(np.sum(np.abs(x) * dts) / (t[-1] - t[0]))


@dataclass(frozen=True)
class NormalisedError:
    """The two parts of a normalised base error.

    Attributes:
        split: N, index of the first Part 2 sample.
        part1, part2: time averages of err[:N] / err[0] and err[N:] / err[N] [-].
        normalised1, normalised2: the normalised series themselves [-].
    """

    split: int
    part1: float
    part2: float
    normalised1: np.ndarray
    normalised2: np.ndarray


def normalised_base_error(t: np.ndarray, error: np.ndarray, reference: np.ndarray) -> NormalisedError:
    """The metric of REFERENCE.md for base errors ``error`` [m] and references (samples, 2) [m] at ``t`` [s]."""
    t, error = np.asarray(t, dtype=float), np.asarray(error, dtype=float)
    n = split_index(reference)
    if not 2 <= n <= len(t) - 2:
        raise InputError(f"normalised_base_error: the reference reaches its final value at sample {n} of "
                         f"{len(t)}; each part needs at least two samples")
    part1, part2 = error[:n] / error[0], error[n:] / error[n]
    return NormalisedError(n, time_average(t[:n], part1), time_average(t[n:], part2), part1, part2)


def mean_std(values: list[float] | np.ndarray) -> dict[str, float]:
    """{"mean", "std"} of ``values`` (population std, as numpy)."""
    arr = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(arr)), "std": float(np.std(arr))}
