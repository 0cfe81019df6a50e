"""Configuration of the simulated plant, checked when it is built."""

import math
from dataclasses import dataclass

from simplant.errors import PlantConfigError
from simplant.robot import JOINT_NAMES, NUM_DOF, Q_HOME

MAX_SERVO_FREQUENCY_X_TIMESTEP = 0.5
"""Stability margin: the servo natural frequency times the timestep must stay below this [rad]."""


@dataclass(frozen=True)
class MeasurementNoise:
    """Zero-mean Gaussian noise added to the measured state (the truth stays noise-free).

    q_std: per-DoF standard deviation of q [m, m, rad, rad x 6]; v_std: the same for v [m/s, rad/s];
    seed: seed of the random generator, re-seeded on every reset so runs are reproducible.
    """

    q_std: tuple[float, ...]
    v_std: tuple[float, ...]
    seed: int = 0

    def __post_init__(self) -> None:
        for name, std in (("q_std", self.q_std), ("v_std", self.v_std)):
            if len(std) != NUM_DOF or not all(math.isfinite(s) and s >= 0.0 for s in std):
                raise PlantConfigError(f"MeasurementNoise.{name} must hold {NUM_DOF} finite values >= 0, got {std}")


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the MuJoCo plant.

    timestep_s: physics step [s] (500 Hz by default).
    servo_frequency_rad_s: natural frequency of every velocity servo [rad/s]; the gains are scaled by
        each DoF's inertia at q_home so that all DoFs respond alike.
    servo_damping_ratio: damping ratio of every velocity servo [-] (1 = critically damped).
    q0: configuration at reset [m, m, rad, rad x 6], ordered as ``JOINT_NAMES``.
    scene: add the delivery scene (six chairs, three people); the ground plane is always there.
    noise: measurement noise on ``Plant.state()``; None (the default) measures the exact state.
    """

    timestep_s: float = 0.002
    servo_frequency_rad_s: float = 50.0
    servo_damping_ratio: float = 1.0
    q0: tuple[float, ...] = Q_HOME
    scene: bool = True
    noise: MeasurementNoise | None = None

    def __post_init__(self) -> None:
        for name in ("timestep_s", "servo_frequency_rad_s", "servo_damping_ratio"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PlantConfigError(f"PlantConfig.{name} must be finite and > 0, got {value}")
        if self.servo_frequency_rad_s * self.timestep_s >= MAX_SERVO_FREQUENCY_X_TIMESTEP:
            raise PlantConfigError(
                f"servo_frequency_rad_s * timestep_s = {self.servo_frequency_rad_s * self.timestep_s:.3f} "
                f"must stay below {MAX_SERVO_FREQUENCY_X_TIMESTEP} for a stable servo"
            )
        if len(self.q0) != NUM_DOF or not all(math.isfinite(v) for v in self.q0):
            raise PlantConfigError(f"PlantConfig.q0 must hold {NUM_DOF} finite values {JOINT_NAMES}, got {self.q0}")
