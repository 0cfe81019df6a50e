"""The logic every velocity-controlled driver shares: commands in, limited velocities out; readings chosen.

No bus, no clock, no threads: each call gets the time it runs at; the shell
(:class:`drivers.velocity_driver.VelocityDriver`) serialises the calls and talks to the bus and the backend.

Real time, each tick (:meth:`DriverLogic.tick`): the newest stack command if the watchdog finds it fresh,
limited over the time since the previous send (capped at ``MAX_TICK_GAP_PERIODS`` periods), else a
deceleration. Lockstep (:meth:`DriverLogic.forward`): each command as it arrives, limited over the time
between its stamp and the previous command's, sent with the command's own stamps. Readings
(:meth:`DriverLogic.reading`): published if the stamp decimator picks them (lockstep: every one); a
backend silent for ``BACKEND_SILENT_S`` is reported. Shutdown: :meth:`DriverLogic.stop_ramp` (real time)
or :meth:`DriverLogic.zero_once` (lockstep).

Command stamps (:class:`drivers.stamp_check.StampCheck`): a command stamped more than ``max_command_age_s``
before or after the driver's clock is never executed (counted, logged sparingly); in real time the tick
then decelerates as for a missing command. The clock is the stack clock (wall time) in real time; in
lockstep, where stamps are simulated time, the newest plant stamp the driver has seen (no check before the
first reading). Position limits (:class:`drivers.position_guard.PositionGuard`, for a driver given
``position_bounds``): the command is clipped so that no axis is driven beyond its bound, before the limiter.

The operator's hold (:class:`htmpc_stack.runtime.hold.OperatorHold`): a second source on the command key (the
evidence the bus layer puts in the command's :class:`~htmpc_stack.runtime.Input`: two ids at once, or one id
whose ``seq`` goes back) holds the driver, and so does, with ``after_command_loss: hold``, a command stream that
stops while the driver was commanded. Holding, it ignores every command and decelerates to rest within its
limits, then sends zero, until an operator's resume (``htmpc-stack plan resume``, counted by the shell and passed
in as ``resumes``) that comes while no second source is live and a fresh command stream is there to resume to;
a resume refused keeps the hold and says why. The newcomer never gets the robot.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from drivers.decimator import StampDecimator
from drivers.errors import DriverError
from drivers.limiter import VelocityLimiter
from drivers.position_guard import PositionBounds, PositionGuard
from drivers.stamp_check import StampCheck
from drivers.watchdog import CommandWatchdog
from htmpc_stack.messages import Message
from htmpc_stack.runtime import Input
from htmpc_stack.runtime.hold import OperatorHold
from htmpc_stack.runtime.publishers import CONFLICT_MEMORY_S, SOURCE_OVERLAP_S
from htmpc_stack.runtime.source_watch import SourceWatch
from mm_description.limits import AxisLimits
from stackbase.units import NS_PER_S

C = TypeVar("C", bound=Message)
"""The stack command message the driver executes."""

BACKEND_SILENT_S = 1.0
"""A backend without a new reading for this long is reported (log, ``degraded`` status) [s]."""
MAX_TICK_GAP_PERIODS = 2.0
"""The limiter's time step (measured since the previous send; in lockstep, between command stamps) is capped
at this many periods."""
MAX_COMMAND_AGE_S = 0.5
"""Default bound on a command's stamp, before or after the driver's clock [s]."""
QUIET_BEFORE_RESUME_S = CONFLICT_MEMORY_S + SOURCE_OVERLAP_S
"""A resume is accepted once the second source has been silent this long: the bus layer sees it for
``SOURCE_OVERLAP_S`` after its last message and remembers the evidence ``CONFLICT_MEMORY_S`` [s]."""
AFTER_COMMAND_LOSS = ("resume", "hold")
"""What a driver does once its command stream stops while it was commanded: ``resume`` (decelerate, and follow the
stream when it comes back: one host) or ``hold`` (decelerate and hold until an operator resumes: across hosts,
where a cut link that comes back must not move the robot by itself)."""


@dataclass(frozen=True)
class Send:
    """One velocity for the backend: ``stamp_ns`` [ns] the time it is for (None: now), ``source_stamp_ns`` the
    stack command's provenance (0: none)."""

    velocity: NDArray[np.float64]
    stamp_ns: int | None = None
    source_stamp_ns: int = 0


def source_stamp_ns(command: Message) -> int:
    """The provenance a stack command carries (``source_stamp_ns``), 0 for a type without it."""
    stamp = getattr(command, "source_stamp_ns", 0)
    return stamp if isinstance(stamp, int) else 0


