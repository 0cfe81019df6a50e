"""Decision-vector layout z = [x_0, ..., x_N, u_0, ..., u_{N-1}] and the exact double integrator.

x_k = [q_k, v_k] (18), u_k = generalised acceleration (9). The base velocity is expressed in world
coordinates, so G(q) = I in the prediction model and the discrete dynamics are linear and exact:
q_{k+1} = q_k + dt v_k + dt^2/2 u_k,  v_{k+1} = v_k + dt u_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from htmpc.params import NQ, NU, NX


@dataclass(frozen=True)
class Layout:
    """Index arithmetic for a horizon of ``horizon`` steps."""

    horizon: int

    @property
    def n_states(self) -> int:
        return NX * (self.horizon + 1)

    @property
    def nz(self) -> int:
        return self.n_states + NU * self.horizon

    def q_index(self, k: int) -> slice:
        return slice(NX * k, NX * k + NQ)

    def v_index(self, k: int) -> slice:
        return slice(NX * k + NQ, NX * (k + 1))

    def u_index(self, k: int) -> slice:
        start = self.n_states + NU * k
        return slice(start, start + NU)

    def states(self, z: np.ndarray) -> np.ndarray:
        """View of the states, shape (N+1, 18)."""
        return z[: self.n_states].reshape(self.horizon + 1, NX)

    def inputs(self, z: np.ndarray) -> np.ndarray:
        """View of the inputs, shape (N, 9)."""
        return z[self.n_states :].reshape(self.horizon, NU)

    def pack(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(xs).ravel(), np.asarray(us).ravel()])


def discrete_dynamics(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Matrices (A, B) of x_{k+1} = A x_k + B u_k for step ``dt`` [s]."""
    eye = np.eye(NQ)
    a = np.block([[eye, dt * eye], [np.zeros((NQ, NQ)), eye]])
    b = np.vstack([0.5 * dt**2 * eye, dt * eye])
    return a, b


def rollout(x0: np.ndarray, us: np.ndarray, dt: float) -> np.ndarray:
    """States x_0..x_N, shape (N+1, 18), from ``x0`` under inputs ``us`` (N, 9), exactly."""
    n = us.shape[0]
    v = np.empty((n + 1, NQ))
    v[0] = x0[NQ:]
    v[1:] = x0[NQ:] + dt * np.cumsum(us, axis=0)
    q = np.empty((n + 1, NQ))
    q[0] = x0[:NQ]
    q[1:] = x0[:NQ] + np.cumsum(dt * v[:-1] + 0.5 * dt**2 * us, axis=0)
    return np.hstack([q, v])
