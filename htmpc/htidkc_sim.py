"""Closed-loop simulation of HTIDKC: joint-velocity control at 50 Hz on an ideal velocity plant.

The counterpart of :func:`htmpc.sim.simulate` for a velocity controller, with the same settings
(:class:`htmpc.sim.SimConfig`) and results (:class:`htmpc.sim.SimResult`), so runs of both controllers are
compared sample by sample. The plant integrates each commanded velocity exactly over every physics period
(q += period q̇, the paper's "joint velocity control", physics at 0.01 s); the controller runs every
``control_period`` (its ``dt``, 0.02 s) on a measurement with optional noise and a delay of whole control
periods.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

import numpy as np

from htmpc.errors import ConfigError
from htmpc.htidkc import HTIDKC
from htmpc.params import NQ, NX
from htmpc.sim import SimConfig, SimResult, Trace, task_error
from htmpc.tasks import TrackingTask

log = logging.getLogger(__name__)


class VelocityPlant:
    """State x = [q, v] (18); a velocity command is followed exactly: q += period q̇_cmd, v = q̇_cmd."""

    def __init__(self, x0: np.ndarray) -> None:
        self.x = np.asarray(x0, dtype=float).copy()

    def apply(self, v_cmd: np.ndarray, period: float) -> None:
        """Hold ``v_cmd`` [m/s | rad/s] for ``period`` [s]."""
        self.x = np.concatenate([self.x[:NQ] + period * v_cmd, v_cmd])


def default_sim_config(controller: HTIDKC, duration: float = 16.0) -> SimConfig:
    """The paper's HTIDKC simulation: control at the controller's rate, physics at 0.01 s."""
    return SimConfig(duration=duration, control_period=controller.config.dt, command_period=0.01)


def simulate_htidkc(
    controller: HTIDKC,
    tasks: Sequence[TrackingTask] | Callable[[float, np.ndarray], Sequence[TrackingTask]],
    x0: np.ndarray,
    config: SimConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SimResult:
    """Run the closed loop from ``x0`` (18) with a fixed task window or a function (t, x) -> window.

    ``config.control_period`` must equal the controller's ``dt``. ``SimResult.solve_time`` holds per step
    [kinematics, QPs, 0, total] [s] (the third column is HTMPC's line search).
    """
    cfg = config or default_sim_config(controller)
    if abs(cfg.control_period - controller.config.dt) > 1e-12:
        raise ConfigError(f"simulate_htidkc: control_period {cfg.control_period} s differs from the "
                          f"controller's dt {controller.config.dt} s")
    rng = np.random.default_rng(cfg.seed)
    plant = VelocityPlant(x0)
    n_steps = int(round(cfg.duration / cfg.control_period))
    n_sub = int(round(cfg.control_period / cfg.command_period))
    window_of = tasks if callable(tasks) else (lambda _t, _x: tasks)
    names = [task.name for task in window_of(0.0, plant.x)]
    ts, xs, errs, times, fallbacks, statuses = [], [], [], [], [], []
    pending: list[np.ndarray] = []
    command = np.zeros(NQ)  # as htmpc.sim: no motion is commanded before the first (delayed) command
    trace = Trace(cfg.trace, plant.x)
    for step in range(n_steps):
        t = step * cfg.control_period
        window = list(window_of(t, plant.x))
        measured = plant.x + (rng.normal(0.0, cfg.noise_std, NX) if cfg.noise_std > 0 else 0.0)
        result = controller.step(t, measured, window)
        ts.append(t)
        xs.append(plant.x.copy())
        errs.append([task_error(controller, task, plant.x[:NQ], t) for task in window])
        tm = result.status.timings
        times.append([tm.linearise, tm.qp, tm.line_search, tm.total])
        fallbacks.append(result.status.fallback)
        statuses.append(result.status)
        pending.append(result.command)
        if len(pending) > cfg.delay_steps:
            command = pending.pop(0)
        for j in range(n_sub):
            plant.apply(command, cfg.command_period)
            trace.record(t + (j + 1) * cfg.command_period, plant.x)
        if progress is not None:
            progress(step + 1, n_steps)
    return SimResult(names, np.array(ts), np.array(xs), np.array(errs), np.array(times), fallbacks, statuses,
                     *trace.arrays())
