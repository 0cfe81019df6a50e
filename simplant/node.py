"""The simulated plant as a stack process: :class:`simplant.Plant` on the bus, in real time or in lockstep.

Run: ``python -m simplant.node --profile sim``. Only the ``sim`` backends of the drivers and
the motion-capture bridge talk to it, over the plant keys (see :mod:`htmpc_stack.keys`):

- in: ``plant/cmd/arm`` (ArmJointVelocityCommand [rad/s]), ``plant/cmd/base`` (BaseTwistCommand in the
  base frame, turned into world rates with the current yaw), each held for ``command_timeout_s`` of
  plant time and then zero, like the hardware's own command timeouts; in lockstep ``plant/step/request``.
- out, every tick: ``plant/state/arm`` (ArmJointState), ``plant/state/base`` (PlantBaseState); at
  ``bodies_rate_hz``: ``plant/bodies/<name>`` (TrackedBody) for the people and objects; on the stack key
  ``state/epoch/<name>`` (StateEpoch) its epoch, new at each start: every tick for the first
  ``EPOCH_BURST_S``, then once a second, so a planner learns that a restarted plant reset the world
  (before the new state reaches it through the drivers) and that its readings start at ``since_ns``; in lockstep
  ``plant/step/ack`` after the state of the stepped time. A lockstep driver sends one request, waits
  for its ack, then sends the next; it may repeat an unacknowledged request (same seq and stamp), which
  is acknowledged again but stepped once. A request with ``commands_stamp_ns`` waits until both plant
  commands carry at least that stamp (the drivers stamp them with the controller's command stamp), so the
  step applies exactly the commands computed for its instant, whatever the order messages arrive in.

Real time: each tick of the ``rate_hz`` loop steps ``1 / (rate_hz * timestep_s)`` physics steps, more
after a late tick so that simulated time keeps up with the wall clock (a stall longer than
``MAX_CATCH_UP_S`` is dropped, not replayed in a burst), and messages are stamped with wall time.
Lockstep: physics advances only on step requests, served as they arrive (the loop republishes the
current state at ``rate_hz`` while none comes, for nodes that join late), and the stack clock (stamps,
acks) is the simulated time, ``steps * timestep`` from 0, exact in integer nanoseconds.
Commands that fail decoding (NaN, wrong shape, implausible values) are rejected and counted by the
bus layer and never reach MuJoCo; plausible values beyond the velocity bounds are clipped by the Plant.
"""

from __future__ import annotations

import contextlib
import logging
import math
import secrets
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from htmpc_stack.launch import node_main
from htmpc_stack.messages import (
    ArmJointState,
    ArmJointVelocityCommand,
    BaseTwistCommand,
    MessageError,
    PlantBaseState,
    PlantStepAck,
    PlantStepRequest,
    StateEpoch,
    TrackedBody,
)
from htmpc_stack.node import Node, NodeConfig, Publisher
from htmpc_stack.runtime import InstantGate
from simplant.config import PlantConfig
from simplant.errors import PlantError
from simplant.logic import (
    COMMAND_WAIT_S,
    MAX_CATCH_UP_S,
    EpochAnnouncements,
    HeldCommand,
    RealTimeSteps,
    StepRequests,
    plant_command,
)
from simplant.plant import Plant
from simplant.robot_model import BASE_BODY
from stackbase.checks import Boolean, Number
from stackbase.errors import SettingError
from stackbase.settings import setting
from stackbase.units import NS_PER_S

__all__ = ["COMMAND_WAIT_S", "MAX_CATCH_UP_S", "HeldCommand", "SimplantConfig", "SimplantNode", "main"]
from simplant.viewer import launch_viewer

if TYPE_CHECKING:
    import mujoco.viewer


@dataclass(frozen=True, kw_only=True)
class SimplantConfig(NodeConfig):
    """Settings of the plant process; all have defaults (``settings: {}`` runs 500 Hz physics in real time).

    ``rate_hz``: in real time each tick steps a whole number of physics steps, in lockstep it is how often step
    requests are served.
    """

    rate_hz: float = 250.0
    timestep_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 0.002, "physics step")
    lockstep: bool = setting(Boolean(), False, "advance only on plant/step/request")
    viewer: bool = setting(Boolean(), False, "open the MuJoCo viewer if a display exists")
    scene: bool = setting(Boolean(), True, "add the delivery scene (chairs, people)")
    bodies_rate_hz: float = setting(Number(lo=0.0, lo_open=True, unit="Hz"), 100.0,
                                    "publication rate of the world bodies")
    command_timeout_s: float = setting(Number(lo=0.0, lo_open=True, unit="s"), 0.5,
                                       "an actuator command older than this, in plant time, is replaced by zero")

    def _check(self) -> None:
        self.plant_config()  # raises PlantError for a timestep the plant cannot take
        if abs(self.timestep_s * NS_PER_S - self.timestep_ns) > 1e-6:
            raise SettingError("timestep_s", f"{self.timestep_s!r}: must be a whole number of nanoseconds")
        ratio = 1.0 / (self.rate_hz * self.timestep_s)
        if not self.lockstep and (round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9):
            raise SettingError(
                "rate_hz", f"{self.rate_hz!r}: a real-time tick must be a whole number of {self.timestep_s} s "
                f"physics steps, e.g. rate_hz {1 / self.timestep_s:g}, {1 / (2 * self.timestep_s):g} "
                f"or {1 / (5 * self.timestep_s):g}"
            )

    @property
    def timestep_ns(self) -> int:
        """Physics step [ns]."""
        return round(self.timestep_s * NS_PER_S)

    @property
    def steps_per_tick(self) -> int:
        """Physics steps per real-time tick."""
        return round(1.0 / (self.rate_hz * self.timestep_s))

    def plant_config(self) -> PlantConfig:
        """The configuration of the simulated plant (noise-free: measurement noise is the sim backends' job)."""
        return PlantConfig(timestep_s=self.timestep_s, scene=self.scene)


