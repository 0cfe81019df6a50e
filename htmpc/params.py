"""Default parameters, taken from the paper and the authors' published configuration.

Sources (see ``shared/REFERENCE.md``): Du, Zhou, Schoellig, "Hierarchical Task Model Predictive Control
for Sequential Mobile Manipulation Tasks", and GitHub utiasDSL/mobile_manipulation (commit 03bdc7e,
``mmseq_run/config/``). All physical quantities are SI: m, rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from htmpc.errors import ConfigError

NQ = 9
"""Generalised coordinates: base x [m], y [m], yaw [rad], then the six UR10 joints [rad]."""
NV = 9
"""Generalised velocities: world-frame base rates (x, y, yaw), then the six joint rates."""
NX = NQ + NV
NU = NV
"""Inputs are generalised accelerations."""

BASE = slice(0, 3)
ARM = slice(3, 9)

Q_HOME = np.array([0.0, 0.0, 0.0, np.pi / 2, -np.pi / 4, np.pi / 2, -np.pi / 4, np.pi / 2, 0.417 * np.pi])
"""Home configuration [m, m, rad, rad x6] (authors' configuration)."""


def _vec(values: list[float]) -> np.ndarray:
    return np.array(values, dtype=float)


@dataclass(frozen=True)
class RobotLimits:
    """Box limits of the 9-DoF robot, each a length-9 array.

    Attributes:
        q_lower, q_upper: position bounds [m | rad].
        v_max: symmetric velocity bound [m/s | rad/s].
        a_max: symmetric acceleration (input) bound [m/s^2 | rad/s^2].
        j_max: symmetric jerk (input-rate) bound [m/s^3 | rad/s^3].
    """

    q_lower: np.ndarray = field(
        default_factory=lambda: _vec([-10, -10, -2 * np.pi, 0, -np.pi, -np.pi, -np.pi, -np.pi, -np.pi])
    )
    q_upper: np.ndarray = field(
        default_factory=lambda: _vec([10, 10, 2 * np.pi, np.pi, np.pi, np.pi, np.pi, np.pi, np.pi])
    )
    v_max: np.ndarray = field(default_factory=lambda: _vec([1.1, 1.1, 2, 2, 2, 3, 3, 3, 3]))
    a_max: np.ndarray = field(default_factory=lambda: _vec([2.5, 2.5, 1.0, 2.16, 2.16, 3.15, 3.2, 3.2, 3.2]))
    j_max: np.ndarray = field(default_factory=lambda: _vec([10, 10, 10, 80, 80, 80, 80, 80, 80]))

    def __post_init__(self) -> None:
        for name in ("q_lower", "q_upper", "v_max", "a_max", "j_max"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (NQ,) or not np.all(np.isfinite(arr)):
                raise ConfigError(f"RobotLimits.{name}: expected {NQ} finite values, got {arr!r}")
            object.__setattr__(self, name, arr)
        if np.any(self.q_lower >= self.q_upper):
            bad = np.flatnonzero(self.q_lower >= self.q_upper).tolist()
            raise ConfigError(f"RobotLimits: q_lower >= q_upper at joints {bad}")
        for name in ("v_max", "a_max", "j_max"):
            if np.any(getattr(self, name) <= 0):
                raise ConfigError(f"RobotLimits.{name}: every bound must be > 0")

    def with_base_speed(self, speed: float) -> RobotLimits:
        """Copy with the planar base speed bound set to ``speed`` [m/s] (the delivery demo uses 0.5)."""
        v = self.v_max.copy()
        v[0:2] = speed
        return RobotLimits(self.q_lower, self.q_upper, v, self.a_max, self.j_max)


@dataclass(frozen=True)
class EffortWeights:
    """Weights of the effort cost J_eff = 1/2 sum_{k<N} (S|v_k|^2 + R|u_k|^2) + 1/2 W|du_k|^2.

    Attributes:
        velocity: S per generalised velocity [1/(m/s)^2 | 1/(rad/s)^2]; the terminal state is unweighted.
        acceleration: R per input.
        jerk: W per input difference du_k = u_k - u_{k-1} (u_{-1} is the previously applied input).
    """

    velocity: np.ndarray = field(default_factory=lambda: np.full(NV, 0.1))
    acceleration: np.ndarray = field(default_factory=lambda: _vec([0.1, 0.1, 0.1] + [0.02] * 6))
    jerk: np.ndarray = field(default_factory=lambda: _vec([0.1, 0.1, 0.1] + [0.0] * 6))

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (NV,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ConfigError(f"EffortWeights.{name}: expected {NV} finite values >= 0, got {arr!r}")
            object.__setattr__(self, name, arr)


@dataclass(frozen=True)
class BarrierParams:
    """Relaxed log barrier B(h) = -mu log h for h >= zeta, quadratic extension below (see barrier.py).

    Attributes:
        mu: barrier weight [cost units].
        zeta: switching point [same unit as h].
    """

    mu: float
    zeta: float

    def __post_init__(self) -> None:
        if not (self.mu > 0 and self.zeta > 0):
            raise ConfigError(f"BarrierParams: mu and zeta must be > 0, got mu={self.mu}, zeta={self.zeta}")


@dataclass(frozen=True)
class SoftConstraintParams:
    """Which soft constraints enter every task's cost, and their barrier parameters."""

    bounds: BarrierParams = BarrierParams(mu=1e-3, zeta=5e-3)
    collision: BarrierParams = BarrierParams(mu=1e-4, zeta=5e-3)
    collision_margin: float = 0.05
    """Required signed distance between collision spheres [m]."""
    self_collision: bool = True
    """False sets the collision barrier weight to zero (the compiled functions are shared)."""
    jerk_bounds: bool = True
