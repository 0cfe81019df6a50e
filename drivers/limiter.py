"""Velocity limiter: clips commands to the velocity bounds and ramps the output within the acceleration bounds.

Both limits scale the whole vector instead of clipping each axis on its own, so a limited command keeps
its direction: a joint-space motion stays on its path, a base twist keeps its heading. The rate limit
moves the output along a straight line in velocity space, every axis reaching the target together.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drivers.errors import DriverError
from mm_description.limits import AxisLimits

logger = logging.getLogger(__name__)

LOG_PERIOD_S = 1.0
"""At most one log line per kind of violation per this much driver time [s]."""


class VelocityLimiter:
    """The velocity a driver sends, shaped from commands so that it never breaks ``limits``.

    Call :meth:`limit` with every fresh command and :meth:`decelerate` when there is none; both
    return the velocity to send now, ``dt_s`` [s] after the previous one. The output starts at rest.
    """

    def __init__(self, limits: AxisLimits) -> None:
        self.limits = limits
        self._v_max = np.asarray(limits.max_velocity)
        self._a_max = np.asarray(limits.max_acceleration)
        self._output = np.zeros(limits.size)
        self._velocity_violations = 0
        self._acceleration_violations = 0
        self._time_s = 0.0
        self._unlogged = {"velocity": 0, "acceleration": 0}
        self._logged_at_s = {"velocity": -math.inf, "acceleration": -math.inf}

    @property
    def output(self) -> NDArray[np.float64]:
        """The velocity sent last [m/s or rad/s per axis] (a copy)."""
        return self._output.copy()

    @property
    def velocity_violations(self) -> int:
        """Commands that exceeded the velocity bounds and were scaled down."""
        return self._velocity_violations

    @property
    def acceleration_violations(self) -> int:
        """Commands that could not be reached within one step of the acceleration bounds."""
        return self._acceleration_violations

    def at_rest(self) -> bool:
        """True once the output is exactly zero."""
        return not np.any(self._output)

    def reset(self) -> None:
        """Put the output at rest without a ramp: the hardware has stopped on its own (a fault, a stop)."""
        self._output = np.zeros_like(self._output)

    def limit(self, command: ArrayLike, dt_s: float) -> NDArray[np.float64]:
        """Scale ``command`` into the velocity bounds, then step toward it within the acceleration bounds.

        Raises DriverError (output unchanged) for a wrong shape, NaN/Inf or a bad ``dt_s``.
        """
        target = self._checked(command)
        self._advance(dt_s)
        scale = float(np.max(np.abs(target) / self._v_max))
        if scale > 1.0:
            self._velocity_violations += 1
            self._report("velocity", f"{target} exceeds {self._v_max}, scaled by 1/{scale:.3f}")
            target = target / scale
        if self._step_toward(target, dt_s):
            self._acceleration_violations += 1
            self._report("acceleration", f"the step to {target} exceeds {self._a_max} * {dt_s:.4f} s")
        return self.output

    def decelerate(self, dt_s: float) -> NDArray[np.float64]:
        """Step toward rest within the acceleration bounds (watchdog, shutdown): not a violation."""
        self._advance(dt_s)
        self._step_toward(np.zeros_like(self._output), dt_s)
        return self.output

    def _step_toward(self, target: NDArray[np.float64], dt_s: float) -> bool:
        """Move the output toward ``target`` by at most ``a_max * dt_s`` per axis; True if that fell short."""
        delta = target - self._output
        ratio = float(np.max(np.abs(delta) / (self._a_max * dt_s)))
        if ratio <= 1.0:
            self._output = target.copy()
            return False
        self._output = self._output + delta / ratio
        return True

    def _report(self, kind: str, detail: str) -> None:
        """Log a violation unless one of its kind was logged within the last LOG_PERIOD_S of driver time."""
        self._unlogged[kind] += 1
        if self._time_s - self._logged_at_s[kind] >= LOG_PERIOD_S:
            total = self._velocity_violations if kind == "velocity" else self._acceleration_violations
            logger.warning(
                "%s limit of %s: %s (%d in the last period, %d since start)",
                kind,
                ", ".join(self.limits.names),
                detail,
                self._unlogged[kind],
                total,
            )
            self._unlogged[kind] = 0
            self._logged_at_s[kind] = self._time_s

    def _checked(self, command: ArrayLike) -> NDArray[np.float64]:
        try:
            vec = np.asarray(command, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise DriverError(f"command must be {self.limits.size} numbers for {self.limits.names}") from exc
        if vec.shape != (self.limits.size,):
            raise DriverError(f"command must have shape ({self.limits.size},) for {self.limits.names}, got {vec.shape}")
        if not np.all(np.isfinite(vec)):
            raise DriverError(f"command contains NaN or Inf: {vec}")
        return vec

    def _advance(self, dt_s: float) -> None:
        """Check ``dt_s`` [s] and advance the driver time that paces the log."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise DriverError(f"dt_s must be finite and > 0 s, got {dt_s}")
        self._time_s += dt_s
