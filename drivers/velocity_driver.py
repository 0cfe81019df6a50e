"""The process structure every velocity-controlled driver shares, whatever its backend.

Real time (default). Each tick: take the newest stack command if the watchdog finds it fresh, else
decelerate; shape it with the limiter; send it to the backend. Readings of a backend that announces
them (the sim backends) are published as they arrive, on the backend's thread, decimated by their
stamps to the driver's rate (:class:`drivers.decimator.StampDecimator`): no added driver period of
latency, and the rate is exact on the plant's clock. A backend that does not announce its readings has
its newest one published at the tick. A backend silent for ``BACKEND_SILENT_S`` is reported at the tick.
On shutdown: decelerate to rest within the limits, command zero, close the backend.

Lockstep (``lockstep: true``, sim backend only): the plant advances only on the controller's step
requests and every stamp is simulated time, so the driver is event-driven and deterministic. Each stack
command is forwarded as it arrives, limited over the time between its stamp and the previous command's,
and sent with the command's own stamp and provenance: the plant steps a request stamped t once its
commands carry stamps >= t. Every reading is published as it arrives, repeats of the same stamp
included (a lockstep plant republishes its state while it waits; a node that joins late still gets
it). The wall-clock watchdog does not apply: simulated time only advances when the controller steps the
plant, and the plant holds zero after its own ``command_timeout_s`` of plant time. On shutdown the
driver commands zero once, with no ramp: time does not advance.

Malformed commands never get here: the bus layer rejects and counts them on decoding. Readings that
fail validation (implausible values) are counted and not published.
"""

from __future__ import annotations

import math
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from drivers.backend import StampedReading, VelocityBackend
from drivers.config import DriverConfig
from drivers.decimator import StampDecimator
from drivers.errors import DriverError
from drivers.limiter import VelocityLimiter
from drivers.watchdog import CommandWatchdog
from htmpc_stack.messages import Message, MessageError
from htmpc_stack.node import Node
from mm_description.limits import AxisLimits

C = TypeVar("C", bound=Message)
"""The stack command message the driver executes."""
R = TypeVar("R", bound=StampedReading)
"""The backend's reading type."""

NS_PER_S = 1_000_000_000
BACKEND_SILENT_S = 1.0
"""A backend without a new reading for this long is reported (log, ``degraded`` status) [s]."""
MAX_TICK_GAP_PERIODS = 2.0
"""The limiter's time step (measured since the previous send; in lockstep, between command stamps) is capped
at this many periods."""


