"""Closed-loop simulation in process: exact double-integrator plant, HTMPC at 10 Hz, 100 Hz commands.

Between control steps a 100 Hz loop integrates the planned accelerations into velocity commands; the
plant follows each command with a constant acceleration over the command period, which is exact for
the double integrator. Options for realism: Gaussian measurement noise and a delay of whole control
periods between measurement and actuation.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.model import RobotModel
from htmpc.params import NQ, NX
from htmpc.plan import Plan
from htmpc.references import ConstantReference, square_wave
from htmpc.tasks import BasePositionTask, EEPositionTask, TrackingTask

log = logging.getLogger(__name__)

TABLE_I_PEAK = np.array([0.5278, -1.9324])
"""Base peak of the paper's Table I square-wave case [m] (out of reach with the EE held)."""


@dataclass(frozen=True)
class SimConfig:
    """Closed-loop settings.

    Attributes:
        duration: simulated time [s].
        control_period: time between controller steps [s] (paper: 0.1).
        command_period: time between velocity commands [s] (paper: 0.01).
        noise_std: standard deviation of the measurement noise on q and v [m | rad, per s].
        delay_steps: control periods between measuring the state and applying the plan from it.
        seed: random seed of the noise.
        yaw_wrap: if set, whenever the base yaw exceeds it in magnitude [rad] the plant's yaw is shifted by
            2π toward zero at the next control step (the same physical pose, as a motion-capture system
            reports it); without it a base that keeps turning one way runs into the ±2π yaw bound.
        trace: also record the true positions q after every command period (``SimResult.trace_t``,
            ``trace_q``), so that runs at different control rates compare on one time grid.
    """

    duration: float = 16.0
    control_period: float = 0.1
    command_period: float = 0.01
    noise_std: float = 0.0
    delay_steps: int = 0
    seed: int = 0
    yaw_wrap: float | None = None
    trace: bool = False

    def __post_init__(self) -> None:
        if not (self.duration > 0 and self.control_period > 0 and self.command_period > 0):
            raise ConfigError("SimConfig: duration and periods must be > 0 s")
        ratio = self.control_period / self.command_period
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError("SimConfig: control_period must be a whole multiple of command_period")
        if self.noise_std < 0 or self.delay_steps < 0:
            raise ConfigError("SimConfig: noise_std and delay_steps must be >= 0")


@dataclass
class SimResult:
    """Time series of a closed-loop run, one row per control step."""

    task_names: list[str]
    t: np.ndarray
    x: np.ndarray
    """True state at each control step (steps, 18)."""
    errors: np.ndarray
    """Tracking error |f(q) - r(t)| of each task at each step (steps, tasks) [m]."""
    solve_time: np.ndarray
    """Controller wall time per step (steps, 4): linearise, QP, line search, total [s]."""
    fallbacks: list[str | None] = field(default_factory=list)
    statuses: list[Any] = field(default_factory=list)
    """The controller's status of every step (its own status type)."""
    trace_t: np.ndarray | None = None
    """With ``SimConfig.trace``: times of the trace, 0 and every command period [s]."""
    trace_q: np.ndarray | None = None
    """With ``SimConfig.trace``: true positions q at ``trace_t`` (samples, 9)."""

    def summary(self) -> dict:
        ms = self.solve_time * 1e3
        out: dict = {"duration_s": float(self.t[-1] - self.t[0]) if len(self.t) else 0.0, "steps": len(self.t)}
        for i, name in enumerate(self.task_names):
            e = self.errors[:, i]
            out[f"{name}_error_mm"] = {"mean": 1e3 * float(np.mean(e)), "std": 1e3 * float(np.std(e)),
                                       "max": 1e3 * float(np.max(e)), "final": 1e3 * float(e[-1])}
        out["solve_time_ms"] = {
            phase: {"median": float(np.median(ms[:, j])), "p99": float(np.percentile(ms[:, j], 99))}
            for j, phase in enumerate(("linearise", "qp", "line_search", "total"))
        }
        out["fallbacks"] = sum(f is not None for f in self.fallbacks)
        return out


