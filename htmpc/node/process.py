"""The controller process: HTMPC on the measured state, joint and base velocity commands at 100 Hz.

Run as ``python -m htmpc.node --profile sim``.

Inputs:   state/base/pose (BasePose, mocap), state/arm/joints (ArmJointState), state/base/odom
          (BaseOdometry, body-frame twist), plan/tasks (TaskWindow); status/<driver> (NodeStatus: device faults
          and holds); plan/command (PlanCommand: an operator's resume ends the hold on a second source).
Outputs:  cmd/arm/joint_velocity (ArmJointVelocityCommand) and cmd/base/twist (BaseTwistCommand, body
          frame) every loop tick and as each solve returns; ctrl/status (ControllerStatus) after every
          control step. Commands and ControllerStatus carry ``source_stamp_ns``, the stamp of the newest
          state sample behind the plan. In lockstep also plant/step/request.

This module is the shell: it declares the bus side and hands the inputs to the node's logic
(:class:`htmpc.node.logic.ControlLogic`) through the engine its runner selects: real time
(:mod:`htmpc.node.control_thread`) or lockstep (:mod:`htmpc.node.lockstep_control`). :func:`main` builds
the controller (:func:`build_controller`) and passes it in.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Protocol

from htmpc.controller import HTMPC
from htmpc.node.config import HTMPCNodeConfig
from htmpc.node.control_thread import RealTimeControl
from htmpc.node.lockstep_control import LockstepControl
from htmpc.node.logic import ControlInputs, ControlLogic, StatusReport, VelocityCommand
from htmpc_stack.launch import node_main
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseOdometry,
    BasePose,
    BaseTwistCommand,
    ControllerStatus,
    NodeStatus,
    PlanCommand,
    PlantStepRequest,
    TaskWindow,
)
from htmpc_stack.node import Node
from htmpc_stack.runtime import InstantGate


class ControlEngine(Protocol):
    """What the shell needs of its engine (real time or lockstep)."""

    def tick(self) -> None: ...
    def shutdown(self) -> None: ...
    def now_ns(self) -> int: ...
    def degraded(self) -> bool: ...
    def on_arm_state(self, message: object) -> None: ...
    def on_input(self, message: object) -> None: ...


def build_controller(config: HTMPCNodeConfig) -> HTMPC:
    """The node's controller, its ``prepare`` windows compiled (cached on disk) and solved once."""
    controller = HTMPC(config.controller_config())
    for kinds in config.prepare:
        controller.warm_up(kinds)
    return controller


