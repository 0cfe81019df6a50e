"""Architecture base paths for two EE waypoints (paper Fig. 10), EE waypoint 1 at several heights.

HT-Arch (L = 2): [EE1, base line (0, 0) -> (3, 0) at 0.5 m/s, EE2]; HTMPC moves the base on along the
line while the EE serves waypoint 1, and positions the base where EE1 just becomes reachable.
ST-Arch (L = 1, decoupled): [base pose at the intermediate waypoint EE1 + 0.75 n̂ (then stopped), EE1
in the base frame, base pose at (3, 0), EE2 in the base frame]; the heading at each stop points the
arm's home reach direction at the EE target.
"""

from __future__ import annotations

import numpy as np

from experiments import figures
from experiments.delivery import delivery_controller
from experiments.mission_run import MissionRun, run_mission
from experiments.options import ExperimentOptions, Progress
from htmpc.controller import HTMPC
from mm_description.frames import world_to_base
from planner import BaseLine, BasePoseTarget, Completion, EETarget, Mission, passing_waypoint
from planner.scenarios import (
    PATH_TEST_EE1_HEIGHTS,
    PATH_TEST_EE1_XY,
    PATH_TEST_EE2,
    PATH_TEST_LINE_END,
    PATH_TEST_START,
)

NAME = "arch-path"
EE_COMPLETION = Completion(0.05, 0.75)
"""EE tolerance 0.05 m, hold 0.75 s (REFERENCE.md, "Architecture path test")."""
HT_BASE_COMPLETION = Completion(0.8)
ST_BASE_COMPLETION = Completion(0.05, yaw_tolerance=0.05, stop_speed=0.01)
SPEED, YAW_RATE = 0.5, 0.5
"""Base line speed [m/s] and heading rate [rad/s]."""
TIME_LIMIT = 90.0
"""[s]"""


def _reach_heading(controller: HTMPC, base_xy: np.ndarray, target_xy: np.ndarray) -> float:
    """Base yaw [rad] that turns the home EE direction (in the base frame) toward ``target_xy``."""
    home = controller.robot.ee_position(controller.robot.q_home)
    to_target = np.asarray(target_xy) - base_xy
    return float(np.arctan2(to_target[1], to_target[0]) - np.arctan2(home[1], home[0]))


def ht_mission(ee1: tuple[float, float, float]) -> Mission:
    return Mission((EETarget("ee_1", EE_COMPLETION, ee1),
                    BaseLine("base_line", HT_BASE_COMPLETION, PATH_TEST_LINE_END, SPEED, serves="ee_2"),
                    EETarget("ee_2", EE_COMPLETION, PATH_TEST_EE2)), 2, "HT-Arch")


def st_mission(controller: HTMPC, ee1: tuple[float, float, float]) -> tuple[Mission, np.ndarray]:
    """The ST-Arch mission and its intermediate base waypoint (2) [m]."""
    wp = passing_waypoint(np.array(ee1[:2]), np.array(PATH_TEST_START), np.array(PATH_TEST_EE2[:2]))
    end = np.array(PATH_TEST_LINE_END)
    pose1 = np.array([wp[0], wp[1], _reach_heading(controller, wp, np.array(ee1[:2]))])
    pose2 = np.array([end[0], end[1], _reach_heading(controller, end, np.array(PATH_TEST_EE2[:2]))])
    tasks = (
        BasePoseTarget("base_to_ee_1", ST_BASE_COMPLETION, tuple(pose1), SPEED, YAW_RATE, serves="ee_1"),
        EETarget("ee_1", EE_COMPLETION, tuple(world_to_base(pose1, np.array(ee1))), "base"),
        BasePoseTarget("base_to_ee_2", ST_BASE_COMPLETION, tuple(pose2), SPEED, YAW_RATE, serves="ee_2"),
        EETarget("ee_2", EE_COMPLETION, tuple(world_to_base(pose2, np.array(PATH_TEST_EE2))), "base"),
    )
    return Mission(tasks, 1, "ST-Arch"), wp


def _closest(run: MissionRun, point: np.ndarray) -> float:
    return float(np.min(np.linalg.norm(run.result.x[:, 0:2] - point, axis=1)))


def run(options: ExperimentOptions, progress: Progress | None = None) -> dict:
    """Both architectures for each EE1 height (ideal plant)."""
    out = options.folder(NAME)
    controller = delivery_controller(options.config())
    rows, paths = [], []
    total = 2 * len(PATH_TEST_EE1_HEIGHTS)
    for i, height in enumerate(PATH_TEST_EE1_HEIGHTS):
        ee1 = (PATH_TEST_EE1_XY[0], PATH_TEST_EE1_XY[1], height)
        mission, waypoint = st_mission(controller, ee1)
        for j, (arch, m, decoupled) in enumerate((("HT-Arch", ht_mission(ee1), False), ("ST-Arch", mission, True))):
            r = run_mission(controller, m, decoupled, TIME_LIMIT)
            rows.append({"height_m": height, "architecture": arch, "finished": r.finished_at is not None,
                         "time_s": r.finished_at, "completions": r.completions,
                         "closest_to_ee1_m": _closest(r, np.array(PATH_TEST_EE1_XY)),
                         "st_waypoint": waypoint.tolist()})
            paths.append((height, arch, r, waypoint))
            if progress is not None:
                progress(2 * i + j + 1, total)
    ht = [r for r in rows if r["architecture"] == "HT-Arch"]
    spread = max(r["closest_to_ee1_m"] for r in ht) - min(r["closest_to_ee1_m"] for r in ht)
    comment = (f"HT-Arch's closest base approach to EE1 changes by {spread:.2f} m across the heights: HTMPC "
               "adapts the base position to the target height by itself, while ST-Arch always stops at the "
               "same planner waypoint (0.75 m from EE1) whatever the height.")
    unfinished = [f"{r['architecture']} at h = {r['height_m']} m" for r in rows if not r["finished"]]
    if unfinished:
        comment += (f" Not finished within {TIME_LIMIT:.0f} s: {', '.join(unfinished)}; from the fixed waypoint "
                    "the target is out of the arm's reach, which is why ST-Arch needs a planner heuristic that "
                    "moves its waypoint with the target height (the paper's point).")
    return {"heights_m": list(PATH_TEST_EE1_HEIGHTS), "runs": rows, "comment": comment,
            "figures": [_plot(paths, out / "base_paths.png")]}


def _plot(paths: list, path) -> str:
    fig, ax = figures.new(size=(8, 6))
    colours = dict(zip(PATH_TEST_EE1_HEIGHTS, ("tab:blue", "tab:orange", "tab:green", "tab:red"), strict=True))
    for height, arch, r, waypoint in paths:
        ax.plot(r.result.x[:, 0], r.result.x[:, 1], color=colours[height], ls="-" if arch == "HT-Arch" else "--",
                label=f"{arch} h={height} m")
        if arch == "ST-Arch":
            ax.scatter(*waypoint, marker="x", color=colours[height])
    ax.scatter(*PATH_TEST_EE1_XY, marker="*", s=200, color="gold", label="EE1 (x, y)")
    ax.scatter(*PATH_TEST_EE2[:2], marker="*", s=200, color="k", label="EE2 (x, y)")
    ax.plot(*np.array([PATH_TEST_START, PATH_TEST_LINE_END]).T, color="gray", lw=0.8, label="HT-Arch base line")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Base paths: HT-Arch (solid) vs ST-Arch (dashed); x marks the ST-Arch waypoint")
    return figures.save(fig, path)