class VelocityDriver(Node, ABC, Generic[C, R]):
    """A driver node: stack commands of type ``C`` in, backend readings of type ``R`` published.

    Subclasses say how a command becomes a velocity vector (:meth:`command_velocity`) and how a
    reading is published (:meth:`publish_reading`); the backend comes from ``make_backend(self)``.
    Forwarding on arrival starts at the first tick (the subclass's publishers exist by then) and ends
    at shutdown; until then, arrivals are only stored.
    """

    config: DriverConfig

    def __init__(
        self,
        config: DriverConfig,
        *,
        limits: AxisLimits,
        command_key: str,
        command_type: type[C],
        make_backend: Callable[[Node], VelocityBackend[R]],
    ) -> None:
        super().__init__(config)
        self.limiter = VelocityLimiter(limits)
        self.watchdog = CommandWatchdog(config.watchdog_s, what=f"{command_type.__name__} on {command_key}")
        self._lockstep = config.lockstep
        self._period_s = 1.0 / config.rate_hz
        self._last_send_s = time.monotonic()
        self._started = False  # loop thread only: the first tick has enabled forwarding on arrival
        # The command path (limiter, backend.send): the loop thread, and in lockstep the command hook.
        self._command_lock = threading.Lock()
        self._forwarding = False
        self._forwarded: C | None = None  # lockstep: the command forwarded last
        # The reading path (bookkeeping, publication): the backend's thread and the loop thread.
        self._reading_lock = threading.Lock()
        self._publishing = False
        self._decimator = StampDecimator(round(NS_PER_S / config.rate_hz))
        self._last_stamp_ns = 0  # of the reading seen last
        self._last_reading_s = time.monotonic()
        self._backend_silent = False
        self._rejected_readings = 0
        on_command = self._on_command if self._lockstep else None
        self.commands = self.subscribe(command_key, command_type, on_message=on_command)
        try:
            self.backend = make_backend(self)
        except BaseException:
            self.close()
            raise
        self.backend.on_reading(self._on_reading)

    @abstractmethod
    def command_velocity(self, command: C) -> NDArray[np.float64]:
        """The velocity vector a (valid) command asks for, in the backend's axis order and units."""

    @abstractmethod
    def publish_reading(self, reading: R) -> None:
        """Publish one backend reading on the stack's state key; may raise MessageError if implausible.

        Called on the backend's thread for announced readings, on the loop thread otherwise (never both
        at once): it must be thread-safe as the node's publishers are.
        """

    @property
    def rejected_readings(self) -> int:
        """Backend readings not published because they failed validation (implausible values)."""
        with self._reading_lock:
            return self._rejected_readings

    def step(self) -> None:
        now_s = time.monotonic()
        if not self._started:
            self._start_forwarding()
        if not self._lockstep:
            self._send_command(now_s)
        if self.backend.announces_readings:
            self._check_silence(now_s)
        else:
            self._publish_newest_reading(now_s)

    def degraded(self) -> bool:
        """Degraded while the backend is silent."""
        with self._reading_lock:
            return self._backend_silent

    def on_shutdown(self) -> None:
        """Stop the robot (real time: ramp to rest, then zero; lockstep: zero once), then close the backend."""
        if not hasattr(self, "backend"):
            return  # the backend failed to start: there is nothing to stop
        try:
            if self._lockstep:
                self._command_zero_once()
            else:
                self._decelerate_to_rest()
        finally:
            with self._reading_lock:
                self._publishing = False
            self.backend.close()  # outside the lock: closing may wait for the backend's thread

    # Commands.
    def _start_forwarding(self) -> None:
        """First tick: forward on arrival from now on; in lockstep, forward a command that came before."""
        self._started = True
        with self._reading_lock:
            self._publishing = True
        with self._command_lock:
            self._forwarding = True
            command = self.commands.get()
            if self._lockstep and command is not None:
                self._forward(command)

    def _send_command(self, now_s: float) -> None:
        """Real time, each tick: the fresh command limited over the time since the previous send, or decelerate."""
        dt_s = min(now_s - self._last_send_s, MAX_TICK_GAP_PERIODS * self._period_s)
        self._last_send_s = now_s
        command = self.commands.get()
        if command is not None and self.watchdog.fresh(self.commands.age_s()):
            velocity = self.limiter.limit(self.command_velocity(command), dt_s)
            source_stamp_ns = _source_stamp_ns(command)
        else:
            velocity = self.limiter.decelerate(dt_s)
            source_stamp_ns = 0
        with self._command_lock:
            self.backend.send(velocity, source_stamp_ns=source_stamp_ns)

    def _on_command(self, command: C) -> None:
        """Lockstep, on Zenoh's thread: forward the command now; never raises."""
        try:
            with self._command_lock:
                if self._forwarding:
                    self._forward(command)
        except Exception:  # Zenoh's thread lives on; the command is not forwarded
            self.log.exception("command %d not forwarded", command.seq)

    def _forward(self, command: C) -> None:
        """Lockstep: limit ``command`` over the stamp step since the previous one; send it with its stamps."""
        if command is self._forwarded:
            return
        dt_s = self._stamp_step_s(command.stamp_ns)
        try:
            # No simulated time between the two stamps: the output cannot change.
            velocity = self.limiter.limit(self.command_velocity(command), dt_s) if dt_s > 0.0 else self.limiter.output
        except DriverError as error:
            self.log.warning("command %d not forwarded: %s", command.seq, error)
            return
        self._forwarded = command
        self.backend.send(velocity, stamp_ns=command.stamp_ns, source_stamp_ns=_source_stamp_ns(command))

    def _stamp_step_s(self, stamp_ns: int) -> float:
        """Lockstep limiter step [s]: simulated time since the previous forwarded command (first: one period),
        within [0, MAX_TICK_GAP_PERIODS periods]."""
        if self._forwarded is None:
            return self._period_s
        dt_s = (stamp_ns - self._forwarded.stamp_ns) / NS_PER_S
        return min(max(dt_s, 0.0), MAX_TICK_GAP_PERIODS * self._period_s)

    def _decelerate_to_rest(self) -> None:
        """Real-time shutdown: decelerate within the limits (bounded by the stop time), then command zero."""
        # A bounded number of nominal periods reaches rest whatever the machine load (a wall-clock
        # deadline would cut the ramp short, and the last step would then exceed the limits).
        steps = math.ceil(self.limiter.limits.stop_time_s(self.limiter.output) / self._period_s) + 1
        if not self.limiter.at_rest():
            self.log.info("stopping: decelerating from %s", self.limiter.output)
        for _ in range(steps):
            if self.limiter.at_rest():
                break
            time.sleep(self._period_s)
            with self._command_lock:
                self.backend.send(self.limiter.decelerate(self._period_s))
        with self._command_lock:
            self.backend.send(np.zeros(self.limiter.limits.size))

    def _command_zero_once(self) -> None:
        """Lockstep shutdown: stop forwarding; command zero from the latest simulated time the driver has seen."""
        with self._command_lock:
            self._forwarding = False
            with self._reading_lock:
                stamp_ns = self._last_stamp_ns
            if self._forwarded is not None:
                stamp_ns = max(stamp_ns, self._forwarded.stamp_ns)
            if not self.limiter.at_rest():
                self.log.info("stopping: commanding zero from %s", self.limiter.output)
            self.backend.send(np.zeros(self.limiter.limits.size), stamp_ns=stamp_ns)

    # Readings.
    def _on_reading(self, reading: R) -> None:
        """An announced reading, on the backend's thread: publish it now (real time: if the decimator picks it)."""
        try:
            with self._reading_lock:
                if not self._publishing:
                    return
                self._reading_arrived(reading, time.monotonic())
                if self._lockstep or self._decimator.pick(reading.stamp_ns):
                    self._publish(reading)
        except Exception:  # the backend's thread lives on; the reading is not published
            self.log.exception("reading stamped %d not published", reading.stamp_ns)

    def _publish_newest_reading(self, now_s: float) -> None:
        """A backend that does not announce its readings, at the tick: publish the newest one, if new."""
        with self._reading_lock:
            reading = self.backend.read()
            if reading is None:
                self._check_silence_locked(now_s)
                return
            self._reading_arrived(reading, now_s)
            self._publish(reading)

    def _check_silence(self, now_s: float) -> None:
        with self._reading_lock:
            self._check_silence_locked(now_s)

    def _check_silence_locked(self, now_s: float) -> None:
        """Report the backend silent once it has had no reading for BACKEND_SILENT_S (reading lock held)."""
        if not self._backend_silent and now_s - self._last_reading_s > BACKEND_SILENT_S:
            self._backend_silent = True
            self.log.warning("no reading from the %s backend for %.1f s", self.config.backend, BACKEND_SILENT_S)

    def _reading_arrived(self, reading: R, now_s: float) -> None:
        """Bookkeeping of every reading, published or not (reading lock held)."""
        self._last_reading_s = now_s
        self._last_stamp_ns = reading.stamp_ns
        if self._backend_silent:
            self._backend_silent = False
            self.log.info("the %s backend is reading again", self.config.backend)

    def _publish(self, reading: R) -> None:
        """Publish ``reading``; an implausible one is counted and logged, never a flood (reading lock held)."""
        try:
            self.publish_reading(reading)
        except MessageError as error:
            self._rejected_readings += 1
            if math.log2(self._rejected_readings).is_integer():  # 1st, 2nd, 4th, ...: never a flood
                self.log.warning("implausible reading not published (%d so far): %s", self._rejected_readings, error)


def _source_stamp_ns(command: Message) -> int:
    """The provenance a stack command carries (``source_stamp_ns``), 0 for a type without it."""
    stamp = getattr(command, "source_stamp_ns", 0)
    return stamp if isinstance(stamp, int) else 0
