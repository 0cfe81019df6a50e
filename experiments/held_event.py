"""An EE held at a person until an event while the base task below it pulls: how far the EE gives way.

``python -m experiments.held_event`` runs "deliver to Red, wait until the ball is taken, then deliver to Blue"
on the delivery scene in process (ideal plant), the event arriving ``--hold`` seconds after the held task
becomes the head of the window, once with the held task at the controller's lexicographic tolerance
(``lex_scale`` 1) and once with the planner's :data:`planner.mission.HELD_LEX_SCALE`, and prints, side by side,
the largest EE error while held, how far the base got toward its next stand-off point, and when the mission
finished.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from experiments.mission_run import run_mission
from htmpc.controller import HTMPC
from htmpc.tasks import TrackingTask
from planner import WindowTracker
from planner.language.expand import plan_instruction
from planner.language.scene import load_scene
from planner.mission import HELD_LEX_SCALE, BaseLine

INSTRUCTION = "deliver to Red, wait until the ball is taken, then deliver to Blue"
EVENT = "ball taken"


@dataclass(frozen=True)
class HeldRun:
    lex_scale: float
    max_ee_error_m: float
    """Largest EE error while the task was held [m]."""
    base_to_standoff_m: tuple[float, float]
    """Distance of the base to the next base task's goal when the hold started and when the event came [m]."""
    finished_at_s: float | None


def run_held(lex_scale: float, hold_s: float, time_limit_s: float = 60.0) -> HeldRun:
    """One run with the held task's ``lex_scale``; the event ``hold_s`` [s] after the hold starts."""
    mission = plan_instruction(INSTRUCTION, load_scene()).mission
    held_index = next(i for i, t in enumerate(mission.tasks) if t.completion.event == EVENT)
    held_name = mission.tasks[held_index].name
    standoff = np.asarray(next(t for t in mission.tasks[held_index:] if isinstance(t, BaseLine)).position)
    controller = HTMPC()
    held_since: list[float] = []
    errors: list[float] = []
    distances: list[float] = []

    def hold(t: float, x: np.ndarray, window: WindowTracker, tasks: Sequence[TrackingTask]) -> list[TrackingTask]:
        head = None if window.finished else window.active[0]
        if head is not None and head.index == held_index:
            if not held_since:
                held_since.append(t)
            errors.append(head.task.error(controller.robot, x[:9], t))
            distances.append(float(np.linalg.norm(x[0:2] - standoff)))
            if t - held_since[0] >= hold_s:
                window.notify_event(EVENT)
        return [replace(task, lex_scale=lex_scale) if task.name == held_name else task for task in tasks]

    run = run_mission(controller, mission, decoupled=False, time_limit=time_limit_s, hook=hold)
    return HeldRun(lex_scale, max(errors), (distances[0], distances[-1]), run.finished_at)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.held_event", description=__doc__.split("\n")[0])
    parser.add_argument("--hold", type=float, default=8.0, help="seconds from the hold's start to the event")
    args = parser.parse_args(argv)
    print(f"{INSTRUCTION!r}, event {args.hold:g} s into the hold (ideal plant, in process)")
    print(f"{'lex_scale':>10} {'max EE error':>13} {'base to stand-off':>20} {'finished':>9}")
    for scale in (1.0, HELD_LEX_SCALE):
        r = run_held(scale, args.hold)
        finished = "-" if r.finished_at_s is None else f"{r.finished_at_s:.1f} s"
        print(f"{r.lex_scale:>10g} {1e3 * r.max_ee_error_m:>10.1f} mm "
              f"{r.base_to_standoff_m[0]:>8.2f} -> {r.base_to_standoff_m[1]:.2f} m {finished:>9}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