class _RealTimeStepping:
    """Real time: each tick steps the physics due on the wall clock; nothing to acknowledge."""

    def __init__(self, config: SimplantConfig, log: logging.Logger) -> None:
        self._steps = RealTimeSteps(config.rate_hz, config.steps_per_tick, log)
        self.rejected_requests = 0

    def wait(self) -> None:
        """The runner paces the ticks."""

    def due(self) -> tuple[int, PlantStepRequest | None]:
        return self._steps.due(time.monotonic()), None


class _LockstepStepping:
    """Lockstep: step requests are served as they arrive (the tick waits for one, at most a period: idle,
    the loop republishes the state at ``rate_hz``) once the commands of their instant are in."""

    def __init__(self, node: SimplantNode, config: SimplantConfig, log: logging.Logger) -> None:
        self._node = node
        self._period_s = 1.0 / config.rate_hz
        self._requests = StepRequests(config.timestep_ns, log)
        self.gate = InstantGate(lambda: node.stopping)
        self.inbox = node.subscribe(node.keys.plant_step_request, PlantStepRequest, self.gate.notify)
        self.acks = node.publisher(node.keys.plant_step_ack, PlantStepAck, express=True)

    @property
    def rejected_requests(self) -> int:
        return self._requests.rejected

    def wait(self) -> None:
        self.gate.wait(lambda: self._requests.pending(self.inbox.get(), self._node.commands_stamp_ns()),
                       self._period_s)

    def due(self) -> tuple[int, PlantStepRequest | None]:
        return self._requests.due(self.inbox.get(), self._node.commands_stamp_ns(), time.monotonic())


