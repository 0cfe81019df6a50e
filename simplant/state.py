"""Immutable snapshots of the plant's measured state."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


def frozen_copy(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """A read-only float64 copy of ``values``."""
    out = np.array(values, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class PlantState:
    """Full state at simulation time ``t`` [s].

    q: [base x m, base y m, base yaw rad, 6 UR10 joint angles rad], shape (9,).
    v: [base vx m/s, vy m/s (world frame), yaw rate rad/s, 6 joint rates rad/s], shape (9,).
    Arrays are read-only.
    """

    t: float
    q: NDArray[np.float64]
    v: NDArray[np.float64]


@dataclass(frozen=True)
class PlantArmState:
    """UR10 joint angles ``q`` [rad] and rates ``v`` [rad/s], shape (6,), at simulation time ``t`` [s]."""

    t: float
    q: NDArray[np.float64]
    v: NDArray[np.float64]
