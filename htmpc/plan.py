"""A planned trajectory and the velocity commands interpolated from it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from htmpc.layout import rollout
from htmpc.params import NQ, RobotLimits


@dataclass(frozen=True)
class Plan:
    """States x_0..x_N (N+1, 18) and accelerations u_0..u_{N-1} (N, 9) from time ``t0`` [s]."""

    t0: float
    dt: float
    states: np.ndarray
    inputs: np.ndarray

    @property
    def horizon(self) -> int:
        return self.inputs.shape[0]

    def velocity_command(self, t: float, limits: RobotLimits | None = None) -> np.ndarray:
        """Velocity [m/s | rad/s] at time ``t`` [s]: the planned accelerations integrated.

        Before ``t0`` the first planned velocity; after the horizon the last one. With ``limits`` the
        command is clipped to the velocity bounds.
        """
        tau = min(max(t - self.t0, 0.0), self.dt * self.horizon)
        k = min(int(tau / self.dt), self.horizon - 1)
        v = self.states[k, NQ:] + self.inputs[k] * (tau - k * self.dt)
        if limits is not None:
            v = np.clip(v, -limits.v_max, limits.v_max)
        return v

    def shifted(self, x0: np.ndarray, t0: float) -> Plan:
        """Inputs shifted by one step with a zero appended, re-predicted from the state ``x0``."""
        inputs = np.vstack([self.inputs[1:], np.zeros((1, self.inputs.shape[1]))])
        return Plan(t0, self.dt, rollout(x0, inputs, self.dt), inputs)

    def is_finite(self) -> bool:
        return bool(np.all(np.isfinite(self.states)) and np.all(np.isfinite(self.inputs)))


def stopping_plan(x0: np.ndarray, t0: float, dt: float, horizon: int, limits: RobotLimits) -> Plan:
    """Decelerate every joint to rest as fast as the acceleration bounds allow."""
    inputs = np.zeros((horizon, NQ))
    v = x0[NQ:].copy()
    for k in range(horizon):
        inputs[k] = np.clip(-v / dt, -limits.a_max, limits.a_max)
        v = v + dt * inputs[k]
    return Plan(t0, dt, rollout(x0, inputs, dt), inputs)