class SimplantNode(Node):
    """The plant process (see the module docstring)."""

    waits_for_instants = True  # in lockstep, each tick serves the step request that arrived

    config: SimplantConfig

    def __init__(self, config: SimplantConfig) -> None:
        # Before the session opens: a bad configuration fails without touching the bus.
        self._plant = Plant(config.plant_config())
        self._timestep_ns = config.timestep_ns
        self._steps = 0
        self._implausible_states = 0
        self._stepping: _RealTimeStepping | _LockstepStepping | None = None
        self._clock_ns: Callable[[], int] = time.time_ns
        super().__init__(config)
        keys = self.keys
        self._arm_in = self.subscribe(keys.plant_cmd_arm, ArmJointVelocityCommand, self._on_arrival)
        self._base_in = self.subscribe(keys.plant_cmd_base, BaseTwistCommand, self._on_arrival)
        self._arm_command: HeldCommand[ArmJointVelocityCommand] = HeldCommand(
            keys.plant_cmd_arm, config.command_timeout_s, self.log)
        self._base_command: HeldCommand[BaseTwistCommand] = HeldCommand(
            keys.plant_cmd_base, config.command_timeout_s, self.log)
        self._arm_state = self.publisher(keys.plant_state_arm, ArmJointState)
        self._base_state = self.publisher(keys.plant_state_base, PlantBaseState)
        world_bodies = [name for name in self._plant.bodies() if name != BASE_BODY]  # the base is on plant/state/base
        self._bodies = {name: self.publisher(keys.plant_body(name), TrackedBody) for name in world_bodies}
        self._bodies_period_s = 1.0 / config.bodies_rate_hz
        self._bodies_due_s = time.monotonic()

        def realtime() -> _RealTimeStepping | _LockstepStepping:
            return _RealTimeStepping(config, self.log)

        def lockstep() -> _RealTimeStepping | _LockstepStepping:
            self._clock_ns = lambda: self.sim_time_ns  # the stack clock is simulated time
            return _LockstepStepping(self, config, self.log)

        self._stepping = self.runner.select(realtime=realtime, lockstep=lockstep)
        self._epoch_out = self.publisher(keys.state_epoch(config.name), StateEpoch, express=True)
        self._epoch: dict[str, Any] = {
            "source": config.name, "epoch": f"e{secrets.token_hex(6)}", "since_ns": self.now_ns(),
            "reason": "plant started: the simulated world is at its initial state"}
        self._announcements = EpochAnnouncements(time.monotonic())
        self._viewer = self._open_viewer() if config.viewer else None
        mode = "lockstep" if isinstance(self._stepping, _LockstepStepping) else (
            f"real time, {config.steps_per_tick} steps per tick")
        self.log.info("plant ready: %g s timestep, %s; epoch %s", config.timestep_s, mode, self._epoch["epoch"])

    @property
    def plant(self) -> Plant:
        """The simulated plant; read it only from the loop thread or once the node has stopped."""
        return self._plant

    @property
    def sim_time_ns(self) -> int:
        """Simulated time since start [ns]: physics steps times the timestep, exact."""
        return self._steps * self._timestep_ns

    @property
    def dropped_messages(self) -> int:
        """Rejected payloads, plus step requests rejected or overwritten before they were served."""
        rejected = 0 if self._stepping is None else self._stepping.rejected_requests
        return super().dropped_messages + rejected

    def now_ns(self) -> int:
        """Stack clock: the simulated time in lockstep, wall time in real time [ns]."""
        return self._clock_ns()

    def commands_stamp_ns(self) -> int:
        """The older stamp of the two plant commands received [ns]; -1 while one is missing."""
        arm, base = self._arm_in.get(), self._base_in.get()
        return -1 if arm is None or base is None else min(arm.stamp_ns, base.stamp_ns)

    def step(self) -> None:
        stepping = self._stepping
        if stepping is None:
            return
        stepping.wait()  # lockstep: a request (or the commands it waits for) ends the wait at once
        steps, request = stepping.due()
        now_s = time.monotonic()
        if self._announcements.due(now_s):
            self._epoch_out.publish(**self._epoch)  # before the state, so that it never trails it
        if steps:
            self._advance(steps)
        self._publish_state()
        if now_s >= self._bodies_due_s:
            self._publish_bodies()
            self._bodies_due_s = max(self._bodies_due_s + self._bodies_period_s, now_s)
        if request is not None and isinstance(stepping, _LockstepStepping):
            stepping.acks.publish(request_seq=request.seq)
        self._sync_viewer()

    def on_shutdown(self) -> None:
        if self._viewer is not None:
            self._viewer.close()

    def _on_arrival(self, message: object) -> None:
        """Zenoh thread: a command arrived; wake a lockstep tick waiting for it."""
        if isinstance(self._stepping, _LockstepStepping):
            self._stepping.gate.notify(message)

    # Stepping.
    def _advance(self, steps: int) -> None:
        """Apply the held commands and step the physics ``steps`` times."""
        with self._viewer.lock() if self._viewer is not None else contextlib.nullcontext():
            self._plant.apply_velocity_command(self._velocity_command())
            self._plant.step(steps)
        self._steps += steps

    def _velocity_command(self) -> NDArray[np.float64]:
        """The plant's 9-DoF command: world base rates from the base-frame twist, then the joint rates."""
        now_s = self.sim_time_ns / NS_PER_S
        base = self._base_command.current(self._base_in.get(), now_s)
        arm = self._arm_command.current(self._arm_in.get(), now_s)
        return plant_command(base, arm, float(self._plant.base_pose()[2]))

    # Publication.
    def _publish_state(self) -> None:
        arm = self._plant.arm_joint_state()
        x, y, yaw = self._plant.base_pose()
        vx, vy, wz = self._plant.base_twist_body()
        stamp_ns = self.now_ns()
        self._publish(self._arm_state, stamp_ns=stamp_ns, q=arm.q, qd=arm.v)
        self._publish(
            self._base_state, stamp_ns=stamp_ns, x=x, y=y, yaw=math.remainder(yaw, math.tau), vx=vx, vy=vy, wz=wz
        )

    def _publish_bodies(self) -> None:
        stamp_ns = self.now_ns()
        for name, (position, quaternion) in self._plant.bodies().items():
            if name in self._bodies:
                fields = {"name": name, "position": position, "quaternion": quaternion}
                self._publish(self._bodies[name], stamp_ns=stamp_ns, **fields)

    def _publish(self, publisher: Publisher[Any], **fields: Any) -> None:
        """Publish the plant's truth; an implausible value (a physics blow-up) is logged, not sent."""
        try:
            publisher.publish(**fields)
        except MessageError as error:
            self._implausible_states += 1
            if math.log2(self._implausible_states).is_integer():  # 1st, 2nd, 4th, ...: never a flood
                self.log.warning("implausible state not published (%d so far): %s", self._implausible_states, error)

    # Viewer.
    def _open_viewer(self) -> mujoco.viewer.Handle | None:
        try:
            viewer = launch_viewer(self._plant)
        except PlantError as error:
            self.log.warning("viewer requested, but %s", error)
            return None
        self.log.info("viewer open")
        return viewer

    def _sync_viewer(self) -> None:
        if self._viewer is None:
            return
        if not self._viewer.is_running():
            self.log.info("viewer closed: the plant continues headless")
            self._viewer = None
            return
        self._viewer.sync()


def main(argv: list[str] | None = None) -> int:
    return node_main("MuJoCo plant of the mobile manipulator", "simplant", SimplantConfig, SimplantNode, argv)


if __name__ == "__main__":
    sys.exit(main())
