"""The plant process's decisions, apart from the physics: held commands, when to step, what to apply.

No bus, no clock, no threads: every call gets the time (plant time or the monotonic clock, as named) and
the newest messages; the shell (:mod:`simplant.node`) owns the :class:`simplant.Plant` and the bus.
"""

from __future__ import annotations

import logging
import math
from typing import Generic

import numpy as np
from numpy.typing import NDArray

from htmpc_stack.messages import ArmJointVelocityCommand, BaseTwistCommand, M, PlantStepRequest
from mm_description.frames import body_twist_to_world_rates
from simplant.robot import NUM_BASE_DOF, NUM_DOF

COMMAND_WAIT_S = 2.0
"""Lockstep: how long a step request waits for the commands of its instant (``commands_stamp_ns``) [s]."""
MAX_CATCH_UP_S = 0.25
"""Real time: the longest stall a late loop catches up on at once (a few ms of physics); beyond, the time is
dropped: a process that was stopped or frozen resumes where it was instead of replaying seconds."""


EPOCH_BURST_S = 2.0
"""How long after start the plant announces its epoch at every tick, so that a planner learns of a restart
before it acts on the new state; afterwards once every :data:`EPOCH_PERIOD_S` [s]."""
EPOCH_PERIOD_S = 1.0
"""Period of the epoch announcement after the burst, for nodes that join late [s]."""


class EpochAnnouncements:
    """When the plant announces its epoch (``StateEpoch``): every tick during the first ``EPOCH_BURST_S`` after
    ``start_s``, then every ``EPOCH_PERIOD_S`` [s, monotonic]."""

    def __init__(self, start_s: float) -> None:
        self._start_s = start_s
        self._next_s = start_s

    def due(self, now_s: float) -> bool:
        """Whether to announce at ``now_s`` [s, monotonic]."""
        if now_s - self._start_s >= EPOCH_BURST_S and now_s < self._next_s:
            return False
        self._next_s = now_s + EPOCH_PERIOD_S
        return True


class HeldCommand(Generic[M]):
    """The newest command of one plant key, held for ``timeout_s`` [s] of plant time, then None.

    Plant time, not wall time, so that lockstep runs behave the same however fast they go.
    """

    def __init__(self, what: str, timeout_s: float, log: logging.Logger) -> None:
        self._what = what
        self._timeout_s = timeout_s
        self._log = log
        self._last: M | None = None
        self._since_s = 0.0
        self._expired = False

    def current(self, command: M | None, now_s: float) -> M | None:
        """The command to execute at plant time ``now_s`` [s] given the newest one received, or None (zero)."""
        if command is None:
            return None
        if command is not self._last:
            self._last, self._since_s = command, now_s
        expired = now_s - self._since_s > self._timeout_s
        if expired and not self._expired:
            self._log.warning("no command on %s for %.3f s of plant time: holding zero", self._what, self._timeout_s)
        elif self._expired and not expired:
            self._log.info("commands on %s resumed", self._what)
        self._expired = expired
        return None if expired else command


def plant_command(base: BaseTwistCommand | None, arm: ArmJointVelocityCommand | None,
                  yaw: float) -> NDArray[np.float64]:
    """The plant's 9-DoF command: world base rates from the base-frame twist at ``yaw`` [rad], then the joint
    rates; zero for a command that is not held."""
    command = np.zeros(NUM_DOF)
    if base is not None:
        command[:NUM_BASE_DOF] = body_twist_to_world_rates((base.vx, base.vy, base.wz), yaw)
    if arm is not None:
        command[NUM_BASE_DOF:] = arm.qd
    return command


