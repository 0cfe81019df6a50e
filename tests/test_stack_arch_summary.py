"""The demo's account of a mission and of the architecture comparison, on given messages (no stack).

The table must say what keeps a task from completing (the heading, the speed, the position; issue 22, where it
showed 0.0 mm against 50 mm for a base pose that waited on its heading), and a base hold (ST-Arch's EE tasks)
is no task of the plan.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from htmpc_stack.messages import ControllerStatus, PlanProgress, Task, TaskReference, TaskWindow
from stack_cli.monitor import MissionMonitor, MissionSummary
from stack_cli.report import PAPER_DELIVERY_SPEEDUP, architecture_comparison, format_comparison, format_summary


class FakeSession:
    def declare_subscriber(self, key: str, handler: Any) -> SimpleNamespace:
        return SimpleNamespace(undeclare=lambda: None)


def monitor() -> MissionMonitor:
    return MissionMonitor(SimpleNamespace(profile=SimpleNamespace(robot="mm1"), session=FakeSession()))  # type: ignore[arg-type]


def task(task_id: str, kind: str, point: tuple[float, ...], tolerance: float) -> Task:
    return Task(id=task_id, kind=kind, reference=TaskReference.waypoint(point), tolerance_m=tolerance,  # type: ignore[arg-type]
                hold_s=0.0)


def test_the_table_names_the_check_that_blocks_a_task_and_skips_base_holds() -> None:
    m = monitor()
    m._window(TaskWindow(stamp_ns=1, seq=0, l_o=0, tasks=(task("to_blue", "base_pose", (1.757, -0.703, -1.57), 0.05),)))
    m._status(ControllerStatus(stamp_ns=1, seq=0, solve_time_ms=1.0, window_ids=("to_blue",), task_errors_m=(1.2,),
                               fallback_count=0, last_fallback=None, deadline_misses=0))
    m._progress(PlanProgress(stamp_ns=1, seq=0, l_o=0, n_tasks=2, task_id="to_blue", held_s=0.0, error_m=0.0,
                             blocked_by="heading error 1.842 rad >= 0.050 rad"))
    lines = format_summary(m.summary())
    row = next(line for line in lines if "to_blue" in line)
    assert "base_pose" in row and "0.0 mm" in row and "not done: heading error 1.842 rad >= 0.050 rad" in row

    hold = task("blue--hold-base", "base_pose", (1.757, -0.703, -1.57), 0.0)
    m._window(TaskWindow(stamp_ns=2, seq=1, l_o=1, tasks=(hold, task("blue", "ee", (2.5, -1.0, 0.8), 0.05))))
    m._status(ControllerStatus(stamp_ns=2, seq=1, solve_time_ms=1.0, window_ids=("blue--hold-base", "blue"),
                               task_errors_m=(0.001, 0.02), fallback_count=0, last_fallback=None, deadline_misses=0))
    m._progress(PlanProgress(stamp_ns=2, seq=1, l_o=2, n_tasks=2, task_id=None, held_s=0.0))
    summary = m.summary()
    assert list(summary.tasks) == ["to_blue", "blue"]  # the hold is none of the plan's tasks
    assert summary.tasks["blue"].done and summary.tasks["blue"].blocked_by is None
    assert summary.finished


def test_the_comparison_gives_the_ratio_beside_the_paper_and_the_in_process_figure() -> None:
    comparison = architecture_comparison(MissionSummary(finished=True, mission_time_s=20.0),
                                         MissionSummary(finished=True, mission_time_s=30.0))
    assert comparison["st_over_ht"] == 1.5 and comparison["paper"] == PAPER_DELIVERY_SPEEDUP == 2.3
    (line,) = format_comparison(comparison)
    assert "HT-Arch 20.0 s, ST-Arch 30.0 s" in line and "1.50x faster" in line and "paper 2.3x" in line
    assert "1.81x with july-2023" in line
    unfinished = architecture_comparison(MissionSummary(finished=True, mission_time_s=20.0),
                                         MissionSummary(finished=False, mission_time_s=120.0))
    assert unfinished["st_over_ht"] is None
    assert "ST-Arch 120.0 s (NOT completed)" in format_comparison(unfinished)[0]