class DriverLogic(Generic[C]):
    """Watchdog, limiter and reading bookkeeping of one driver (see the module docstring).

    ``command_velocity`` turns a (valid) command into the velocity vector it asks for; ``start_s`` [s,
    monotonic] is when the driver started (its first send and its silence watch count from it).
    ``max_command_age_s`` [s] bounds a command's stamp both ways; ``position_bounds`` (optional) are the
    axes' position limits, enforced with the positions of the readings. ``after_command_loss``: one of
    :data:`AFTER_COMMAND_LOSS`; ``driver``: its name, for the log.
    """

    def __init__(self, limits: AxisLimits, *, rate_hz: float, watchdog_s: float, what: str,
                 command_velocity: Callable[[C], NDArray[np.float64]], backend: str, start_s: float,
                 max_command_age_s: float = MAX_COMMAND_AGE_S, position_bounds: PositionBounds | None = None,
                 after_command_loss: str = "resume", driver: str = "the driver",
                 log: logging.Logger | None = None) -> None:
        if after_command_loss not in AFTER_COMMAND_LOSS:
            raise DriverError(f"after_command_loss: expected one of {', '.join(AFTER_COMMAND_LOSS)}, "
                              f"got {after_command_loss!r}")
        self.limiter = VelocityLimiter(limits)
        self.watchdog = CommandWatchdog(watchdog_s, what=what)
        self._log = log or logging.getLogger(__name__)
        self._what = what
        self.after_command_loss = after_command_loss
        self.operator_hold = OperatorHold(driver, self._log)
        self._commanded = False  # the newest command was fresh at the previous look: a stream to lose
        self.stamps = StampCheck(max_command_age_s, what, self._log)
        self.positions = (None if position_bounds is None
                          else PositionGuard(position_bounds, limits.max_acceleration, self._log))
        self.period_s = 1.0 / rate_hz
        self._command_velocity = command_velocity
        self._last_send_s = start_s
        self._forwarded: C | None = None  # lockstep: the command forwarded last
        self._decimator = StampDecimator(round(NS_PER_S / rate_hz))
        self._last_stamp_ns = 0  # of the reading seen last
        self._watch = SourceWatch(f"the {backend} backend", BACKEND_SILENT_S, start_s, self._log)

    # Commands. -------------------------------------------------------------------------------------
    def tick(self, command: Input[C], now_s: float, now_ns: int | None = None, resumes: int = 0) -> Send:
        """Real time, each tick at ``now_s`` [s, monotonic]: the fresh command limited over the time since the
        previous send, or a deceleration. ``now_ns`` [ns, stack clock]: a command stamped more than
        ``max_command_age_s`` from it is not executed (None: no stamp check). ``resumes``: the operator's resumes
        received so far; while the driver holds (a second source, a lost stream) it decelerates whatever comes."""
        dt_s = min(now_s - self._last_send_s, MAX_TICK_GAP_PERIODS * self.period_s)
        self._last_send_s = now_s
        message = command.message
        fresh = message is not None and self.watchdog.fresh(command.age_s)
        if self._holds(command, fresh, resumes):
            return Send(self.limiter.decelerate(dt_s))
        if (message is not None and fresh
                and (now_ns is None or self.stamps.accepts(message.stamp_ns, message.seq, now_ns, "the stack clock"))):
            velocity = self.limiter.limit(self._guarded(self._command_velocity(message)), dt_s)
            return Send(velocity, source_stamp_ns=source_stamp_ns(message))
        return Send(self.limiter.decelerate(dt_s))

    def hold(self, now_s: float, command: Input[C] | None = None, resumes: int = 0) -> Send:
        """Real time, a tick at ``now_s`` [s, monotonic] while the backend does not execute commands (a fault):
        the limiter is put at rest (the hardware stopped on its own) and zero is sent, so that commanding
        resumes from rest within the acceleration bounds. ``command``/``resumes``: as for :meth:`tick`, so that a
        second source seen meanwhile still holds the driver."""
        self._last_send_s = now_s
        self.limiter.reset()
        if command is not None:
            self._holds(command, command.message is not None and command.age_s <= self.watchdog.timeout_s, resumes)
        return Send(self.limiter.output)

    @property
    def holding(self) -> str | None:
        """Why the driver holds the robot until an operator resumes, or None."""
        return self.operator_hold.reason

    def _holds(self, command: Input[C], fresh: bool, resumes: int) -> bool:
        """Start the hold on a second source (or a lost stream, with ``after_command_loss: hold``), take the
        operator's resumes; True while holding."""
        if command.conflict is not None:
            self.operator_hold.hold(f"a second source on its command key: {command.conflict}")
        elif self.after_command_loss == "hold" and self._commanded and not fresh:
            self.operator_hold.hold(f"its {self._what} stream stopped while it was commanded (none for "
                                    f"{self.watchdog.timeout_s:g} s: a cut link, a stopped controller)")
        self._commanded = fresh
        blocked = None
        if command.conflict is not None:
            blocked = (f"a second source was seen on its command key within the last {QUIET_BEFORE_RESUME_S:g} s "
                       f"({command.conflict}); resume once it is gone")
        elif not fresh:
            blocked = f"no fresh {self._what} to resume to (is the controller commanding?)"
        self.operator_hold.take_resumes(resumes, blocked)
        return self.operator_hold.reason is not None

    def forward(self, command: C, conflict: str | None = None, resumes: int = 0) -> Send | None:
        """Lockstep: ``command`` limited over the stamp step since the previous one, with its stamps; None for a
        command already forwarded, one stamped more than ``max_command_age_s`` from the newest plant state
        (counted) or one the limiter rejects (logged). ``conflict``: the bus layer's evidence of a second source
        on the command key (it holds the driver: decelerate over the stamp steps, whatever comes); ``resumes``:
        the operator's resumes so far."""
        if command is self._forwarded:
            return None
        if conflict is not None:
            self.operator_hold.hold(f"a second source on its command key: {conflict}")
        self.operator_hold.take_resumes(resumes, None if conflict is None else
                                        f"a second source was seen on its command key within the last "
                                        f"{QUIET_BEFORE_RESUME_S:g} s ({conflict}); resume once it is gone")
        if self.operator_hold.reason is not None:
            dt_s = self._stamp_step_s(command.stamp_ns)
            velocity = self.limiter.decelerate(dt_s) if dt_s > 0.0 else self.limiter.output
            self._forwarded = command
            return Send(velocity, stamp_ns=command.stamp_ns)
        if self._last_stamp_ns and not self.stamps.accepts(command.stamp_ns, command.seq, self._last_stamp_ns,
                                                           "the newest plant state"):
            return None
        dt_s = self._stamp_step_s(command.stamp_ns)
        try:
            # No simulated time between the two stamps: the output cannot change.
            velocity = (self.limiter.limit(self._guarded(self._command_velocity(command)), dt_s) if dt_s > 0.0
                        else self.limiter.output)
        except DriverError as error:
            self._log.warning("command %d not forwarded: %s", command.seq, error)
            return None
        self._forwarded = command
        return Send(velocity, stamp_ns=command.stamp_ns, source_stamp_ns=source_stamp_ns(command))

    def stop_ramp(self) -> list[Send]:
        """Real-time shutdown: the decelerations to send one period apart (bounded by the stop time), then zero.

        A bounded number of nominal periods reaches rest whatever the machine load (a wall-clock deadline
        would cut the ramp short, and the last step would then exceed the limits).
        """
        steps = math.ceil(self.limiter.limits.stop_time_s(self.limiter.output) / self.period_s) + 1
        if not self.limiter.at_rest():
            self._log.info("stopping: decelerating from %s", self.limiter.output)
        ramp = []
        for _ in range(steps):
            if self.limiter.at_rest():
                break
            ramp.append(Send(self.limiter.decelerate(self.period_s)))
        return [*ramp, Send(np.zeros(self.limiter.limits.size))]

    def zero_once(self) -> Send:
        """Lockstep shutdown: zero, stamped with the latest simulated time the driver has seen."""
        stamp_ns = self._last_stamp_ns
        if self._forwarded is not None:
            stamp_ns = max(stamp_ns, self._forwarded.stamp_ns)
        if not self.limiter.at_rest():
            self._log.info("stopping: commanding zero from %s", self.limiter.output)
        return Send(np.zeros(self.limiter.limits.size), stamp_ns=stamp_ns)

    # Readings. -------------------------------------------------------------------------------------
    def reading(self, stamp_ns: int, now_s: float, *, every: bool = False,
                positions: Sequence[float] | None = None) -> bool:
        """A reading stamped ``stamp_ns`` [ns] arrived at ``now_s`` [s]: True to publish it (``every``: each one,
        as in lockstep; else if the stamp decimator picks it). ``positions``: the axes' measured positions, for
        the position limits."""
        self._last_stamp_ns = stamp_ns
        if positions is not None and self.positions is not None:
            self.positions.observe(positions)
        self._watch.arrived(now_s, "reading")
        return every or self._decimator.pick(stamp_ns)

    def check_silence(self, now_s: float) -> None:
        """Report the backend silent once it has had no reading for BACKEND_SILENT_S."""
        self._watch.check(now_s, "reading")

    def reading_rejected(self, error: Exception) -> None:
        """A reading failed validation: count it; log the 1st, 2nd, 4th, ... (never a flood)."""
        self._watch.reject("reading", error)

    @property
    def rejected_readings(self) -> int:
        """Readings not published because they failed validation (implausible values)."""
        return self._watch.rejected

    def degraded(self) -> bool:
        """Degraded while the backend is silent (the hold is :attr:`holding`)."""
        return self._watch.silent

    @property
    def rejected_commands(self) -> int:
        """Commands not executed because of their stamps (too old, or ahead of the driver's clock)."""
        return self.stamps.rejected

    def _guarded(self, velocity: NDArray[np.float64]) -> NDArray[np.float64]:
        """``velocity`` with the motion beyond the position bounds removed (no bounds: unchanged)."""
        vec = np.asarray(velocity, dtype=np.float64)
        if self.positions is None or vec.shape != (self.limiter.limits.size,):
            return velocity  # a malformed one is the limiter's to refuse
        return self.positions.clip(vec)

    def _stamp_step_s(self, stamp_ns: int) -> float:
        """Lockstep limiter step [s]: simulated time since the previous forwarded command (first: one period),
        within [0, MAX_TICK_GAP_PERIODS periods]."""
        if self._forwarded is None:
            return self.period_s
        dt_s = (stamp_ns - self._forwarded.stamp_ns) / NS_PER_S
        return min(max(dt_s, 0.0), MAX_TICK_GAP_PERIODS * self.period_s)