class RealTimeSteps:
    """Real time: one tick of physics steps per tick of the wall clock since the first, including ticks missed
    (a stall beyond ``MAX_CATCH_UP_S`` is dropped)."""

    def __init__(self, rate_hz: float, steps_per_tick: int, log: logging.Logger) -> None:
        self.period_s = 1.0 / rate_hz
        self.steps_per_tick = steps_per_tick
        self._log = log
        self._epoch_s: float | None = None  # half a period before the first tick [s, monotonic]
        self._ticks_stepped = 0

    def due(self, now_s: float) -> int:
        """Physics steps due at ``now_s`` [s, monotonic]."""
        period_s = self.period_s
        if self._epoch_s is None:
            self._epoch_s = now_s - 0.5 * period_s  # ticks wake up late by less than half a period
        ticks = math.floor((now_s - self._epoch_s) / period_s) + 1 - self._ticks_stepped
        if (ticks - 1) * period_s > MAX_CATCH_UP_S:
            self._log.warning("the loop stalled for %.0f ms: simulated time drops it", 1e3 * (ticks - 1) * period_s)
            self._epoch_s += (ticks - 1) * period_s
            ticks = 1
        self._ticks_stepped += ticks
        return ticks * self.steps_per_tick


class StepRequests:
    """Lockstep: which step requests to serve, how many physics steps of ``timestep_ns`` [ns] each, and which
    to acknowledge (see :mod:`simplant.node`)."""

    def __init__(self, timestep_ns: int, log: logging.Logger) -> None:
        self.timestep_ns = timestep_ns
        self._log = log
        self.rejected = 0
        """Requests rejected or overwritten before they were served."""
        self._last: PlantStepRequest | None = None  # the newest request seen
        self._served: PlantStepRequest | None = None  # the newest request stepped
        self._barrier_since_s: float | None = None  # when the request now waiting for its commands came

    def pending(self, request: PlantStepRequest | None, commands_stamp_ns: int) -> bool:
        """A request not seen yet is in, and the commands it waits for (the older of the two plant commands
        is stamped ``commands_stamp_ns`` [ns], -1 if one is missing)."""
        if request is None or request is self._last:
            return False
        return request.commands_stamp_ns == 0 or commands_stamp_ns >= request.commands_stamp_ns

    def due(self, request: PlantStepRequest | None, commands_stamp_ns: int,
            now_s: float) -> tuple[int, PlantStepRequest | None]:
        """The steps of the newest request not served yet and the request to ack; (0, None) if there is none,
        it waits for its commands, or it is invalid. A repeat of the request served last (same seq and stamp)
        is acknowledged again without stepping. ``now_s`` [s, monotonic] times the wait for commands."""
        if request is None or request is self._last:
            return 0, None
        if not self._commands_arrived(request, commands_stamp_ns, now_s):
            return 0, None
        previous, self._last = self._last, request
        served = self._served
        if served is not None and (request.seq, request.stamp_ns) == (served.seq, served.stamp_ns):
            return 0, request
        if previous is not None and request.seq > previous.seq + 1:
            overwritten = request.seq - previous.seq - 1
            self.rejected += overwritten
            self._log.warning("%d step request(s) overwritten before they were served (seq %d, then %d): "
                              "a lockstep driver must wait for each ack", overwritten, previous.seq, request.seq)
        steps, remainder = divmod(request.duration_ns, self.timestep_ns)
        if remainder:
            self.rejected += 1
            self._log.warning("step request %d rejected: %d ns is not a multiple of the %d ns timestep",
                              request.seq, request.duration_ns, self.timestep_ns)
            return 0, None
        self._served = request
        return steps, request

    def _commands_arrived(self, request: PlantStepRequest, commands_stamp_ns: int, now_s: float) -> bool:
        """Whether both plant commands are stamped at least ``request.commands_stamp_ns``; after
        ``COMMAND_WAIT_S`` of waiting the request is served anyway with the commands held, with a warning
        (the run is then no longer deterministic)."""
        if request.commands_stamp_ns == 0 or commands_stamp_ns >= request.commands_stamp_ns:
            self._barrier_since_s = None
            return True
        if self._barrier_since_s is None:
            self._barrier_since_s = now_s
        if now_s - self._barrier_since_s < COMMAND_WAIT_S:
            return False
        self._log.warning("step request %d: no commands stamped %d ns within %.1f s; stepping with the commands held",
                          request.seq, request.commands_stamp_ns, COMMAND_WAIT_S)
        self._barrier_since_s = None
        return True
