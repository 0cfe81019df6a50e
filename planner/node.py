"""The planner process (minimal): runs a mission file and keeps the controller's task window.

This module is the shell: the bus side, and the feed its runner selects (real time: the newest state at
each tick; lockstep: each new simulated instant once). The logic is :class:`planner.logic.PlannerLogic`.

Run as ``python -m planner.node --profile sim``; the ``mission`` setting names the file
(``none``: start idle, waiting for an instruction), ``instruction`` an instruction in words to plan and run at
start instead (in the ``scene``, with ``backend`` and ``architecture``).

Inputs:   state/base/pose (BasePose), state/arm/joints (ArmJointState), state/base/odom (BaseOdometry):
          the EE position by the robot's forward kinematics, the base velocity rotated to the world;
          state/epoch/* (StateEpoch): the epoch of each source of state, whose change is a restart.
          plan/instruction (Instruction): planned on a worker thread, run when the planner is idle;
          plan/command (PlanCommand: pause, resume, abort); plan/event (PlanEvent: ends a task held until it);
          mocap/bodies/* (TrackedBody): moves the scene's entities, and replans the tasks of a moved person.
Outputs:  plan/tasks (TaskWindow: mission tasks l_o .. l_o + L - 1; empty while idle or paused) and
          plan/progress (PlanProgress), every loop tick (``rate_hz``, 20 Hz); plan/announcement
          (PlanAnnouncement) once per instruction: the plan accepted, or why it was refused.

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

import queue
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from htmpc.model import RobotModel
from htmpc_stack.launch import node_main
from htmpc_stack.messages import (
    ARCHITECTURES,
    ArmJointState,
    BaseOdometry,
    BasePose,
    Instruction,
    PlanAnnouncement,
    PlanCommand,
    PlanEvent,
    PlanProgress,
    StateEpoch,
    TaskWindow,
    TrackedBody,
)
from htmpc_stack.node import Latest, Node, NodeConfig
from htmpc_stack.runtime import Input, InstantGate, Now, state_instant
from htmpc_stack.runtime.lockstep import POLL_S
from planner.logic import (
    BODY_THRESHOLD_M,
    RESTART_POLICIES,
    MissionOrder,
    PlannerInputs,
    PlannerLogic,
    RestartPolicy,
    task_message,
)
from planner.mission_file import load_mission
from planner.tasking import PlannedOrder, order_from_instruction
from stackbase.checks import Boolean, Choice, Number, OrNone, Text
from stackbase.errors import ConfigError
from stackbase.settings import setting

__all__ = ["MISSIONS_DIR", "PlannerNode", "PlannerNodeConfig", "main", "task_message"]

MISSIONS_DIR = Path(__file__).resolve().parent / "missions"
"""Where a mission given by name is found: ``<name>.yaml``."""
SCENES_DIR = Path(__file__).resolve().parent / "scenes"
"""Where a scene given by name is found: ``<name>.yaml``."""
NO_MISSION = "none"
"""The ``mission`` setting that starts the planner idle, waiting for an instruction."""


def _named_file(value: str, folder: Path) -> Path:
    if "/" in value or value.endswith((".yaml", ".yml")):
        return Path(value)
    return folder / f"{value}.yaml"


@dataclass(frozen=True, kw_only=True)
class PlannerNodeConfig(NodeConfig):
    """The planner node's ``settings``; every field has a default, so ``settings: {}`` works."""

    name: str = "planner"
    rate_hz: float = 20.0  # [Hz] window updates and publications
    mission: str = setting(
        Text(r"(?s).+", "naming a mission, a file path or 'none'"), "delivery",
        "a mission name (a file planner/missions/<name>.yaml) or a path to a mission file (relative to the working "
        f"directory); {NO_MISSION!r}: start idle; default: the delivery to three people, one round")
    state_timeout_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 0.5,
                                     "state older than this pauses the mission (real time only)")
    lockstep: bool = setting(Boolean(), False, "follow the simulated time of a lockstep stack")
    on_plant_restart: RestartPolicy = setting(
        Choice(RESTART_POLICIES), "stop",
        "what a restart of a source of state (the plant) does to a running mission: stop (the world the mission "
        "was planned in is gone, so an operator decides; the robot brakes) or resume (re-anchor the window's "
        "tasks at the new state and carry on)")
    scene: str = setting(Text(r"(?s).+", "naming a scene or a file path"), "delivery",
                         "the people, places and objects instructions name: a name in planner/scenes or a path")
    instruction: str | None = setting(
        OrNone(Text(r"(?s).*\S.*", "of words")), None,
        "an instruction in words planned at start and run instead of the mission file; null: none")
    backend: str = setting(Text(), "grammar",
                           "the language backend of instruction (instructions on the bus name their own)")
    architecture: str = setting(Choice(ARCHITECTURES), "ht", "ht or st, of instruction")
    body_threshold_m: float = setting(Number(lo=0.0, lo_open=True, unit="m"), BODY_THRESHOLD_M,
                                      "a person bound to pending tasks who moves farther than this replans them")

    def mission_path(self) -> Path | None:
        """The mission file (a bare name is looked up in :data:`MISSIONS_DIR`), or None for ``mission: none``."""
        return None if self.mission == NO_MISSION else _named_file(self.mission, MISSIONS_DIR)

    def scene_path(self) -> Path:
        return _named_file(self.scene, SCENES_DIR)

    def initial(self) -> tuple[Any, PlannedOrder | MissionOrder | None]:
        """The scene and what runs at start: the instruction planned, the mission file, or nothing."""
        from planner.language.scene import load_scene  # noqa: PLC0415  (lark)

        path = self.mission_path()
        mission = None if path is None or self.instruction is not None else load_mission(path)
        scene = load_scene(self.scene_path())
        if self.instruction is not None:
            try:
                planned = order_from_instruction(self.instruction, scene, backend=self.backend,
                                                 architecture=self.architecture, plan_id="start")
            except ValueError as exc:  # the instruction cannot be planned: a configuration error
                raise ConfigError(f"instruction {self.instruction!r}: {exc}") from exc
            return scene, planned
        return scene, None if mission is None else MissionOrder(mission)

    def preflight(self) -> None:
        """Load and check the scene and the mission file, or plan the instruction, before anything starts."""
        self.initial()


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
        self.scene, initial = config.initial()
        order = initial.order if isinstance(initial, PlannedOrder) else initial
        self._feed: _RealTimeFeed | _LockstepFeed | None = None
        self._scene_lock = threading.Lock()
        self._instructions: queue.Queue[Instruction | None] = queue.Queue()
        self._planned: deque[tuple[Instruction, PlannedOrder | str]] = deque()
        self._commands: deque[PlanCommand] = deque()
        self._events: deque[PlanEvent] = deque()
        super().__init__(config)
        self.config: PlannerNodeConfig = config
        keys = self.keys
        self._pose = self.subscribe(keys.state_base_pose, BasePose, self._on_input)
        self._arm = self.subscribe(keys.state_arm_joints, ArmJointState, self._on_input)
        self._odom = self.subscribe(keys.state_base_odom, BaseOdometry, self._on_input)
        self._epochs = self.subscribe(keys.all_state_epochs, StateEpoch)
        self._bodies = self.subscribe(keys.all_bodies, TrackedBody)
        self.subscribe(keys.plan_instruction, Instruction, self._instructions.put)
        self.subscribe(keys.plan_command, PlanCommand, self._commands.append)
        self.subscribe(keys.plan_event, PlanEvent, self._events.append)
        self._window_out = self.publisher(keys.plan_tasks, TaskWindow)
        self._progress_out = self.publisher(keys.plan_progress, PlanProgress)
        self._announce_out = self.publisher(keys.plan_announcement, PlanAnnouncement)
        pose, arm, odom, epochs = self._pose, self._arm, self._odom, self._epochs
        epoch_ns = self.runner.select(realtime=time.time_ns, lockstep=lambda: 0)
        self.logic = PlannerLogic(order, RobotModel(), epoch_ns=epoch_ns, state_timeout_s=config.state_timeout_s,
                                  on_restart=config.on_plant_restart, log=self.log,
                                  body_threshold_m=config.body_threshold_m)
        self._worker = threading.Thread(target=self._plan_instructions, name="planner-instructions", daemon=True)
        self._worker.start()

        def realtime() -> _RealTimeFeed | _LockstepFeed:
            return _RealTimeFeed(pose, arm, odom, epochs)

        def lockstep() -> _RealTimeFeed | _LockstepFeed:
            return _LockstepFeed(pose, arm, odom, epochs, InstantGate(lambda: self.stopping))

        self._feed = self.runner.select(realtime=realtime, lockstep=lockstep)
        if isinstance(initial, PlannedOrder):
            self.log.info("instruction %r planned at start: %d tasks, window L=%d\n  %s", config.instruction,
                          len(initial.order.mission), initial.order.mission.window_size,
                          "\n  ".join(initial.plan_lines))
        elif order is not None:
            self.log.info("mission %r from %s: %d tasks, window L=%d; on a plant restart: %s", order.mission.name,
                          config.mission_path(), len(order.mission), order.mission.window_size,
                          config.on_plant_restart)
        else:
            self.log.info("no mission (mission: %s): idle, waiting for an instruction on %s", NO_MISSION,
                          keys.plan_instruction)

    def degraded(self) -> bool:
        """A state input is missing or stale."""
        return self.logic.degraded()

    def now_ns(self) -> int:
        """Stack clock: the instant served in lockstep (0 before the first), wall time otherwise [ns]."""
        return time.time_ns() if self._feed is None else self._feed.now_ns()

    def step(self) -> None:
        self._take_operator_input()
        fed = None if self._feed is None else self._feed.next()
        if fed is None:
            return
        inputs, now = fed
        bodies = tuple(self._bodies.by_key().values())
        if bodies:
            self._move_scene(bodies)
            inputs = PlannerInputs(inputs.pose, inputs.arm, inputs.odom, inputs.epochs, bodies)
        output = self.logic.tick(inputs, now)
        if output.window is not None:
            self._window_out.publish(l_o=output.window.l_o, tasks=output.window.tasks)
        p = output.progress
        self._progress_out.publish(l_o=p.l_o, n_tasks=p.n_tasks, task_id=p.task_id, held_s=p.held_s,
                                   elapsed_s=p.elapsed_s, stopped=p.stopped, restarts=p.restarts, phase=p.phase,
                                   plan_id=p.plan_id, waiting_for=p.waiting_for, error_m=p.error_m,
                                   blocked_by=p.blocked_by)

    def on_shutdown(self) -> None:
        self._instructions.put(None)  # ends the worker
        super().on_shutdown()

    # --- instructions, commands, events --------------------------------------------------------------
    def _plan_instructions(self) -> None:
        """Worker thread: plan each instruction outside the loop (a language model may take seconds)."""
        while True:
            instruction = self._instructions.get()
            if instruction is None:
                return
            with self._scene_lock:
                scene = self.scene
                try:
                    result: PlannedOrder | str = order_from_instruction(
                        instruction.text, scene, backend=instruction.backend, architecture=instruction.architecture,
                        plan_id=instruction.plan_id)
                except Exception as exc:  # noqa: BLE001  (any failure to plan is a refusal, said in words)
                    result = f"{type(exc).__name__}: {exc}" if not str(exc) else str(exc)
            self._planned.append((instruction, result))

    def _take_operator_input(self) -> None:
        """On the loop thread: start planned instructions (or refuse them), apply commands and events."""
        while self._planned:
            instruction, result = self._planned.popleft()
            refusal = result if isinstance(result, str) else self.logic.start(result.order)
            if refusal is None and isinstance(result, PlannedOrder):
                self.log.info("instruction %r (%s) accepted:\n  %s", instruction.text, instruction.plan_id,
                              "\n  ".join(result.plan_lines))
                self._announce_out.publish(plan_id=instruction.plan_id, instruction=instruction.text,
                                           accepted="accepted", plan=result.plan_lines, tasks=result.task_lines)
            else:
                reason = (refusal or "refused")[:1000]
                self.log.warning("instruction %r (%s) refused: %s", instruction.text, instruction.plan_id, reason)
                self._announce_out.publish(plan_id=instruction.plan_id, instruction=instruction.text,
                                           accepted="refused", plan=(), tasks=(), error=reason)
        while self._commands:
            command = self._commands.popleft()
            running = self.logic.order.plan_id if self.logic.order is not None else None
            if command.plan_id is not None and command.plan_id != running:
                self.log.warning("plan command %s for plan %s ignored: plan %s runs", command.command,
                                 command.plan_id, running)
                continue
            self.log.info("plan command: %s", self.logic.command(command.command))
        while self._events:
            event = self._events.popleft()
            if self.logic.notify_event(event.name):
                self.log.info("event %r: the task held until it may complete", event.name)
            else:
                self.log.warning("event %r ignored: no active task awaits it", event.name)

    def _move_scene(self, bodies: tuple[TrackedBody, ...]) -> None:
        """Keep the scene's entities where their bodies are (for the next instruction)."""
        if not self._scene_lock.acquire(blocking=False):
            return  # the worker is planning on the scene: next tick
        try:
            for body in bodies:
                try:
                    self.scene.update(body.name, body.position)
                except ValueError as exc:
                    self.log.debug("body %s: %s", body.name, exc)
        finally:
            self._scene_lock.release()

    def _on_input(self, message: object) -> None:
        if self._feed is not None:
            self._feed.on_input(message)


def main(argv: list[str] | None = None) -> int:
    return node_main("Planner node: runs a mission file, publishes the controller's task window.", "planner",
                     PlannerNodeConfig, PlannerNode, argv)


if __name__ == "__main__":
    sys.exit(main())
