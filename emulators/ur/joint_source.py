"""Where the emulated controller's joint state comes from: a pluggable :class:`JointSource`.

The controller asks its source once per control tick: ``advance(dt_s, qd_command)`` applies the joint
speeds the running program commands for one tick and returns the joint state at the end of it. The
default source, :class:`FirstOrderJointModel`, integrates the commanded speeds through a first-order lag;
a source fed by the simulated plant over the bus implements the same two methods (it would publish
``qd_command`` and return the newest plant reading), so nothing else in the emulator changes.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from emulators.ur.errors import EmulatorError
from stackbase.checks import finite_vector
from stackbase.errors import SettingError

N_JOINTS = 6


def _vector6(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    try:
        return np.asarray(finite_vector(what, np.asarray(values, dtype=float), N_JOINTS))
    except SettingError as exc:
        raise EmulatorError(str(exc)) from None


@dataclass(frozen=True)
class JointSample:
    """Joint state after a tick: actual and target positions [rad] and speeds [rad/s]."""

    actual_q: tuple[float, ...]
    actual_qd: tuple[float, ...]
    target_q: tuple[float, ...]
    target_qd: tuple[float, ...]


class JointSource(ABC):
    """Joint state of the emulated arm."""

    @abstractmethod
    def advance(self, dt_s: float, qd_command: np.ndarray) -> JointSample:
        """Apply ``qd_command`` [rad/s] for ``dt_s`` [s] and return the state at the end of the step."""

    @abstractmethod
    def sample(self) -> JointSample:
        """The current state, without advancing."""


class FirstOrderJointModel(JointSource):
    """Each joint's speed follows the command through a first-order lag of time constant ``tau_s`` [s].

    The target position integrates the command exactly; the actual position integrates the lagged speed
    (explicit Euler over one tick). ``tau_s`` = 0 makes the actual speed equal the command.
    """

    def __init__(self, q0: Sequence[float], tau_s: float = 0.02) -> None:
        if not math.isfinite(tau_s) or tau_s < 0.0:
            raise EmulatorError(f"tau_s must be >= 0 s, got {tau_s}")
        self.tau_s = tau_s
        self._q = _vector6(q0, "q0").copy()
        self._qd = np.zeros(N_JOINTS)
        self._target_q = self._q.copy()
        self._target_qd = np.zeros(N_JOINTS)

    def set_positions(self, q: Sequence[float]) -> None:
        """Place the arm at ``q`` [rad] at rest (for tests and resets)."""
        self._q = _vector6(q, "q").copy()
        self._target_q = self._q.copy()
        self._qd[:] = 0.0
        self._target_qd[:] = 0.0

    def advance(self, dt_s: float, qd_command: np.ndarray) -> JointSample:
        command = _vector6(qd_command, "qd_command")
        alpha = 1.0 if self.tau_s == 0.0 else 1.0 - math.exp(-dt_s / self.tau_s)
        self._qd = self._qd + alpha * (command - self._qd)
        self._q = self._q + self._qd * dt_s
        self._target_qd = command.copy()
        self._target_q = self._target_q + command * dt_s
        return self.sample()

    def sample(self) -> JointSample:
        return JointSample(tuple(self._q.tolist()), tuple(self._qd.tolist()), tuple(self._target_q.tolist()),
                           tuple(self._target_qd.tolist()))
