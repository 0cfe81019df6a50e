"""One square-wave test (EE holds its home position, the base tracks a square wave) run by one method.

Every run is traced at the 0.01 s command period and its errors are evaluated on that common grid, so
HTMPC (10 Hz, 100 Hz command interpolation) and HTIDKC (50 Hz) are compared sample by sample.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from experiments.metrics import NormalisedError, normalised_base_error
from experiments.plant import COMMAND_PERIOD, AuthorsHTMPCLoop, PlantOptions
from htmpc.controller import HTMPC
from htmpc.errors import ConfigError
from htmpc.htidkc import HTIDKC
from htmpc.htidkc_sim import simulate_htidkc
from htmpc.model import RobotModel
from htmpc.sim import SimResult, closed_loop, home_state, simulate, square_wave_tasks
from htmpc.tasks import TrackingTask

Method = Literal["HTMPC", "HTMPC_WPT", "HTIDKC", "HTMPC_EEW10"]
METHODS: tuple[Method, ...] = ("HTMPC", "HTIDKC", "HTMPC_WPT", "HTMPC_EEW10")
"""HTMPC_EEW10 is HTMPC with the EE weights x10 (Q 10, P 100): our own method tuned by the paper's protocol so
that its EE error is close to HTIDKC's; the library defaults are unchanged."""
TUNED_EE_WEIGHTS = (10.0, 100.0)
"""(Q, P) of the EE task of HTMPC_EEW10 [1/m²]."""


@dataclass(frozen=True)
class SquareWaveCase:
    """A square-wave test: base peak (x, y) [m] for the first half of ``duration`` [s], home after."""

    peak: tuple[float, float]
    duration: float = 16.0

    def __post_init__(self) -> None:
        if not self.duration >= 4 * COMMAND_PERIOD:
            raise ConfigError(f"SquareWaveCase.duration must be >= {4 * COMMAND_PERIOD} s, got {self.duration}")
        object.__setattr__(self, "peak", (float(self.peak[0]), float(self.peak[1])))

    @property
    def switch_time(self) -> float:
        """When the base reference steps from the peak to home [s]."""
        return self.duration / 2


@dataclass(frozen=True)
class SquareWaveRun:
    """Errors of one run on the common grid.

    Attributes:
        method: method label.
        plant: plant option label.
        case: the test.
        t: grid times [s].
        base_error, ee_error: |base - r_base| and |ee - r_ee| at ``t`` [m].
        metric: the normalised base error (Part 1 / Part 2).
        solve_time_ms: controller wall time per control step [ms].
        fallbacks: control steps served by a fallback.
    """

    method: str
    plant: str
    case: SquareWaveCase
    t: np.ndarray
    base_error: np.ndarray
    ee_error: np.ndarray
    metric: NormalisedError
    solve_time_ms: np.ndarray
    fallbacks: int

    def summary(self) -> dict:
        """JSON-ready numbers of the run."""
        n = self.metric.split
        return {
            "method": self.method, "plant": self.plant, "peak": list(self.case.peak),
            "part1": self.metric.part1, "part2": self.metric.part2,
            "ee_error_mm": {"mean": 1e3 * float(np.mean(self.ee_error)), "std": 1e3 * float(np.std(self.ee_error)),
                            "max": 1e3 * float(np.max(self.ee_error))},
            "base_error_at_switch_m": float(self.base_error[n]), "base_error_final_m": float(self.base_error[-1]),
            "solve_time_ms_median": float(np.median(self.solve_time_ms)), "fallbacks": self.fallbacks,
        }


def grid_errors(result: SimResult, tasks: list[TrackingTask], robot: RobotModel) -> tuple[np.ndarray, ...]:
    """(t, base_error, ee_error, base_reference) on the 0.01 s grid of a traced square-wave run."""
    if result.trace_t is None or result.trace_q is None:
        raise ConfigError("grid_errors: the run was not traced (SimConfig.trace)")
    index = np.rint(result.trace_t / COMMAND_PERIOD).astype(int)
    if np.any(np.diff(index) != 1):
        raise ConfigError("grid_errors: the trace is not on the 0.01 s grid")
    t = index * COMMAND_PERIOD
    q = result.trace_q
    ee_task, base_task = tasks
    base_ref = base_task.reference.sample(t)
    base_error = np.linalg.norm(q[:, 0:2] - base_ref, axis=1)
    ee = np.array([robot.ee_position(qi) for qi in q])
    ee_error = np.linalg.norm(ee - ee_task.reference.sample(t), axis=1)
    return t, base_error, ee_error, base_ref


def _finish(method: str, plant: PlantOptions, case: SquareWaveCase, result: SimResult, tasks: list[TrackingTask],
            robot: RobotModel) -> SquareWaveRun:
    t, base_error, ee_error, base_ref = grid_errors(result, tasks, robot)
    metric = normalised_base_error(t, base_error, base_ref)
    fallbacks = sum(f is not None for f in result.fallbacks)
    return SquareWaveRun(method, plant.name, case, t, base_error, ee_error, metric, 1e3 * result.solve_time[:, 3],
                         fallbacks)


def run_htmpc(controller: HTMPC, case: SquareWaveCase, plant: PlantOptions, seed: int, preview: bool = True,
              ee_weights: tuple[float, float] | None = None, label: str | None = None) -> SquareWaveRun:
    """HTMPC (``preview``) or HTMPC_WPT (no preview) on ``case``.

    ``ee_weights`` = (Q, P) of the EE task [1/m²] replaces the default (1, 10) (sensitivity study only).
    """
    tasks = square_wave_tasks(controller, np.array(case.peak), case.switch_time, preview=preview)
    if ee_weights is not None:
        tasks[0] = replace(tasks[0], stage_weight=ee_weights[0], terminal_weight=ee_weights[1])
    controller.reset()
    cfg = plant.sim_config(case.duration, controller.config.dt, seed)
    if plant.authors_loop:
        result = closed_loop(AuthorsHTMPCLoop(controller, plant.solve_delay_s), tasks, home_state(controller), cfg)
    else:
        result = simulate(controller, tasks, home_state(controller), cfg)
    method = label or ("HTMPC" if preview else "HTMPC_WPT")
    return _finish(method, plant, case, result, tasks, controller.robot)


def run_htidkc(controller: HTIDKC, case: SquareWaveCase, plant: PlantOptions, seed: int) -> SquareWaveRun:
    """The HTIDKC baseline at its own rate (50 Hz) on ``case``."""
    tasks = square_wave_tasks(controller, np.array(case.peak), case.switch_time)
    controller.reset()
    cfg = plant.sim_config(case.duration, controller.config.dt, seed)
    result = simulate_htidkc(controller, tasks, home_state(controller), cfg)
    return _finish("HTIDKC", plant, case, result, tasks, controller.robot)


def run_method(method: Method, htmpc: HTMPC, htidkc: HTIDKC, case: SquareWaveCase, plant: PlantOptions,
               seed: int) -> SquareWaveRun:
    """Dispatch one of :data:`METHODS`."""
    if method == "HTIDKC":
        return run_htidkc(htidkc, case, plant, seed)
    if method in ("HTMPC", "HTMPC_WPT"):
        return run_htmpc(htmpc, case, plant, seed, preview=method == "HTMPC")
    if method == "HTMPC_EEW10":
        return run_htmpc(htmpc, case, plant, seed, ee_weights=TUNED_EE_WEIGHTS, label=method)
    raise ConfigError(f"method {method!r} unknown; known methods: {list(METHODS)}")