class Trace:
    """Collects the true positions q after every command period (see ``SimConfig.trace``)."""

    def __init__(self, enabled: bool, x0: np.ndarray) -> None:
        self.enabled = enabled
        self.t: list[float] = [0.0]
        self.q: list[np.ndarray] = [np.asarray(x0, dtype=float)[:NQ].copy()]

    def record(self, t: float, x: np.ndarray) -> None:
        """Record the state ``x`` (18) at time ``t`` [s] (no-op when disabled)."""
        if self.enabled:
            self.t.append(t)
            self.q.append(x[:NQ].copy())

    def arrays(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(trace_t, trace_q), or (None, None) when disabled."""
        return (np.array(self.t), np.array(self.q)) if self.enabled else (None, None)


class DoubleIntegratorPlant:
    """Exact double integrator following velocity commands with constant acceleration per period."""

    def __init__(self, x0: np.ndarray) -> None:
        self.x = np.asarray(x0, dtype=float).copy()

    def apply(self, v_cmd: np.ndarray, period: float) -> None:
        q, v = self.x[:NQ], self.x[NQ:]
        self.x = np.concatenate([q + 0.5 * period * (v + v_cmd), v_cmd])

    def wrap_yaw(self, limit: float | None) -> None:
        """Shift the yaw by 2π toward zero if |yaw| > ``limit`` [rad] (None: never)."""
        if limit is not None and abs(self.x[2]) > limit:
            self.x[2] -= np.sign(self.x[2]) * 2 * np.pi


class HasRobot(Protocol):
    """Any controller of this project: it exposes its robot model."""

    robot: RobotModel


def task_error(controller: HasRobot, task: TrackingTask, q: np.ndarray, t: float) -> float:
    point = q[task.coordinates] if task.coordinates is not None else controller.robot.ee_position(q)
    return float(np.linalg.norm(point - task.reference.at(t)))


def simulate(
    controller: HTMPC,
    tasks: Sequence[TrackingTask] | Callable[[float, np.ndarray], Sequence[TrackingTask]],
    x0: np.ndarray,
    config: SimConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    until: Callable[[], bool] | None = None,
) -> SimResult:
    """Run the closed loop from ``x0`` (18) with a fixed task window or a function (t, x) -> window.

    ``until``, if given, is asked after every control step; the run ends early once it returns True.
    """
    cfg = config or SimConfig()
    rng = np.random.default_rng(cfg.seed)
    plant = DoubleIntegratorPlant(x0)
    n_steps = int(round(cfg.duration / cfg.control_period))
    n_sub = int(round(cfg.control_period / cfg.command_period))
    limits = controller.config.limits
    window_of = tasks if callable(tasks) else (lambda _t, _x: tasks)
    first_window = list(window_of(0.0, plant.x))
    names = [t.name for t in first_window]
    ts, xs, errs, times, fallbacks, statuses = [], [], [], [], [], []
    pending: list[Plan] = []
    active: Plan | None = None
    trace = Trace(cfg.trace, plant.x)
    for step in range(n_steps):
        t = step * cfg.control_period
        plant.wrap_yaw(cfg.yaw_wrap)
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
        pending.append(result.plan)
        if len(pending) > cfg.delay_steps:
            active = pending.pop(0)
        for j in range(n_sub):
            tj = t + (j + 1) * cfg.command_period
            v_cmd = active.velocity_command(tj, limits) if active is not None else np.zeros(NQ)
            plant.apply(v_cmd, cfg.command_period)
            trace.record(tj, plant.x)
        if progress is not None:
            progress(step + 1, n_steps)
        if until is not None and until():
            break
    return SimResult(names, np.array(ts), np.array(xs), _pad_rows(errs), np.array(times), fallbacks, statuses,
                     *trace.arrays())


def _pad_rows(rows: list[list[float]]) -> np.ndarray:
    """Rows of per-task errors as one (steps, max tasks) array, NaN where a window had fewer tasks."""
    width = max((len(r) for r in rows), default=0)
    return np.array([list(r) + [np.nan] * (width - len(r)) for r in rows], dtype=float).reshape(len(rows), width)


def square_wave_tasks(controller: HasRobot, peak: np.ndarray = TABLE_I_PEAK, switch_time: float = 8.0,
                      preview: bool = True) -> list[TrackingTask]:
    """The paper's square-wave test: EE holds its home position (level 1), base tracks the wave."""
    ee_home = controller.robot.ee_position(controller.robot.q_home)
    return [
        EEPositionTask(ConstantReference(ee_home), name="ee"),
        BasePositionTask(square_wave(np.asarray(peak, dtype=float), np.zeros(2), switch_time), preview=preview,
                         name="base"),
    ]


def home_state(controller: HasRobot) -> np.ndarray:
    return np.concatenate([controller.robot.q_home, np.zeros(NQ)])
