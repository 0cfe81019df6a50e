"""The demo's account for people: a mission's summary, and HT-Arch against ST-Arch."""

from __future__ import annotations

from typing import Any

from stack_cli.monitor import MissionSummary, TaskResult

PAPER_DELIVERY_SPEEDUP = 2.3
"""ST-Arch mission time / HT-Arch mission time, delivery to three people, four rounds, on the authors' robot
(paper Sec. VI-D; /work/shared/REFERENCE.md, "Paper headline results")."""
IN_PROCESS_DELIVERY_SPEEDUP = "1.81x with july-2023, 1.20x with published (four rounds, ideal plant)"
"""The same ratio from ``htmpc experiments delivery`` in one process (README, "Experiments")."""
TASKS_NOTE = ("  (error: for a task done, the controller's last report while it was in its window, at its "
              "control rate; for a task not done and a base pose, the planner's position error to its goal. "
              "A task is done once every check of its completion holds for its hold time: the position "
              "within tolerance and, for a base pose, the heading and stopped; a task not done names the "
              "checks that fail)")
"""The note under the table of tasks."""


def format_summary(summary: MissionSummary) -> list[str]:
    """The demo's summary for people, one string per line."""
    total = summary.tasks_total
    lines = [f"mission {'completed' if summary.finished else 'NOT completed'}: "
             f"{summary.tasks_done}/{'?' if total is None else total} tasks in "
             f"{summary.mission_time_s or 0.0:.1f} s of stack time ({summary.wall_time_s or 0.0:.1f} s wall)"]
    if summary.backends:
        lines.append("  backends: " + ", ".join(f"{name} {backend}" for name, backend in summary.backends.items()))
    lines.extend(f"  supervisor: {report}" for report in summary.supervisor_reports if "device fault" in report)
    stopped = summary.stopped
    if stopped:
        lines.append(f"  stopped by the planner: {stopped}")
    lines.extend(f"  event: {event}" for event in summary.events if event != f"planner: {stopped}")
    if summary.tasks:
        lines.append(f"  {'task':<24} {'kind':<9} {'error':>10} {'tolerance':>10}")
        lines.extend(_task_line(task_id, t) for task_id, t in summary.tasks.items())
        lines.append(TASKS_NOTE)
    ctrl = summary.controller
    if ctrl is not None:
        last = f" (last: {ctrl.last_fallback})" if ctrl.last_fallback else ""
        lines.append(f"  controller: {ctrl.fallbacks} fallbacks{last}, last solve {ctrl.last_solve_ms:.1f} ms")
    delay = summary.state_delay_ms
    if delay.n:
        lines.append(f"  state delay to the controller (arrival - stamp): median {delay.median:.1f} ms, p99 "
                     f"{delay.p99:.1f} ms over {delay.n} control steps")
    lines.append("  deadline misses (ticks that overran their period since start; NodeStatus of each node, "
                 "ControllerStatus for htmpc's control thread):")
    parts = [_misses(node, m) for node, m in summary.deadline_misses.items()]
    lines.append(f"    {', '.join(parts) if parts else 'no status received'}")
    if summary.node_last_detail:
        lines.append("  last reason each node gave for being degraded:")
        lines.extend(f"    {node}: {detail}" for node, detail in summary.node_last_detail.items())
    return lines


def _task_line(task_id: str, t: TaskResult) -> str:
    tol = "?" if t.tolerance_m is None else f"{1e3 * t.tolerance_m:7.1f} mm"
    error = t.last_error_m  # a done task: the controller's, to its reference (the planner's last report is
    if (not t.done or t.kind == "base_pose" or error is None) and t.planner_error_m is not None:
        error = t.planner_error_m  # from the tick before it completed); a pose's mixes m and rad
    shown = "?" if error is None else f"{1e3 * error:7.1f} mm"
    state = "done" if t.done else "not done"
    if not t.done and t.blocked_by:
        state += f": {t.blocked_by}"
    return f"  {task_id:<24} {t.kind or '?':<9} {shown:>10} {tol:>10}  {state}"


def _misses(node: str, m: dict[str, Any]) -> str:
    if "loop" not in m:
        return f"{node} control thread {m['control_thread']}"
    text = f"{node} {m['loop']}"
    if "control_thread" in m:
        text += f" in its {m['loop_rate_hz']:.0f} Hz command loop, {m['control_thread']} in its control thread"
    return text


def architecture_comparison(ht: MissionSummary | None, st: MissionSummary | None) -> dict[str, Any]:
    """HT-Arch against ST-Arch from two demo summaries (None: no mission ran): each mission time [s, stack time]
    and the ratio ST/HT (None unless both missions completed)."""
    ht_time, st_time = (None if s is None else s.mission_time_s for s in (ht, st))
    ht_done, st_done = (s is not None and s.finished for s in (ht, st))
    return {
        "ht_mission_time_s": ht_time, "ht_finished": ht_done, "st_mission_time_s": st_time, "st_finished": st_done,
        "st_over_ht": st_time / ht_time if ht_done and st_done and ht_time and st_time is not None else None,
        "paper": PAPER_DELIVERY_SPEEDUP, "in_process": IN_PROCESS_DELIVERY_SPEEDUP,
    }


def format_comparison(c: dict[str, Any]) -> list[str]:
    """The comparison of :func:`architecture_comparison` for people."""
    def run(arch: str) -> str:
        time_s = c[f"{arch}_mission_time_s"]
        shown = "?" if time_s is None else f"{time_s:.1f} s"
        return f"{shown}{'' if c[f'{arch}_finished'] else ' (NOT completed)'}"

    ratio = c["st_over_ht"]
    params = c.get("controller_params") or "the node's default"
    return [f"HT-Arch {run('ht')}, ST-Arch {run('st')} of stack time (controller params: {params}): HT-Arch "
            + ("? (both missions must complete)" if ratio is None else f"{ratio:.2f}x") + " faster than ST-Arch "
            f"through the stack; paper {c['paper']}x (four rounds, real robot); in process {c['in_process']}"]
