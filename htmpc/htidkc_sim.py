"""HTIDKC in the closed loop: joint-velocity control at 50 Hz on an ideal velocity plant.

The adapter of :class:`htmpc.htidkc.HTIDKC` to the shared loop :func:`htmpc.sim.closed_loop`, with the same
settings (:class:`htmpc.sim.SimConfig`) and results (:class:`htmpc.sim.SimResult`) as HTMPC's, so runs of
both controllers are compared sample by sample. The plant integrates each commanded velocity exactly over
every physics period (q += period q̇, the paper's "joint velocity control", physics at 0.01 s); the
controller runs every ``control_period`` (its ``dt``, 0.02 s) on a measurement with optional noise and a
delay of whole control periods.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

import numpy as np

from htmpc.errors import ConfigError
from htmpc.htidkc import HTIDKC
from htmpc.model import RobotModel
from htmpc.params import NQ
from htmpc.sim import LoopPlant, LoopStep, SimConfig, SimResult, closed_loop
from htmpc.tasks import TrackingTask

log = logging.getLogger(__name__)


class VelocityPlant:
    """State x = [q, v] (18); a velocity command is followed exactly: q += period q̇_cmd, v = q̇_cmd."""

    def __init__(self, x0: np.ndarray) -> None:
        self.x = np.asarray(x0, dtype=float).copy()

    def apply(self, v_cmd: np.ndarray, period: float) -> None:
        """Hold ``v_cmd`` [m/s | rad/s] for ``period`` [s]."""
        self.x = np.concatenate([self.x[:NQ] + period * v_cmd, v_cmd])


class HTIDKCLoop:
    """HTIDKC in the closed loop: each step's velocity command is held over the control period on a
    :class:`VelocityPlant`. ``SimResult.solve_time`` holds per step [kinematics, QPs, 0, total] [s] (the
    third column is HTMPC's line search)."""

    def __init__(self, controller: HTIDKC) -> None:
        self.controller = controller

    @property
    def robot(self) -> RobotModel:
        return self.controller.robot

    def check(self, config: SimConfig) -> None:
        """The loop must run at the controller's ``dt``."""
        if abs(config.control_period - self.controller.config.dt) > 1e-12:
            raise ConfigError(f"HTIDKC closed loop: control_period {config.control_period} s differs from the "
                              f"controller's dt {self.controller.config.dt} s")

    def plant(self, x0: np.ndarray) -> LoopPlant:
        return VelocityPlant(x0)

    def step(self, t: float, x: np.ndarray, tasks: Sequence[TrackingTask]) -> LoopStep:
        result = self.controller.step(t, x, tasks)
        command = result.command
        return LoopStep(result.status, lambda _tj: command)


def default_sim_config(controller: HTIDKC, duration: float = 16.0) -> SimConfig:
    """The paper's HTIDKC simulation: control at the controller's rate, physics at 0.01 s."""
    return SimConfig(duration=duration, control_period=controller.config.dt, command_period=0.01)


def simulate_htidkc(
    controller: HTIDKC,
    tasks: Sequence[TrackingTask] | Callable[[float, np.ndarray], Sequence[TrackingTask]],
    x0: np.ndarray,
    config: SimConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    until: Callable[[], bool] | None = None,
) -> SimResult:
    """HTIDKC in the closed loop (:func:`htmpc.sim.closed_loop` with :class:`HTIDKCLoop`) from ``x0`` (18);
    ``config`` defaults to :func:`default_sim_config`, and its ``control_period`` must equal the
    controller's ``dt``."""
    return closed_loop(HTIDKCLoop(controller), tasks, x0, config or default_sim_config(controller), progress, until)
