"""The planner process (minimal): runs a mission file and keeps the controller's task window.

This module is the shell: the bus side, and the feed its runner selects (real time: the newest state at
each tick; lockstep: each new simulated instant once). The logic is :class:`planner.logic.PlannerLogic`.

Run as ``python -m planner.node --profile profiles/sim.yaml``; the ``mission`` setting names the file.

Inputs:   state/base/pose (BasePose), state/arm/joints (ArmJointState), state/base/odom (BaseOdometry):
          the EE position by the robot's forward kinematics, the base velocity rotated to the world;
          state/epoch/* (StateEpoch): the epoch of each source of state, whose change is a restart.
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

A restart of a source of state (a new ``StateEpoch``: the plant restarted and reset the world) stops the
mission (``on_plant_restart: stop``, the default: an empty window, so the controller brakes, and the reason in
the log and in ``plan/progress``) or re-anchors the window at the new state and carries on
(``on_plant_restart: resume``); see :mod:`planner.logic`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from htmpc.model import RobotModel
from htmpc_stack.launch import node_main
from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose, PlanProgress, StateEpoch, TaskWindow
from htmpc_stack.node import Latest, Node, NodeConfig
from htmpc_stack.runtime import Input, InstantGate, Now, state_instant
from htmpc_stack.runtime.lockstep import POLL_S
from mm_description.errors import ConfigError
from mm_description.validate import boolean, choice, positive
from planner.logic import RESTART_POLICIES, PlannerInputs, PlannerLogic, RestartPolicy, task_message
from planner.mission_file import load_mission

__all__ = ["MISSIONS_DIR", "PlannerNode", "PlannerNodeConfig", "main", "task_message"]

MISSIONS_DIR = Path(__file__).resolve().parent / "missions"
"""Where a mission given by name is found: ``<name>.yaml``."""


@dataclass(frozen=True, kw_only=True)
class PlannerNodeConfig(NodeConfig):
    """The planner node's ``settings``; every field has a default, so ``settings: {}`` works.

    Attributes:
        rate_hz: loop rate: window updates and publications [Hz].
        mission: a mission name (a file ``planner/missions/<name>.yaml``) or a path to a mission file
            (relative to the working directory); default: the delivery to three people, one round.
        state_timeout_s: state older than this pauses the mission [s] (real time only).
        lockstep: follow the simulated time of a lockstep stack (see the module docstring).
        on_plant_restart: what a restart of a source of state (the plant) does to a running mission: ``stop``
            (default: the world the mission was planned in is gone, so an operator decides; the robot brakes)
            or ``resume`` (re-anchor the window's tasks at the new state and carry on).
    """

    name: str = "planner"
    rate_hz: float = 20.0
    mission: str = "delivery"
    state_timeout_s: float = 0.5
    lockstep: bool = False
    on_plant_restart: RestartPolicy = "stop"

    def __post_init__(self) -> None:
        super().__post_init__()
        boolean("lockstep", self.lockstep)
        choice("on_plant_restart", self.on_plant_restart, RESTART_POLICIES)
        positive("state_timeout_s", self.state_timeout_s, unit="s")
        if not isinstance(self.mission, str) or not self.mission:
            raise ConfigError(f"mission {self.mission!r}: expected a mission name or a file path")

    def mission_path(self) -> Path:
        """The mission file: a bare name is looked up in :data:`MISSIONS_DIR`."""
        if "/" in self.mission or self.mission.endswith((".yaml", ".yml")):
            return Path(self.mission)
        return MISSIONS_DIR / f"{self.mission}.yaml"

    def preflight(self) -> None:
        """Load and check the mission file (against the robot's workspace) before anything starts."""
        load_mission(self.mission_path())


def _epochs(inbox: Latest[StateEpoch]) -> tuple[StateEpoch, ...]:
    """The newest epoch of each source of state."""
    return tuple(inbox.by_key().values())


class _RealTimeFeed:
    """Real time: the newest state at every tick, on the wall clock."""

    def __init__(self, pose: Latest[BasePose], arm: Latest[ArmJointState], odom: Latest[BaseOdometry],
                 epochs: Latest[StateEpoch]) -> None:
        self._pose, self._arm, self._odom, self._epochs = pose, arm, odom, epochs

    def now_ns(self) -> int:
        return time.time_ns()

    def on_input(self, _message: object) -> None:
        """Arrivals wake nothing: the tick is paced."""

    def next(self) -> tuple[PlannerInputs, Now] | None:
        # The epochs before the state: a restart announced before its new state arrived is seen with it at the latest.
        epochs = _epochs(self._epochs)
        return PlannerInputs(self._pose.snapshot(), self._arm.snapshot(), self._odom.snapshot(), epochs), Now(
            time.monotonic(), time.time_ns())


class _LockstepFeed:
    """Lockstep: each new instant whose arm joint state and odometry are stamped t and whose base pose was
    transmitted at t, once, on simulated time."""

    def __init__(self, pose: Latest[BasePose], arm: Latest[ArmJointState], odom: Latest[BaseOdometry],
                 epochs: Latest[StateEpoch], gate: InstantGate) -> None:
        self._pose, self._arm, self._odom, self._epochs, self._gate = pose, arm, odom, epochs, gate
        self._instant_ns: int | None = None  # the simulated instant served last [ns]

    def now_ns(self) -> int:
        return self._instant_ns or 0

    def on_input(self, message: object) -> None:
        self._gate.notify(message)

    def next(self) -> tuple[PlannerInputs, Now] | None:
        """Wait (briefly) for a new instant whose inputs are all in; None if none came."""
        def complete() -> int | None:
            instant_ns = state_instant(self._arm.get(), self._odom.get(), self._pose.get())
            if instant_ns is None or (self._instant_ns is not None and instant_ns <= self._instant_ns):
                return None
            return instant_ns

        if not self._gate.wait(lambda: complete() is not None, POLL_S):
            return None
        self._instant_ns = complete()
        inputs = PlannerInputs(Input.current(self._pose.get()), Input.current(self._arm.get()),
                               Input.current(self._odom.get()), _epochs(self._epochs))
        return inputs, Now(0.0, self.now_ns())


class PlannerNode(Node):
    """The planner node (see the module docstring)."""

    waits_for_instants = True  # in lockstep, each tick serves one simulated instant

    def __init__(self, config: PlannerNodeConfig) -> None:
        mission = load_mission(config.mission_path())
        self._feed: _RealTimeFeed | _LockstepFeed | None = None
        super().__init__(config)
        self.config: PlannerNodeConfig = config
        keys = self.keys
        self._pose = self.subscribe(keys.state_base_pose, BasePose, self._on_input)
        self._arm = self.subscribe(keys.state_arm_joints, ArmJointState, self._on_input)
        self._odom = self.subscribe(keys.state_base_odom, BaseOdometry, self._on_input)
        self._epochs = self.subscribe(keys.all_state_epochs, StateEpoch)
        self._window_out = self.publisher(keys.plan_tasks, TaskWindow)
        self._progress_out = self.publisher(keys.plan_progress, PlanProgress)
        pose, arm, odom, epochs = self._pose, self._arm, self._odom, self._epochs
        epoch_ns = self.runner.select(realtime=time.time_ns, lockstep=lambda: 0)
        self.logic = PlannerLogic(mission, RobotModel(), epoch_ns=epoch_ns, state_timeout_s=config.state_timeout_s,
                                  on_restart=config.on_plant_restart, log=self.log)

        def realtime() -> _RealTimeFeed | _LockstepFeed:
            return _RealTimeFeed(pose, arm, odom, epochs)

        def lockstep() -> _RealTimeFeed | _LockstepFeed:
            return _LockstepFeed(pose, arm, odom, epochs, InstantGate(lambda: self.stopping))

        self._feed = self.runner.select(realtime=realtime, lockstep=lockstep)
        self.log.info("mission %r from %s: %d tasks, window L=%d; on a plant restart: %s", mission.name,
                      config.mission_path(), len(mission), mission.window_size, config.on_plant_restart)

    def degraded(self) -> bool:
        """A state input is missing or stale."""
        return self.logic.degraded()

    def now_ns(self) -> int:
        """Stack clock: the instant served in lockstep (0 before the first), wall time otherwise [ns]."""
        return time.time_ns() if self._feed is None else self._feed.now_ns()

    def step(self) -> None:
        fed = None if self._feed is None else self._feed.next()
        if fed is None:
            return
        output = self.logic.tick(*fed)
        if output.window is not None:
            self._window_out.publish(l_o=output.window.l_o, tasks=output.window.tasks)
        p = output.progress
        self._progress_out.publish(l_o=p.l_o, n_tasks=p.n_tasks, task_id=p.task_id, held_s=p.held_s,
                                   elapsed_s=p.elapsed_s, stopped=p.stopped, restarts=p.restarts)

    def _on_input(self, message: object) -> None:
        if self._feed is not None:
            self._feed.on_input(message)


def main(argv: list[str] | None = None) -> int:
    return node_main("Planner node: runs a mission file, publishes the controller's task window.", "planner",
                     PlannerNodeConfig, PlannerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
