"""Default parameters of the controller, taken from the paper and the authors' published configuration.

The robot's dimensions, home pose and limits are the robot description's (:mod:`mm_description`),
re-exported here for the controller's modules; the cost weights and barrier settings live here.

Sources (see ``shared/REFERENCE.md``): Du, Zhou, Schoellig, "Hierarchical Task Model Predictive Control
for Sequential Mobile Manipulation Tasks", and GitHub utiasDSL/mobile_manipulation (commit 03bdc7e,
``mmseq_run/config/``). All physical quantities are SI: m, rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from htmpc.errors import ConfigError
from mm_description.joints import ARM, BASE, NQ, NU, NV, NX, Q_HOME
from mm_description.limits import RobotLimits

__all__ = ["ARM", "BASE", "NQ", "NU", "NV", "NX", "Q_HOME", "BarrierParams", "EffortWeights", "RobotLimits",
           "SoftConstraintParams"]


def _vec(values: list[float]) -> np.ndarray:
    return np.array(values, dtype=float)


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
    jerk_barrier: Literal["per_step", "rate"] = "per_step"
    """How the jerk bound enters its barrier: ``per_step`` h = j_max dt - du_k (the authors' code,
    REFERENCE.md "HTMPC settings": the bound on the input change per step), or ``rate``
    h = j_max - du_k / dt. Same feasible set; the per-step barrier's quadratic branch is 1/dt^2 (100x) softer."""

    def __post_init__(self) -> None:
        if self.jerk_barrier not in ("per_step", "rate"):
            raise ConfigError(f"SoftConstraintParams.jerk_barrier must be 'per_step' or 'rate', "
                              f"got {self.jerk_barrier!r}")
