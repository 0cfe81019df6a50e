"""The planner process (minimal): runs a mission file and keeps the controller's task window.

Run as ``python -m planner.node --profile profiles/sim.yaml``; the ``mission`` setting names the file.

Inputs:   state/base/pose (BasePose), state/arm/joints (ArmJointState), state/base/odom (BaseOdometry):
          the EE position by the robot's forward kinematics, the base velocity rotated to the world.
Outputs:  plan/tasks (TaskWindow: mission tasks l_o .. l_o + L - 1) and plan/progress (PlanProgress),
          every loop tick (``rate_hz``, 20 Hz).

The mission starts (its first L tasks are anchored, a base line starting where the base is) at the first
complete state; a task completes once its criterion has held for its hold time (planner.window). With
``lockstep: true`` the planner follows simulated time instead of its loop: it serves each instant t whose
arm joint state and odometry are stamped t and whose base pose was transmitted at t, once, and publishes
the window and progress stamped t (the lockstep controller waits for that window before it steps). While
any state input is older than ``state_timeout_s`` the window is not advanced and the node reports
``degraded``; the last window keeps being published. After the last task the window keeps it (the
controller goes on holding it) and the progress reports the plan done.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from htmpc.errors import ConfigError
from htmpc.model import RobotModel
from htmpc.node_convert import state_vector
from htmpc.references import ConstantReference, PiecewiseLinearReference
from htmpc_stack.launch import node_main
from htmpc_stack.lockstep import state_instant
from htmpc_stack.messages import (
    DURATION_BOUND_S,
    ArmJointState,
    BaseOdometry,
    BasePose,
    PlanProgress,
    Reference,
    Task,
    TaskKind,
    TaskWindow,
)
from htmpc_stack.node import Latest, Node, NodeConfig
from planner import window as task_window
from planner.mission import ActiveTask, Measurement
from planner.mission_file import load_mission

MISSIONS_DIR = Path(__file__).resolve().parent / "missions"
"""Where a mission given by name is found: ``<name>.yaml``."""
NS_PER_S = 1_000_000_000
LOCKSTEP_POLL_S = 0.05
"""Lockstep: the loop waits this long for a new instant before it checks for shutdown again [s]."""


@dataclass(frozen=True, kw_only=True)
class PlannerNodeConfig(NodeConfig):
    """The planner node's ``settings``; every field has a default, so ``settings: {}`` works.

    Attributes:
        rate_hz: loop rate: window updates and publications [Hz].
        mission: a mission name (a file ``planner/missions/<name>.yaml``) or a path to a mission file
            (relative to the working directory); default: the delivery to three people, one round.
        state_timeout_s: state older than this pauses the mission [s] (real time only).
        lockstep: follow the simulated time of a lockstep stack (see the module docstring).
    """

    name: str = "planner"
    rate_hz: float = 20.0
    mission: str = "delivery"
    state_timeout_s: float = 0.5
    lockstep: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.lockstep, bool):
            raise ValueError(f"lockstep {self.lockstep!r}: expected true or false")
        timeout = self.state_timeout_s
        if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not 0 < timeout < float("inf"):
            raise ValueError(f"state_timeout_s {timeout!r}: expected a finite number > 0 [s]")
        if not isinstance(self.mission, str) or not self.mission:
            raise ValueError(f"mission {self.mission!r}: expected a mission name or a file path")

    def mission_path(self) -> Path:
        """The mission file: a bare name is looked up in :data:`MISSIONS_DIR`."""
        if "/" in self.mission or self.mission.endswith((".yaml", ".yml")):
            return Path(self.mission)
        return MISSIONS_DIR / f"{self.mission}.yaml"


def task_message(active: ActiveTask, epoch_ns: int) -> Task:
    """The bus form of an active task; its reference times [s] count from ``epoch_ns`` [ns]."""
    ref = active.task.reference
    if isinstance(ref, ConstantReference):
        reference = Reference.waypoint(ref.point)
    elif isinstance(ref, PiecewiseLinearReference):
        start_ns = epoch_ns + round(float(ref.times[0]) * NS_PER_S)
        t_s = tuple((ref.times - ref.times[0]).tolist())
        reference = Reference(start_ns=start_ns, t_s=t_s, points=tuple(map(tuple, ref.points.tolist())))
    else:
        raise ConfigError(f"task {active.spec.name!r}: a {type(ref).__name__} cannot be sent as a task reference")
    completion = active.spec.completion
    return Task(id=active.spec.name, kind=cast(TaskKind, active.task.kind), reference=reference,
                tolerance_m=completion.tolerance, hold_s=completion.hold_time)


class PlannerNode(Node):
    """The planner node (see the module docstring)."""

    def __init__(self, config: PlannerNodeConfig) -> None:
        mission = load_mission(config.mission_path())
        self._instant_ns: int | None = None  # lockstep: the simulated instant served last [ns]
        super().__init__(config)
        self.config: PlannerNodeConfig = config
        self._mission = mission
        self._robot = RobotModel()
        self._epoch_ns = 0 if config.lockstep else self.now_ns()
        keys = self.keys
        self._inputs = threading.Condition()  # lockstep: input arrivals wake the loop
        wake = self._on_input if config.lockstep else None
        self._pose = self.subscribe(keys.state_base_pose, BasePose, wake)
        self._arm = self.subscribe(keys.state_arm_joints, ArmJointState, wake)
        self._odom = self.subscribe(keys.state_base_odom, BaseOdometry, wake)
        self.paced = not config.lockstep
        self._window_out = self.publisher(keys.plan_tasks, TaskWindow)
        self._progress_out = self.publisher(keys.plan_progress, PlanProgress)
        self._window: task_window.TaskWindow | None = None
        self._held_s = 0.0
        self._started_at = 0.0
        self._finished_at: float | None = None
        self._last_t = 0.0
        self._stale: str | None = None
        self.log.info("mission %r from %s: %d tasks, window L=%d", mission.name, config.mission_path(),
                      len(mission), mission.window_size)

    def degraded(self) -> bool:
        """A state input is missing or stale."""
        return self._stale is not None

    def now_ns(self) -> int:
        """Stack clock: the instant served in lockstep (0 before the first), wall time otherwise [ns]."""
        if self.config.lockstep:
            return self._instant_ns or 0
        return time.time_ns()

    def step(self) -> None:
        if self.config.lockstep and not self._await_instant():
            return
        self._last_t = t = max(self._last_t, (self.now_ns() - self._epoch_ns) / NS_PER_S)
        m = self._measure(t)
        if m is not None:
            self._advance(m)
        if self._window is not None:
            self._window_out.publish(l_o=self._window.head,
                                     tasks=tuple(task_message(a, self._epoch_ns) for a in self._window.active))
        self._publish_progress(t)

    # ----------------------------------------------------------------------------------------------
    def _on_input(self, _message: object) -> None:
        """Zenoh thread (lockstep): wake the loop waiting for an instant's inputs."""
        with self._inputs:
            self._inputs.notify_all()

    def _await_instant(self) -> bool:
        """Lockstep: wait (briefly) for a new instant whose inputs are all in; True once it is the clock."""
        def complete() -> int | None:
            instant_ns = state_instant(self._arm.get(), self._odom.get(), self._pose.get())
            if instant_ns is None or (self._instant_ns is not None and instant_ns <= self._instant_ns):
                return None
            return instant_ns

        with self._inputs:
            if not self._inputs.wait_for(lambda: complete() is not None, timeout=LOCKSTEP_POLL_S):
                return False
            self._instant_ns = complete()
        return True

    def _measure(self, t: float) -> Measurement | None:
        """The measurement at ``t`` [s] from the newest state, or None if an input is missing or stale."""
        limit = self.config.state_timeout_s
        inputs: dict[str, Latest[Any]] = {"base pose": self._pose, "arm joints": self._arm, "base odometry": self._odom}
        stale = [name for name, inbox in inputs.items()
                 if inbox.get() is None or (not self.config.lockstep and inbox.age_s() > limit)]
        pose, arm, odom = self._pose.get(), self._arm.get(), self._odom.get()
        if stale or pose is None or arm is None or odom is None:
            starting = all(inputs[name].received == 0 for name in stale)
            names = ", ".join(stale)
            reason = f"waiting for the first {names}" if starting else f"no {names} within {limit} s"
            if reason != self._stale:
                self.log.log(logging.INFO if starting else logging.WARNING, "%s: mission paused", reason)
            self._stale = reason
            return None
        if self._stale is not None:
            self.log.info("state is fresh: mission running")
            self._stale = None
        return Measurement.from_state(t, state_vector(pose, arm, odom), self._robot)

    def _advance(self, m: Measurement) -> None:
        """Start the mission at the first measurement, then check and advance its window."""
        if self._window is None:
            self._window, self._started_at = task_window.TaskWindow(self._mission, m), m.t
            return
        if self._window.finished:
            return
        status = self._window.update(m)
        self._held_s = status.hold_elapsed
        if status.finished:
            self._finished_at = m.t
            self.log.info("mission %r done in %.2f s", self._mission.name, m.t - self._started_at)

    def _publish_progress(self, t: float) -> None:
        window, n = self._window, len(self._mission)
        if window is None:
            l_o, task_id, elapsed = 0, self._mission.tasks[0].name, 0.0
        elif self._finished_at is not None:
            l_o, task_id, elapsed = n, None, self._finished_at - self._started_at
        else:
            l_o, task_id, elapsed = window.head, window.active[0].spec.name, t - self._started_at
        self._progress_out.publish(l_o=l_o, n_tasks=n, task_id=task_id, held_s=min(self._held_s, DURATION_BOUND_S),
                                   elapsed_s=min(elapsed, DURATION_BOUND_S))


def main(argv: list[str] | None = None) -> int:
    return node_main("Planner node: runs a mission file, publishes the controller's task window.", "planner",
                     PlannerNodeConfig, PlannerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
