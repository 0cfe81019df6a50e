"""Plant realism options of the experiments: ideal, or measurement noise with a one-period actuation delay."""

from __future__ import annotations

from dataclasses import dataclass

from htmpc.errors import ConfigError
from htmpc.sim import SimConfig

COMMAND_PERIOD = 0.01
"""Physics / command period of every experiment, and the common evaluation grid [s] (REFERENCE.md)."""


@dataclass(frozen=True)
class PlantOptions:
    """How the simulated plant deviates from the controller's model.

    Attributes:
        name: label in summaries and reports.
        noise_std: Gaussian noise on every measured q and v [m | rad, m/s | rad/s].
        delay_steps: whole control periods between measuring and actuating (0.1 s for HTMPC, 0.02 s for
            HTIDKC: each controller's own period).
    """

    name: str
    noise_std: float = 0.0
    delay_steps: int = 0

    def sim_config(self, duration: float, control_period: float, seed: int) -> SimConfig:
        """A traced closed-loop configuration at ``control_period`` [s] for ``duration`` [s]."""
        return SimConfig(duration=duration, control_period=control_period, command_period=COMMAND_PERIOD,
                         noise_std=self.noise_std, delay_steps=self.delay_steps, seed=seed, trace=True)

    def describe(self) -> str:
        if self.noise_std == 0 and self.delay_steps == 0:
            return "exact model, no noise, no delay"
        return (f"measurement noise std {self.noise_std:g} on q and v, actuation delayed by {self.delay_steps} "
                "control period(s)")


IDEAL = PlantOptions("ideal")
REALISTIC = PlantOptions("realistic", noise_std=1e-3, delay_steps=1)
"""1 mm / 1 mrad (and 1 mm/s) measurement noise, about a motion-capture system's, and one period of delay."""
PLANTS = {p.name: p for p in (IDEAL, REALISTIC)}


def plants_named(choice: str) -> list[PlantOptions]:
    """``"ideal"``, ``"realistic"`` or ``"both"`` as a list of options."""
    if choice == "both":
        return [IDEAL, REALISTIC]
    if choice not in PLANTS:
        raise ConfigError(f"plant {choice!r} unknown; choose one of {sorted(PLANTS)} or 'both'")
    return [PLANTS[choice]]
