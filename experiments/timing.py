"""Compute time per control step of HTMPC, STMPC and HTIDKC in closed loop (paper Sec. VI: 63 ms, 17 ms).

HTMPC: the two-level Table I square wave (EE, base). STMPC: one level, the base square wave alone (the
building block of HTMPC, and the single-task architecture's controller). HTIDKC: the three-level cascade
at 50 Hz on the same test. Wall time of the controller call only, on the ideal plant.
"""

from __future__ import annotations

import os
import platform

import numpy as np

from experiments import figures
from experiments.options import ExperimentOptions, Progress
from experiments.plant import IDEAL
from htmpc.controller import HTMPC
from htmpc.htidkc import HTIDKC
from htmpc.htidkc_sim import simulate_htidkc
from htmpc.sim import TABLE_I_PEAK, home_state, simulate, square_wave_tasks

NAME = "timing"
PAPER_MEAN_MS = {"HTMPC": 63.0, "HTIDKC": 17.0}
"""Average compute time on the authors' hardware (Python + CasADi + Gurobi) [ms]."""
PHASES = ("linearise", "qp", "line_search", "total")


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "mean": float(np.mean(ms)),
            "max": float(np.max(ms))}


def run(options: ExperimentOptions, progress: Progress | None = None) -> dict:
    """Time the three controllers over one square-wave run each."""
    out = options.folder(NAME)
    htmpc, htidkc = HTMPC(options.config()), HTIDKC()
    htmpc.prepare(("ee", "base"))
    htmpc.prepare(("base",))
    tasks = square_wave_tasks(htmpc, TABLE_I_PEAK, options.duration / 2)
    results = {}
    results["HTMPC"] = simulate(htmpc, tasks, home_state(htmpc), IDEAL.sim_config(options.duration, 0.1, 0))
    if progress is not None:
        progress(1, 3)
    htmpc.reset()
    results["STMPC"] = simulate(htmpc, tasks[1:], home_state(htmpc), IDEAL.sim_config(options.duration, 0.1, 0))
    if progress is not None:
        progress(2, 3)
    id_tasks = square_wave_tasks(htidkc, TABLE_I_PEAK, options.duration / 2)
    results["HTIDKC"] = simulate_htidkc(htidkc, id_tasks, home_state(htidkc),
                                        IDEAL.sim_config(options.duration, htidkc.config.dt, 0))
    if progress is not None:
        progress(3, 3)
    controllers = {}
    for name, result in results.items():
        ms = 1e3 * result.solve_time
        controllers[name] = {"steps": len(ms), "rate_hz": round(1.0 / float(result.t[1] - result.t[0])),
                             **{phase: _stats(ms[:, j]) for j, phase in enumerate(PHASES)}}
    summary: dict = {
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version()},
        "paper_mean_ms": PAPER_MEAN_MS, "controllers": controllers, "figures": [],
    }
    fig, ax = figures.new(size=(8, 4))
    for name, result in results.items():
        ax.plot(result.t, 1e3 * result.solve_time[:, 3], label=name, lw=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("controller time per step [ms]")
    ax.set_title("Compute time per control step, Table I square wave")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    summary["figures"].append(figures.save(fig, out / "compute_time.png"))
    return summary
