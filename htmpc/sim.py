"""Closed-loop simulation in process: one loop (:func:`closed_loop`) for every controller.

A controller enters the loop through a small adapter (:class:`LoopController`): given t and the measured
state it returns the velocity commands of the next period, and it names the plant its commands drive.
The plant, measurement noise, actuation delay, traces and results are shared, so runs of different
controllers compare sample by sample.

HTMPC (:class:`HTMPCLoop`, :func:`simulate`) runs at 10 Hz: between control steps a 100 Hz loop
integrates the planned accelerations into velocity commands, and the plant follows each command with a
constant acceleration over the command period, which is exact for the double integrator. HTIDKC is in
:mod:`htmpc.htidkc_sim`. Options for realism: Gaussian measurement noise and a delay of whole control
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
from htmpc.references import ConstantReference, square_wave
from htmpc.sqp import Timings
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


class LoopPlant(Protocol):
    """A simulated robot: state x = [q, v] (18) [m, rad, m/s, rad/s], driven by velocity commands."""

    x: np.ndarray

    def apply(self, v_cmd: np.ndarray, period: float) -> None:
        """Follow the velocity command ``v_cmd`` (9) [m/s | rad/s] for ``period`` [s]."""


class DoubleIntegratorPlant:
    """Exact double integrator following velocity commands with constant acceleration per period."""

    def __init__(self, x0: np.ndarray) -> None:
        self.x = np.asarray(x0, dtype=float).copy()

    def apply(self, v_cmd: np.ndarray, period: float) -> None:
        q, v = self.x[:NQ], self.x[NQ:]
        self.x = np.concatenate([q + 0.5 * period * (v + v_cmd), v_cmd])


def wrap_yaw(plant: LoopPlant, limit: float | None) -> None:
    """Shift the plant's yaw by 2π toward zero if |yaw| > ``limit`` [rad] (None: never)."""
    if limit is not None and abs(plant.x[2]) > limit:
        plant.x[2] -= np.sign(plant.x[2]) * 2 * np.pi


class HasRobot(Protocol):
    """Any controller of this project: it exposes its robot model."""

    robot: RobotModel


class LoopStatus(Protocol):
    """What the closed loop records of a controller's step status."""

    @property
    def timings(self) -> Timings: ...

    @property
    def fallback(self) -> str | None: ...


@dataclass(frozen=True)
class LoopStep:
    """One control step as the closed loop sees it.

    Attributes:
        status: the controller's own status of the step (recorded in ``SimResult.statuses``).
        command: the velocity command (9) [m/s | rad/s] to apply at each command instant t [s] of the
            control period(s) until the next step's output takes over.
    """

    status: LoopStatus
    command: Callable[[float], np.ndarray]


class LoopController(Protocol):
    """A controller adapted to the closed loop: given t and the measured state, the commands of the next
    period; it also names the plant its commands drive (its actuation model)."""

    @property
    def robot(self) -> RobotModel: ...

    def check(self, config: SimConfig) -> None:
        """Raise :class:`ConfigError` if the controller cannot run with ``config``."""

    def plant(self, x0: np.ndarray) -> LoopPlant:
        """The simulated plant started at ``x0`` (18)."""

    def step(self, t: float, x: np.ndarray, tasks: Sequence[TrackingTask]) -> LoopStep:
        """One control step at ``t`` [s] on the measured state ``x`` (18)."""


class HTMPCLoop:
    """HTMPC in the closed loop: each plan is followed by velocity commands integrated from its
    accelerations (``Plan.velocity_command``, as the node sends them), on an exact double integrator."""

    def __init__(self, controller: HTMPC) -> None:
        self.controller = controller

    @property
    def robot(self) -> RobotModel:
        return self.controller.robot

    def check(self, config: SimConfig) -> None:
        pass

    def plant(self, x0: np.ndarray) -> LoopPlant:
        return DoubleIntegratorPlant(x0)

    def step(self, t: float, x: np.ndarray, tasks: Sequence[TrackingTask]) -> LoopStep:
        result = self.controller.step(t, x, tasks)
        plan, limits = result.plan, self.controller.config.limits
        return LoopStep(result.status, lambda tj: plan.velocity_command(tj, limits))


def closed_loop(
    controller: LoopController,
    tasks: Sequence[TrackingTask] | Callable[[float, np.ndarray], Sequence[TrackingTask]],
    x0: np.ndarray,
    config: SimConfig,
    progress: Callable[[int, int], None] | None = None,
    until: Callable[[], bool] | None = None,
) -> SimResult:
    """The closed loop of any controller from ``x0`` (18) with a fixed task window or a function
    (t, x) -> window.

    Every ``control_period`` the window is taken, the state measured (with noise) and the controller
    stepped; its commands act ``delay_steps`` periods later (zero velocity before the first), one per
    ``command_period``. ``until``, if given, is asked after every control step; the run ends early once
    it returns True.
    """
    cfg = config
    controller.check(cfg)
    rng = np.random.default_rng(cfg.seed)
    plant = controller.plant(x0)
    n_steps = int(round(cfg.duration / cfg.control_period))
    n_sub = int(round(cfg.control_period / cfg.command_period))
    window_of = tasks if callable(tasks) else (lambda _t, _x: tasks)
    names = [task.name for task in window_of(0.0, plant.x)]
    ts, xs, errs, times, fallbacks, statuses = [], [], [], [], [], []
    pending: list[Callable[[float], np.ndarray]] = []
    command: Callable[[float], np.ndarray] = _no_motion
    trace = Trace(cfg.trace, plant.x)
    for step in range(n_steps):
        t = step * cfg.control_period
        wrap_yaw(plant, cfg.yaw_wrap)
        window = list(window_of(t, plant.x))
        measured = plant.x + (rng.normal(0.0, cfg.noise_std, NX) if cfg.noise_std > 0 else 0.0)
        result = controller.step(t, measured, window)
        ts.append(t)
        xs.append(plant.x.copy())
        errs.append([task.error(controller.robot, plant.x[:NQ], t) for task in window])
        tm = result.status.timings
        times.append([tm.linearise, tm.qp, tm.line_search, tm.total])
        fallbacks.append(result.status.fallback)
        statuses.append(result.status)
        pending.append(result.command)
        if len(pending) > cfg.delay_steps:
            command = pending.pop(0)
        for j in range(n_sub):
            tj = t + (j + 1) * cfg.command_period
            plant.apply(command(tj), cfg.command_period)
            trace.record(tj, plant.x)
        if progress is not None:
            progress(step + 1, n_steps)
        if until is not None and until():
            break
    return SimResult(names, np.array(ts), np.array(xs), _pad_rows(errs), np.array(times), fallbacks, statuses,
                     *trace.arrays())


def _no_motion(_t: float) -> np.ndarray:
    """The command before the first (delayed) one: stand still."""
    return np.zeros(NQ)


def simulate(
    controller: HTMPC,
    tasks: Sequence[TrackingTask] | Callable[[float, np.ndarray], Sequence[TrackingTask]],
    x0: np.ndarray,
    config: SimConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
    until: Callable[[], bool] | None = None,
) -> SimResult:
    """HTMPC in the closed loop (:func:`closed_loop` with :class:`HTMPCLoop`); ``config`` defaults to
    the paper's 10 Hz control, 100 Hz commands, 16 s."""
    return closed_loop(HTMPCLoop(controller), tasks, x0, config or SimConfig(), progress, until)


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
