"""The process shell every velocity-controlled driver shares, whatever its backend.

The decisions (watchdog, limiter, decimation, silence) are :class:`drivers.logic.DriverLogic`; this shell
holds the bus side and the backend, and the command path its runner selects (real time or lockstep).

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

The operator's hold (:class:`drivers.logic.DriverLogic`): a second source on the command key, or (with
``after_command_loss: hold``) a command stream lost while commanded, holds the driver: commands ignored, a ramp
to rest, ``degraded`` with the hold in its NodeStatus detail (published at once; the controller then stops the
whole robot, as for a device fault), until an operator's ``resume`` on ``plan/command`` (``htmpc-stack plan
resume``), which the driver subscribes to and counts here.

Malformed commands never get here: the bus layer rejects and counts them on decoding. Commands stamped
more than ``max_command_age_s`` from the driver's clock (real time: the stack clock; lockstep: the newest
plant stamp) are not executed (:class:`drivers.stamp_check.StampCheck`). A driver given ``position_bounds``
holds back motion beyond them, using the positions of its readings (:meth:`VelocityDriver.reading_positions`).
Readings that fail validation (implausible values) are counted and not published.
"""

from __future__ import annotations

import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from drivers.backend import StampedReading, VelocityBackend
from drivers.config import DriverConfig
from drivers.limiter import VelocityLimiter
from drivers.logic import BACKEND_SILENT_S, MAX_TICK_GAP_PERIODS, DriverLogic, Send
from drivers.position_guard import PositionBounds
from drivers.watchdog import CommandWatchdog
from htmpc_stack.messages import Message, MessageError, PlanCommand
from htmpc_stack.node import Node
from mm_description.limits import AxisLimits

__all__ = ["BACKEND_SILENT_S", "MAX_TICK_GAP_PERIODS", "VelocityDriver"]

C = TypeVar("C", bound=Message)
"""The stack command message the driver executes."""
R = TypeVar("R", bound=StampedReading)
"""The backend's reading type."""


class _RealTimeCommands:
    """Real time: the command is read and sent at each tick; readings decimated; shutdown ramps to rest."""

    every_reading = False

    def __init__(self, driver: VelocityDriver) -> None:
        self._driver = driver

    def on_command(self, command: Message) -> None:
        """Arrivals are only stored: the tick sends."""

    def start(self) -> None:
        """Nothing waits to be forwarded."""

    def tick(self, now_s: float) -> None:
        d = self._driver
        with d._command_lock:
            command, resumes = d.commands.snapshot(), d.resumes
            if d.backend.executing:
                d._send(d.logic.tick(command, now_s, d.now_ns(), resumes))
            else:  # the hardware stopped on its own: resume from rest
                d._send(d.logic.hold(now_s, command, resumes))

    def shutdown(self) -> None:
        """Decelerate within the limits, one send per nominal period, then command zero."""
        d = self._driver
        with d._command_lock:
            *ramp, zero = d.logic.stop_ramp()
        for send in ramp:
            time.sleep(d.logic.period_s)
            with d._command_lock:
                d._send(send)
        with d._command_lock:
            d._send(zero)


