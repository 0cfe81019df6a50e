"""The simulated plant as a stack process: :class:`simplant.Plant` on the bus, in real time or in lockstep.

Run: ``python -m simplant.node --profile profiles/sim.yaml``. Only the ``sim`` backends of the drivers and
the motion-capture bridge talk to it, over the plant keys (see :mod:`htmpc_stack.keys`):

- in: ``plant/cmd/arm`` (ArmJointVelocityCommand [rad/s]), ``plant/cmd/base`` (BaseTwistCommand in the
  base frame, turned into world rates with the current yaw), each held for ``command_timeout_s`` of
  plant time and then zero, like the hardware's own command timeouts; in lockstep ``plant/step/request``.
- out, every tick: ``plant/state/arm`` (ArmJointState), ``plant/state/base`` (PlantBaseState); at
  ``bodies_rate_hz``: ``plant/bodies/<name>`` (TrackedBody) for the people and objects; in lockstep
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
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic

import numpy as np
from numpy.typing import NDArray

from htmpc_stack.launch import node_main
from htmpc_stack.messages import (
    TAU,
    ArmJointState,
    ArmJointVelocityCommand,
    BaseTwistCommand,
    M,
    MessageError,
    PlantBaseState,
    PlantStepAck,
    PlantStepRequest,
    TrackedBody,
)
from htmpc_stack.node import Latest, Node, NodeConfig, Publisher
from mm_description.frames import body_twist_to_world_rates
from simplant.config import PlantConfig
from simplant.errors import PlantError
from simplant.plant import Plant
from simplant.robot import NUM_BASE_DOF, NUM_DOF
from simplant.robot_model import BASE_BODY
from simplant.viewer import launch_viewer

if TYPE_CHECKING:
    import mujoco.viewer

NS_PER_S = 1_000_000_000
COMMAND_WAIT_S = 2.0
"""Lockstep: how long a step request waits for the commands of its instant (``commands_stamp_ns``) [s]."""
MAX_CATCH_UP_S = 0.25
"""Real time: the longest stall a late loop catches up on at once (a few ms of physics); beyond, the time is
dropped: a process that was stopped or frozen resumes where it was instead of replaying seconds."""


@dataclass(frozen=True, kw_only=True)
class SimplantConfig(NodeConfig):
    """Settings of the plant process; all have defaults (``settings: {}`` runs 500 Hz physics in real time).

    rate_hz: loop rate [Hz]; in real time each tick steps a whole number of physics steps, in lockstep
        it is how often step requests are served. timestep_s: physics step [s]. lockstep: advance only
        on ``plant/step/request``. viewer: open the MuJoCo viewer if a display exists. scene: add the
        delivery scene (chairs, people). bodies_rate_hz: publication rate of the world bodies [Hz].
        command_timeout_s: an actuator command older than this, in plant time, is replaced by zero [s].
    """

    rate_hz: float = 250.0
    timestep_s: float = 0.002
    lockstep: bool = False
    viewer: bool = False
    scene: bool = True
    bodies_rate_hz: float = 100.0
    command_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("lockstep", "viewer", "scene"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} {getattr(self, name)!r}: expected true or false")
        for name in ("bodies_rate_hz", "command_timeout_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < math.inf:
                raise ValueError(f"{name} {value!r}: expected a finite number > 0")
        self.plant_config()  # raises PlantError (a ValueError) for a bad timestep
        if abs(self.timestep_s * NS_PER_S - self.timestep_ns) > 1e-6:
            raise ValueError(f"timestep_s {self.timestep_s!r}: must be a whole number of nanoseconds")
        ratio = 1.0 / (self.rate_hz * self.timestep_s)
        if not self.lockstep and (round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9):
            raise ValueError(
                f"rate_hz {self.rate_hz!r}: a real-time tick must be a whole number of {self.timestep_s} s "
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


class HeldCommand(Generic[M]):
    """The newest command of one plant key, held for ``timeout_s`` [s] of plant time, then None.

    Plant time, not wall time, so that lockstep runs behave the same however fast they go.
    """

    def __init__(self, inbox: Latest[M], timeout_s: float, log: logging.Logger) -> None:
        self._inbox = inbox
        self._timeout_s = timeout_s
        self._log = log
        self._last: M | None = None
        self._since_s = 0.0
        self._expired = False

    @property
    def newest_stamp_ns(self) -> int:
        """Stamp of the newest command received [ns], or -1 before the first."""
        command = self._inbox.get()
        return -1 if command is None else command.stamp_ns

    def current(self, now_s: float) -> M | None:
        """The command to execute at plant time ``now_s`` [s], or None (zero velocity)."""
        command = self._inbox.get()
        if command is None:
            return None
        if command is not self._last:
            self._last, self._since_s = command, now_s
        expired = now_s - self._since_s > self._timeout_s
        if expired and not self._expired:
            self._log.warning(
                "no command on %s for %.3f s of plant time: holding zero", self._inbox.key, self._timeout_s
            )
        elif self._expired and not expired:
            self._log.info("commands on %s resumed", self._inbox.key)
        self._expired = expired
        return None if expired else command


class SimplantNode(Node):
    """The plant process (see the module docstring)."""

    config: SimplantConfig

    def __init__(self, config: SimplantConfig) -> None:
        # Before the session opens: a bad configuration fails without touching the bus, and the clock
        # (used by the base class to stamp its first status) is ready.
        self._plant = Plant(config.plant_config())
        self._lockstep = config.lockstep
        self._timestep_ns = config.timestep_ns
        self._steps = 0
        self._ticks_stepped = 0  # real time: ticks of physics stepped since the first tick
        self._epoch_s: float | None = None  # real time: half a period before the first tick [s, monotonic]
        self._rejected_requests = 0
        self._implausible_states = 0
        super().__init__(config)
        keys = self.keys
        self._arrivals = threading.Condition()  # lockstep: requests and commands wake the loop
        wake = self._on_arrival if config.lockstep else None
        self._arm_command = HeldCommand(
            self.subscribe(keys.plant_cmd_arm, ArmJointVelocityCommand, wake), config.command_timeout_s, self.log
        )
        self._base_command = HeldCommand(
            self.subscribe(keys.plant_cmd_base, BaseTwistCommand, wake), config.command_timeout_s, self.log
        )
        self._arm_state = self.publisher(keys.plant_state_arm, ArmJointState)
        self._base_state = self.publisher(keys.plant_state_base, PlantBaseState)
        world_bodies = [name for name in self._plant.bodies() if name != BASE_BODY]  # the base is on plant/state/base
        self._bodies = {name: self.publisher(keys.plant_body(name), TrackedBody) for name in world_bodies}
        self._bodies_period_s = 1.0 / config.bodies_rate_hz
        self._bodies_due_s = time.monotonic()
        self._steps_due: Callable[[], tuple[int, PlantStepRequest | None]]
        if config.lockstep:
            self._requests = self.subscribe(keys.plant_step_request, PlantStepRequest, wake)
            self.paced = False  # served on arrival; idle, the loop republishes the state at rate_hz
            self._acks = self.publisher(keys.plant_step_ack, PlantStepAck, express=True)
            self._last_request: PlantStepRequest | None = None  # the newest request seen
            self._served_request: PlantStepRequest | None = None  # the newest request stepped
            self._barrier_since_s: float | None = None  # when the request now waiting for its commands came
            self._steps_due = self._requested_steps
        else:
            self._steps_due = self._real_time_steps
        self._viewer = self._open_viewer() if config.viewer else None
        mode = "lockstep" if config.lockstep else f"real time, {config.steps_per_tick} steps per tick"
        self.log.info("plant ready: %g s timestep, %s", config.timestep_s, mode)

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
        return super().dropped_messages + self._rejected_requests

    def now_ns(self) -> int:
        """Stack clock: the simulated time in lockstep, wall time in real time [ns]."""
        return self.sim_time_ns if self._lockstep else time.time_ns()

    def step(self) -> None:
        if self._lockstep:
            with self._arrivals:  # a request (or the commands it waits for) ends the wait at once
                self._arrivals.wait_for(self._request_pending, timeout=1.0 / self.config.rate_hz)
        steps, request = self._steps_due()
        if steps:
            self._advance(steps)
        self._publish_state()
        now_s = time.monotonic()
        if now_s >= self._bodies_due_s:
            self._publish_bodies()
            self._bodies_due_s = max(self._bodies_due_s + self._bodies_period_s, now_s)
        if request is not None:
            self._acks.publish(request_seq=request.seq)
        self._sync_viewer()

    def on_shutdown(self) -> None:
        if self._viewer is not None:
            self._viewer.close()

    # Stepping.
    def _real_time_steps(self) -> tuple[int, PlantStepRequest | None]:
        """One tick of physics steps per tick of the wall clock since the first, including ticks missed."""
        period_s = 1.0 / self.config.rate_hz
        now_s = time.monotonic()
        if self._epoch_s is None:
            self._epoch_s = now_s - 0.5 * period_s  # ticks wake up late by less than half a period
        ticks = math.floor((now_s - self._epoch_s) / period_s) + 1 - self._ticks_stepped
        if (ticks - 1) * period_s > MAX_CATCH_UP_S:
            self.log.warning("the loop stalled for %.0f ms: simulated time drops it", 1e3 * (ticks - 1) * period_s)
            self._epoch_s += (ticks - 1) * period_s
            ticks = 1
        self._ticks_stepped += ticks
        return ticks * self.config.steps_per_tick, None

    def _requested_steps(self) -> tuple[int, PlantStepRequest | None]:
        """The steps of the newest step request not served yet and the request to ack.

        (0, None) if there is none or it is invalid. A repeat of the request served last (same seq and
        stamp: a retry, e.g. while discovery completes) is acknowledged again without stepping.
        """
        request = self._requests.get()
        if request is None or request is self._last_request:
            return 0, None
        if not self._commands_arrived(request):
            return 0, None
        previous, self._last_request = self._last_request, request
        served = self._served_request
        if served is not None and (request.seq, request.stamp_ns) == (served.seq, served.stamp_ns):
            return 0, request
        if previous is not None and request.seq > previous.seq + 1:
            overwritten = request.seq - previous.seq - 1
            self._rejected_requests += overwritten
            self.log.warning(
                "%d step request(s) overwritten before they were served (seq %d, then %d): "
                "a lockstep driver must wait for each ack",
                overwritten,
                previous.seq,
                request.seq,
            )
        steps, remainder = divmod(request.duration_ns, self._timestep_ns)
        if remainder:
            self._rejected_requests += 1
            self.log.warning(
                "step request %d rejected: %d ns is not a multiple of the %d ns timestep",
                request.seq,
                request.duration_ns,
                self._timestep_ns,
            )
            return 0, None
        self._served_request = request
        return steps, request

    def _request_pending(self) -> bool:
        """Lockstep: a step request not seen yet is in, and the commands it waits for (if any)."""
        request = self._requests.get()
        if request is None or request is self._last_request:
            return False
        return request.commands_stamp_ns == 0 or min(
            self._arm_command.newest_stamp_ns, self._base_command.newest_stamp_ns) >= request.commands_stamp_ns

    def _on_arrival(self, _message: object) -> None:
        """Zenoh thread (lockstep): a step request or a command arrived; wake the loop."""
        with self._arrivals:
            self._arrivals.notify_all()

    def _commands_arrived(self, request: PlantStepRequest) -> bool:
        """Whether both plant commands are stamped at least ``request.commands_stamp_ns`` (the commands for the
        instant being stepped have arrived); after ``COMMAND_WAIT_S`` of waiting the request is served anyway
        with the commands held, and a warning says so (the run is then no longer deterministic)."""
        if request.commands_stamp_ns == 0 or min(
                self._arm_command.newest_stamp_ns, self._base_command.newest_stamp_ns) >= request.commands_stamp_ns:
            self._barrier_since_s = None
            return True
        now_s = time.monotonic()
        if self._barrier_since_s is None:
            self._barrier_since_s = now_s
        if now_s - self._barrier_since_s < COMMAND_WAIT_S:
            return False
        self.log.warning("step request %d: no commands stamped %d ns within %.1f s; stepping with the commands held",
                         request.seq, request.commands_stamp_ns, COMMAND_WAIT_S)
        self._barrier_since_s = None
        return True

    def _advance(self, steps: int) -> None:
        """Apply the held commands and step the physics ``steps`` times."""
        with self._viewer.lock() if self._viewer is not None else contextlib.nullcontext():
            self._plant.apply_velocity_command(self._velocity_command())
            self._plant.step(steps)
        self._steps += steps

    def _velocity_command(self) -> NDArray[np.float64]:
        """The plant's 9-DoF command: world base rates from the base-frame twist, then the joint rates."""
        now_s = self.sim_time_ns / NS_PER_S
        command = np.zeros(NUM_DOF)
        base = self._base_command.current(now_s)
        if base is not None:
            yaw = float(self._plant.base_pose()[2])
            command[:NUM_BASE_DOF] = body_twist_to_world_rates((base.vx, base.vy, base.wz), yaw)
        arm = self._arm_command.current(now_s)
        if arm is not None:
            command[NUM_BASE_DOF:] = arm.qd
        return command

    # Publication.
    def _publish_state(self) -> None:
        arm = self._plant.arm_joint_state()
        x, y, yaw = self._plant.base_pose()
        vx, vy, wz = self._plant.base_twist_body()
        stamp_ns = self.now_ns()
        self._publish(self._arm_state, stamp_ns=stamp_ns, q=arm.q, qd=arm.v)
        self._publish(
            self._base_state, stamp_ns=stamp_ns, x=x, y=y, yaw=math.remainder(yaw, TAU), vx=vx, vy=vy, wz=wz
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
