"""Delivery to three people, four rounds (paper Sec. VI-D, Fig. 11): HT-Arch vs ST-Arch execution time.

Both architectures get the planner's task sequences for the same EE targets (REFERENCE.md, "Delivery
tasks"; :mod:`planner.scenarios`) and the same HTMPC with the demo's 0.5 m/s base speed bound. HT-Arch
shows the controller two tasks at a time (base line toward the next person while the EE serves);
ST-Arch one at a time with the arm and base decoupled (:mod:`experiments.mission_run`).
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from experiments import figures
from experiments.mission_run import MissionRun, run_mission
from experiments.options import ExperimentOptions, Progress
from experiments.square_wave_run import TUNED_EE_WEIGHTS
from htmpc.config import HTMPCConfig
from htmpc.controller import HTMPC
from htmpc.paramsets import available_params, load_params
from planner import HierarchicalTaskArchitecture, SingleTaskArchitecture
from planner.scenarios import DELIVERY_CHAIRS, DELIVERY_EE_TARGETS, delivery_headings, delivery_waypoints

log = logging.getLogger(__name__)

NAME = "delivery"
ROUNDS = 4
DEMO_BASE_SPEED = 0.5
"""Base speed bound of the delivery demo [m/s]."""
TIME_LIMIT = 600.0
"""A mission not finished after this long is reported as unfinished [s]."""
PAPER_SPEEDUP = 2.3
"""ST-Arch time / HT-Arch time in the paper."""


def delivery_controller(config: HTMPCConfig | None = None) -> HTMPC:
    """HTMPC of ``config`` (default: the authors' published set) with the demo's base speed bound, prepared for
    both architectures' windows."""
    base = config or HTMPCConfig()
    controller = HTMPC(replace(base, limits=base.limits.with_base_speed(DEMO_BASE_SPEED)))
    for kinds in (("base", "ee"), ("ee", "base"), ("ee",), ("base_pose",), ("base_pose", "ee")):
        controller.prepare(kinds)
    return controller


def _mission_summary(run: MissionRun) -> dict:
    ee_times = [t for name, t in run.completions if name.startswith("ee_")]
    return {"finished": run.finished_at is not None, "time_s": run.finished_at,
            "tasks_completed": len(run.completions), "ee_completion_times_s": ee_times,
            "fallbacks": int(sum(f is not None for f in run.result.fallbacks)),
            "solve_time_ms_median": float(np.median(1e3 * run.result.solve_time[:, 3]))}


def run(options: ExperimentOptions, progress: Progress | None = None) -> dict:
    """Both architectures on the delivery mission (ideal plant) with the experiment's parameter set, and
    again with every other shipped set (``by_params``: times and speed-ups)."""
    others = [name for name in available_params() if name != options.param_set.name]
    total = (1 + len(others)) * 4
    done = [0]

    def step() -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    summary = _run_set(options, options.config(), step, figures_too=True)
    summary["params"] = options.param_set.name
    summary["by_params"] = {}
    for name in others:
        other = _run_set(options, load_params(name).config(), step, figures_too=False)
        summary["by_params"][name] = {k: other[k] for k in ("architectures", "speedup", "speedup_tuned")}
    return summary


def _run_set(options: ExperimentOptions, config: HTMPCConfig, step, figures_too: bool) -> dict:
    out = options.folder(NAME)
    controller = delivery_controller(config)
    waypoints = delivery_waypoints(ROUNDS)
    missions = {
        "HT-Arch": (HierarchicalTaskArchitecture().mission(waypoints), False),
        "ST-Arch": (SingleTaskArchitecture().mission(waypoints, delivery_headings(ROUNDS)), True),
    }
    variants = [(name, mission, decoupled, weights, label)
                for weights, label in ((None, ""), (TUNED_EE_WEIGHTS, " EEW10"))
                for name, (mission, decoupled) in missions.items()]
    runs: dict[str, MissionRun] = {}
    for name, mission, decoupled, weights, label in variants:
        runs[name + label] = run_mission(controller, mission, decoupled, TIME_LIMIT, weights)
        log.info("delivery %s%s (%s): %s s", name, label, config.params_name, runs[name + label].finished_at)
        step()

    def speedup(label: str) -> float | None:
        ht, st = runs["HT-Arch" + label].finished_at, runs["ST-Arch" + label].finished_at
        return st / ht if ht and st else None

    return {
        "rounds": ROUNDS, "base_speed_m_s": DEMO_BASE_SPEED, "time_limit_s": TIME_LIMIT,
        "paper_speedup": PAPER_SPEEDUP, "tuned_ee_weights": list(TUNED_EE_WEIGHTS),
        "architectures": {name: _mission_summary(r) for name, r in runs.items()},
        "speedup": speedup(""), "speedup_tuned": speedup(" EEW10"),
        "figures": ([_paths({k: v for k, v in runs.items() if "EEW10" not in k}, out / "delivery_paths.png")]
                    if figures_too else []),
    }


def _paths(runs: dict[str, MissionRun], path) -> str:
    fig, axes = figures.new(1, len(runs), size=(12, 5.5))
    for ax, (name, r) in zip(axes, runs.items(), strict=True):
        q = r.result.x[:, :9]
        ax.plot(q[:, 0], q[:, 1], label="base path")
        ax.scatter(*np.array(DELIVERY_CHAIRS).T, marker="s", color="gray", label="chairs")
        ax.scatter(*np.array(DELIVERY_EE_TARGETS)[:, :2].T, marker="*", s=150, color="gold", label="EE targets")
        time = f"{r.finished_at:.1f} s" if r.finished_at is not None else "unfinished"
        ax.set_title(f"{name}: {time}")
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower left", fontsize=8)
    fig.suptitle(f"Delivery, {ROUNDS} rounds: base paths")
    return figures.save(fig, path)