class _LockstepCommands:
    """Lockstep: each command is forwarded as it arrives (stamps, no watchdog); every reading is published;
    shutdown commands zero once."""

    every_reading = True

    def __init__(self, driver: VelocityDriver) -> None:
        self._driver = driver
        self._forwarding = False

    def on_command(self, command: Message) -> None:
        """On Zenoh's thread: forward the command now; never raises."""
        d = self._driver
        try:
            with d._command_lock:
                if self._forwarding:
                    self._forward(command)
        except Exception:  # Zenoh's thread lives on; the command is not forwarded
            d.log.exception("command %d not forwarded", command.seq)

    def start(self) -> None:
        """First tick: forward on arrival from now on, and a command that came before."""
        d = self._driver
        with d._command_lock:
            self._forwarding = True
            command = d.commands.get()
            if command is not None:
                self._forward(command)

    def tick(self, now_s: float) -> None:
        """Commands are forwarded on arrival."""

    def shutdown(self) -> None:
        d = self._driver
        with d._command_lock:
            self._forwarding = False
            with d._reading_lock:
                send = d.logic.zero_once()
            d._send(send)

    def _forward(self, command: Message) -> None:
        d = self._driver
        send = d.logic.forward(command, d.commands.conflict(), d.resumes)
        if send is not None:
            d._send(send)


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
        position_bounds: PositionBounds | None = None,
        command_key: str,
        command_type: type[C],
        make_backend: Callable[[Node], VelocityBackend[R]],
    ) -> None:
        super().__init__(config)
        self.logic: DriverLogic[C] = DriverLogic(
            limits, rate_hz=config.rate_hz, watchdog_s=config.watchdog_s,
            what=f"{command_type.__name__} on {command_key}", command_velocity=self.command_velocity,
            backend=config.backend, start_s=time.monotonic(), max_command_age_s=config.max_command_age_s,
            position_bounds=position_bounds, after_command_loss=config.after_command_loss, driver=config.name,
            log=self.log)
        self._started = False  # loop thread only: the first tick has enabled forwarding on arrival
        # The command path (limiter, backend.send): the loop thread, and in lockstep the command hook.
        self._command_lock = threading.Lock()
        # The reading path (bookkeeping, publication): the backend's thread and the loop thread.
        self._reading_lock = threading.Lock()
        self._publishing = False
        self._reported_fault: str | None = None  # the backend's fault at the last status (loop thread)
        self._reported_hold: str | None = None  # the hold's words at the last status (loop thread)
        self._resume_lock = threading.Lock()
        self._resumes = 0  # the operator's resumes received (Zenoh's thread counts, the command path reads)

        def realtime() -> _RealTimeCommands | _LockstepCommands:
            return _RealTimeCommands(self)

        def lockstep() -> _RealTimeCommands | _LockstepCommands:
            return _LockstepCommands(self)

        self._commands_path = self.runner.select(realtime=realtime, lockstep=lockstep)
        self.commands = self.subscribe(command_key, command_type, on_message=self._commands_path.on_command)
        self.subscribe(self.keys.plan_command, PlanCommand, on_message=self._on_plan_command)
        try:
            self.backend = make_backend(self)
        except BaseException:
            self.close()
            raise
        self.backend.on_reading(self._on_reading)

    @property
    def limiter(self) -> VelocityLimiter:
        return self.logic.limiter

    @property
    def watchdog(self) -> CommandWatchdog:
        return self.logic.watchdog

    @property
    def resumes(self) -> int:
        """The operator's ``resume`` PlanCommands received so far."""
        with self._resume_lock:
            return self._resumes

    def _on_plan_command(self, command: PlanCommand) -> None:
        """Zenoh's thread: count a resume (pause and abort are the planner's)."""
        if command.command == "resume":
            with self._resume_lock:
                self._resumes += 1

    @abstractmethod
    def command_velocity(self, command: C) -> NDArray[np.float64]:
        """The velocity vector a (valid) command asks for, in the backend's axis order and units."""

    def reading_positions(self, reading: R) -> Sequence[float] | None:
        """The axes' measured positions in ``reading``, for the position limits (default: none measured)."""
        return None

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
            return self.logic.rejected_readings

    def step(self) -> None:
        now_s = time.monotonic()
        if self.backend.fault() != self._reported_fault:  # the controller must hear of it now, not in a period
            self.request_status()
        with self._command_lock:
            hold = self.logic.operator_hold.detail
        if hold != self._reported_hold:  # a hold, its end or a refused resume: at once too
            self._reported_hold = hold
            self.request_status()
        if not self._started:
            self._started = True
            with self._reading_lock:
                self._publishing = True
            self._commands_path.start()
        self._commands_path.tick(now_s)
        if self.backend.announces_readings:
            with self._reading_lock:
                self.logic.check_silence(now_s)
        else:
            self._publish_newest_reading(now_s)

    def degraded(self) -> bool:
        """Degraded while the backend is silent or reports a fault (logged when it changes)."""
        fault = self.backend.fault() if hasattr(self, "backend") else None
        if fault != self._reported_fault:
            if fault is not None:
                self.log.error("backend fault: %s", fault)
            else:
                self.log.warning("backend fault cleared: %s", self._reported_fault)
            self._reported_fault = fault
        with self._command_lock:
            holding = self.logic.holding is not None
        with self._reading_lock:
            return self.logic.degraded() or fault is not None or holding

    def status_detail(self) -> str | None:
        """The hold (it says why, and how to resume), the backend's fault in the device's words (as :meth:`degraded`
        last saw it), or its silence."""
        with self._command_lock:
            hold = self.logic.operator_hold.detail
        parts = [text for text in (hold, self._reported_fault) if text is not None]
        if parts:
            return "; ".join(parts)
        with self._reading_lock:
            silent = self.logic.degraded()
        return f"no reading from the {self.config.backend} backend" if silent else None

    def on_shutdown(self) -> None:
        """Stop the robot (real time: ramp to rest, then zero; lockstep: zero once), then close the backend."""
        if not hasattr(self, "backend"):
            return  # the backend failed to start: there is nothing to stop
        try:
            self._commands_path.shutdown()
        finally:
            with self._reading_lock:
                self._publishing = False
            self.backend.close()  # outside the lock: closing may wait for the backend's thread

    # ----------------------------------------------------------------------------------------------
    def _send(self, send: Send) -> None:
        """Hand ``send`` to the backend (command lock held)."""
        self.backend.send(send.velocity, stamp_ns=send.stamp_ns, source_stamp_ns=send.source_stamp_ns)

    def _on_reading(self, reading: R) -> None:
        """An announced reading, on the backend's thread: publish it now (real time: if the decimator picks it)."""
        try:
            with self._reading_lock:
                if not self._publishing:
                    return
                if self.logic.reading(reading.stamp_ns, time.monotonic(), every=self._commands_path.every_reading,
                                      positions=self.reading_positions(reading)):
                    self._publish(reading)
        except Exception:  # the backend's thread lives on; the reading is not published
            self.log.exception("reading stamped %d not published", reading.stamp_ns)

    def _publish_newest_reading(self, now_s: float) -> None:
        """A backend that does not announce its readings, at the tick: publish the newest one, if new."""
        with self._reading_lock:
            reading = self.backend.read()
            if reading is None:
                self.logic.check_silence(now_s)
                return
            self.logic.reading(reading.stamp_ns, now_s, every=True, positions=self.reading_positions(reading))
            self._publish(reading)

    def _publish(self, reading: R) -> None:
        """Publish ``reading``; an implausible one is counted and logged (reading lock held)."""
        try:
            self.publish_reading(reading)
        except MessageError as error:
            self.logic.reading_rejected(error)
