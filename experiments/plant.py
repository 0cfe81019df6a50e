"""Plant options of the experiments: ideal, realistic (noise and a one-period delay), or the authors' loop.

``authors`` models the authors' simulation loop (REFERENCE.md, "Random square-wave tests": ROS in sim time,
PyBullet): a plan is stamped at the start of its solve and applied only when the solve returns, after its
measured solve time (or a fixed one, ``solve_delay_s``) the previous plan still runs; a 100 Hz timer
integrates the planned accelerations open loop into velocity commands (v_cmd += u dt, not reset when a new
plan arrives); the plant is velocity controlled at 0.01 s (q += dt v_cmd, v = v_cmd, as PyBullet's
VELOCITY_CONTROL). HTIDKC already sends velocities to a velocity plant and runs the same in every option
but ``realistic``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.htidkc_sim import VelocityPlant
from htmpc.model import RobotModel
from htmpc.params import NQ
from htmpc.plan import Plan
from htmpc.sim import LoopPlant, LoopStep, SimConfig
from htmpc.tasks import TrackingTask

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
        authors_loop: HTMPC runs in the model of the authors' loop (:class:`AuthorsHTMPCLoop`).
        solve_delay_s: with ``authors_loop``, a fixed time from measuring to applying the plan [s]; None uses
            each step's measured solve time.
    """

    name: str
    noise_std: float = 0.0
    delay_steps: int = 0
    authors_loop: bool = False
    solve_delay_s: float | None = None

    def __post_init__(self) -> None:
        if self.solve_delay_s is not None and not 0.0 <= self.solve_delay_s < 0.1:
            raise ConfigError(f"solve_delay_s must be in [0, 0.1) s (one control period), got {self.solve_delay_s}")

    def sim_config(self, duration: float, control_period: float, seed: int) -> SimConfig:
        """A traced closed-loop configuration at ``control_period`` [s] for ``duration`` [s]."""
        return SimConfig(duration=duration, control_period=control_period, command_period=COMMAND_PERIOD,
                         noise_std=self.noise_std, delay_steps=self.delay_steps, seed=seed, trace=True)

    def describe(self) -> str:
        if self.authors_loop:
            delay = ("each plan applied after its measured solve time" if self.solve_delay_s is None
                     else f"each plan applied {1e3 * self.solve_delay_s:g} ms after its measurement")
            return (f"the authors' loop: {delay}, planned accelerations integrated open loop into velocity "
                    "commands at 100 Hz, velocity-controlled plant at 0.01 s, no noise")
        if self.noise_std == 0 and self.delay_steps == 0:
            return "exact model, no noise, no delay"
        return (f"measurement noise std {self.noise_std:g} on q and v, actuation delayed by {self.delay_steps} "
                "control period(s)")


class AuthorsHTMPCLoop:
    """HTMPC in the authors' loop (see the module): a :class:`htmpc.sim.LoopController`.

    Each step's command function is called once per command instant tj of the control period, in order
    (:func:`htmpc.sim.closed_loop`); it integrates the acceleration of the plan active at the start of the
    interval, tj - period, into the running velocity command.
    """

    def __init__(self, controller: HTMPC, solve_delay_s: float | None = None) -> None:
        self.controller = controller
        self.solve_delay_s = solve_delay_s
        self._plan: Plan | None = None
        self._v_cmd = np.zeros(NQ)

    @property
    def robot(self) -> RobotModel:
        return self.controller.robot

    def check(self, config: SimConfig) -> None:
        if config.delay_steps or config.noise_std:
            raise ConfigError("the authors' loop has its own timing: no delay_steps, no noise")

    def plant(self, x0: np.ndarray) -> LoopPlant:
        self._plan = None
        self._v_cmd = np.asarray(x0, dtype=float)[NQ:].copy()
        return VelocityPlant(x0)

    def step(self, t: float, x: np.ndarray, tasks: Sequence[TrackingTask]) -> LoopStep:
        result = self.controller.step(t, x, tasks)
        new = result.plan
        delay = result.status.timings.total if self.solve_delay_s is None else self.solve_delay_s
        old = self._plan
        limits = self.controller.config.limits
        period = COMMAND_PERIOD

        def command(tj: float) -> np.ndarray:
            start = tj - period
            active = new if (old is None or start >= t + delay - 1e-12) else old
            if active is new:
                self._plan = new
            k = min(max(int(np.floor((start - active.t0) / active.dt + 1e-9)), 0), active.horizon - 1)
            self._v_cmd = np.clip(self._v_cmd + period * active.inputs[k], -limits.v_max, limits.v_max)
            return self._v_cmd.copy()

        if old is None:
            self._plan = new
        return LoopStep(result.status, command)


IDEAL = PlantOptions("ideal")
REALISTIC = PlantOptions("realistic", noise_std=1e-3, delay_steps=1)
"""1 mm / 1 mrad (and 1 mm/s) measurement noise, about a motion-capture system's, and one period of delay."""
AUTHORS = PlantOptions("authors", authors_loop=True)
"""The authors' loop with each plan's measured solve time (ours: a few ms, theirs ~63 ms)."""
PLANTS = {p.name: p for p in (IDEAL, REALISTIC, AUTHORS)}
PLANT_CHOICES = (*PLANTS, "both", "all")


def plants_named(choice: str, solve_delay_s: float | None = None) -> list[PlantOptions]:
    """``"ideal"``, ``"realistic"``, ``"authors"``, ``"both"`` (ideal, realistic) or ``"all"`` as a list;
    ``solve_delay_s`` fixes the authors' loop's solve time [s] (None: measured)."""
    if choice == "both":
        return [IDEAL, REALISTIC]
    if choice not in PLANTS and choice != "all":
        raise ConfigError(f"plant {choice!r} unknown; choose one of {list(PLANT_CHOICES)}")
    authors = AUTHORS if solve_delay_s is None else PlantOptions("authors", authors_loop=True,
                                                                 solve_delay_s=solve_delay_s)
    if choice == "all":
        return [IDEAL, REALISTIC, authors]
    return [authors if choice == "authors" else PLANTS[choice]]
