"""Where the emulated base's wheel motion comes from: a pluggable :class:`WheelSource`.

The emulator asks its source once per control tick: ``advance(dt_s, commanded)`` applies the four wheel
speeds [rad/s, wheel order FL, FR, RL, RR, positive = rolling forward] the drivers command for one tick and
returns the measured wheel speeds and positions at the end of it. :class:`FirstOrderWheelModel` lags each
wheel behind its command (tests, the standalone emulator); :class:`PlantWheelSource` drives simplant's base
over the bus (the node), so the stack runs on the real protocol with the same physics.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from emulators.ridgeback.errors import RidgebackEmulatorError
from htmpc_stack.messages import BaseTwistCommand, PlantBaseState
from htmpc_stack.messages.fields import BASE_SPEED_BOUND_M_S, BASE_YAW_RATE_BOUND_RAD_S
from htmpc_stack.node import Latest, Publisher
from mm_description.mecanum import twist_from_wheel_speeds, wheel_speeds_from_twist
from stackbase.checks import finite_vector
from stackbase.errors import SettingError

N_WHEELS = 4


def _vector4(values: Sequence[float] | np.ndarray, what: str) -> np.ndarray:
    try:
        return np.asarray(finite_vector(what, np.asarray(values, dtype=float), N_WHEELS, unit="rad/s"))
    except SettingError as exc:
        raise RidgebackEmulatorError(f"{exc} (FL, FR, RL, RR)") from None


@dataclass(frozen=True)
class WheelSample:
    """The four wheels after a tick (FL, FR, RL, RR): speeds [rad/s] and positions [rad], positive forward."""

    speeds: tuple[float, ...]
    positions: tuple[float, ...]


class WheelSource(ABC):
    """The wheel motion of the emulated base."""

    @abstractmethod
    def advance(self, dt_s: float, commanded: np.ndarray) -> WheelSample:
        """Apply the commanded wheel speeds [rad/s] for ``dt_s`` [s]; the wheels at the end of the step."""

    @abstractmethod
    def sample(self) -> WheelSample:
        """The current state, without advancing."""


class FirstOrderWheelModel(WheelSource):
    """Each wheel's speed follows its command through a first-order lag of ``tau_s`` [s] (0: no lag); the
    position integrates the speed (explicit Euler over one tick)."""

    def __init__(self, tau_s: float = 0.05) -> None:
        if not math.isfinite(tau_s) or tau_s < 0.0:
            raise RidgebackEmulatorError(f"tau_s must be >= 0 s, got {tau_s}")
        self.tau_s = tau_s
        self._speeds = np.zeros(N_WHEELS)
        self._positions = np.zeros(N_WHEELS)

    def advance(self, dt_s: float, commanded: np.ndarray) -> WheelSample:
        command = _vector4(commanded, "commanded wheel speeds")
        alpha = 1.0 if self.tau_s == 0.0 else 1.0 - math.exp(-dt_s / self.tau_s)
        self._speeds = self._speeds + alpha * (command - self._speeds)
        self._positions = self._positions + self._speeds * dt_s
        return self.sample()

    def sample(self) -> WheelSample:
        return WheelSample(tuple(self._speeds.tolist()), tuple(self._positions.tolist()))


class PlantWheelSource(WheelSource):
    """The wheels of simplant's base: ``command`` publishes on ``plant/cmd/base``, ``state`` reads ``plant/state/base``.

    ``advance`` publishes the body twist the commanded wheel speeds produce (mecanum forward kinematics,
    least squares; clipped to the message's bounds, :attr:`clipped` counts it), as the driver's ``sim``
    backend does, and returns the newest plant twist as wheel speeds (inverse kinematics); the positions
    integrate those speeds. Before the plant's first reading the wheels are at rest.
    """

    def __init__(self, command: Publisher[BaseTwistCommand], state: Latest[PlantBaseState]) -> None:
        self._command = command
        self._state = state
        self._positions = np.zeros(N_WHEELS)
        self.clipped = 0

    def advance(self, dt_s: float, commanded: np.ndarray) -> WheelSample:
        vx, vy, wz = (float(v) for v in twist_from_wheel_speeds(_vector4(commanded, "commanded wheel speeds")))
        bounded = (_clip(vx, BASE_SPEED_BOUND_M_S), _clip(vy, BASE_SPEED_BOUND_M_S),
                   _clip(wz, BASE_YAW_RATE_BOUND_RAD_S))
        if bounded != (vx, vy, wz):
            self.clipped += 1
        self._command.publish(vx=bounded[0], vy=bounded[1], wz=bounded[2])
        self._positions = self._positions + self._speeds() * dt_s
        return self.sample()

    def _speeds(self) -> np.ndarray:
        state = self._state.get()
        if state is None:
            return np.zeros(N_WHEELS)
        return np.asarray(wheel_speeds_from_twist((state.vx, state.vy, state.wz)), dtype=float)

    def sample(self) -> WheelSample:
        return WheelSample(tuple(self._speeds().tolist()), tuple(self._positions.tolist()))


def _clip(value: float, bound: float) -> float:
    return max(-bound, min(bound, value))