class HTMPCNode(Node):
    """The controller node (see the module docstring) around a built ``controller``.

    Build the controller (:func:`build_controller`) before the node, so that its liveliness token appears
    only once it can solve without compiling.
    """

    waits_for_instants = True  # in lockstep, each tick serves one simulated instant (or step request)

    def __init__(self, config: HTMPCNodeConfig, controller: HTMPC) -> None:
        self._engine: ControlEngine | None = None
        super().__init__(config)
        self.config: HTMPCNodeConfig = config
        keys = self.keys
        self._pose = self.subscribe(keys.state_base_pose, BasePose, self._on_input)
        self._arm = self.subscribe(keys.state_arm_joints, ArmJointState, self._on_arm_state)
        self._odom = self.subscribe(keys.state_base_odom, BaseOdometry, self._on_input)
        self._window_in = self.subscribe(keys.plan_tasks, TaskWindow, self._on_input)
        self._devices = {name: self.subscribe(keys.status(name), NodeStatus) for name in config.device_nodes}
        self._resume_lock = threading.Lock()
        self._resumes = 0
        self._reported_hold: str | None = None
        self.subscribe(keys.plan_command, PlanCommand, self._on_plan_command)
        self._arm_cmd = self.publisher(keys.cmd_arm_joint_velocity, ArmJointVelocityCommand, express=True)
        self._base_cmd = self.publisher(keys.cmd_base_twist, BaseTwistCommand, express=True)
        self._status_out = self.publisher(keys.ctrl_status, ControllerStatus)
        # Controller time 0: the start in real time, the start of simulated time in lockstep.
        epoch_ns = self.runner.select(realtime=time.time_ns, lockstep=lambda: 0)
        self.logic = ControlLogic(controller, config.control_settings(), epoch_ns, self.log)
        engine: ControlEngine = self.runner.select(realtime=self._real_time, lockstep=self._lockstep)
        self._engine = engine

    def _real_time(self) -> ControlEngine:
        return RealTimeControl(self.logic, self.config, inputs=self._inputs, publish_command=self._publish_command,
                               publish_status=self._publish_status_report, log=self.log)

    def _lockstep(self) -> ControlEngine:
        requests = self.publisher(self.keys.plant_step_request, PlantStepRequest, express=True)

        def request_step(instant_ns: int) -> None:
            requests.publish(duration_ns=self.config.instant_ns, commands_stamp_ns=instant_ns)

        return LockstepControl(self.logic, self.config, gate=InstantGate(lambda: self.stopping),
                               messages=self._inputs, publish_command=self._publish_command,
                               publish_status=self._publish_status_report, request_step=request_step,
                               stopping=lambda: self.stopping, log=self.log)

    # ----------------------------------------------------------------------------------------------
    @property
    def rejected_inputs(self) -> int:
        """Valid messages the controller could not use (a state outside its bounds, an unreachable task)."""
        return self.logic.rejected_inputs

    @property
    def fallback_count(self) -> int:
        """Control steps not served by a fresh HTMPC solution, since start."""
        return self.logic.fallback_count

    def now_ns(self) -> int:
        """Stack clock: simulated time (the instant being served) in lockstep, wall time otherwise [ns]."""
        return time.time_ns() if self._engine is None else self._engine.now_ns()

    def degraded(self) -> bool:
        """A fault is active, or a fallback happened since the last NodeStatus."""
        return self._engine is not None and self._engine.degraded()

    def step(self) -> None:
        if self._engine is not None:
            self._engine.tick()
        hold = self.logic.hold.detail
        if hold != self._reported_hold:  # a hold, its end or a refused resume: the NodeStatus now, not in a period
            self._reported_hold = hold
            self.request_status()

    def on_shutdown(self) -> None:
        if self._engine is not None:
            self._engine.shutdown()

    # ----------------------------------------------------------------------------------------------
    def status_detail(self) -> str | None:
        """The hold on a second source of an input, in words, while it lasts."""
        return self.logic.hold.detail

    def _on_plan_command(self, command: PlanCommand) -> None:
        """Zenoh's thread: count an operator's resume."""
        if command.command == "resume":
            with self._resume_lock:
                self._resumes += 1

    def _inputs(self) -> ControlInputs:
        pose, arm, odom = self._pose.snapshot(), self._arm.snapshot(), self._odom.snapshot()
        conflicts = (pose.conflict, arm.conflict, odom.conflict, self._window_in.conflict())
        with self._resume_lock:
            resumes = self._resumes
        return ControlInputs(pose, arm, odom, self._window_in.get(), device_faults=self._device_faults(),
                             source_conflict=next((c for c in conflicts if c is not None), None), resumes=resumes)

    def _device_faults(self) -> dict[str, str]:
        """The hardware drivers whose newest NodeStatus reports a device fault (degraded, with words) or that
        are stopping: name -> why."""
        faults = {}
        for name, inbox in self._devices.items():
            status = inbox.get()
            if status is None:
                continue
            if status.state == "stopping":
                faults[name] = "the driver is stopping"
            elif status.state == "degraded" and status.detail is not None:
                faults[name] = status.detail
        return faults

    def _on_arm_state(self, message: ArmJointState) -> None:
        if self._engine is not None:
            self._engine.on_arm_state(message)

    def _on_input(self, message: object) -> None:
        if self._engine is not None:
            self._engine.on_input(message)

    def _publish_command(self, command: VelocityCommand) -> None:
        vx, vy, wz = command.twist
        self._arm_cmd.publish(qd=command.qd, source_stamp_ns=command.source_stamp_ns)
        self._base_cmd.publish(vx=vx, vy=vy, wz=wz, source_stamp_ns=command.source_stamp_ns)

    def _publish_status_report(self, report: StatusReport) -> None:
        self._status_out.publish(**report.fields())


def main(argv: list[str] | None = None) -> int:
    return node_main("HTMPC controller node: task window and state in, velocity commands out.", "htmpc",
                     HTMPCNodeConfig, lambda config: HTMPCNode(config, build_controller(config)), argv)


if __name__ == "__main__":
    sys.exit(main())
