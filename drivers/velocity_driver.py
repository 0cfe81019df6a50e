"""The process structure every velocity-controlled driver shares, whatever its backend.

Each tick: take the newest stack command if the watchdog finds it fresh, else decelerate; shape it with
the limiter; send it to the backend; publish the backend's newest reading. On shutdown: decelerate to
rest within the limits, command zero, close the backend. Malformed commands never get here: the bus
layer rejects and counts them on decoding.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from drivers.axis_limits import AxisLimits
from drivers.backend import VelocityBackend
from drivers.config import DriverConfig
from drivers.limiter import VelocityLimiter
from drivers.watchdog import CommandWatchdog
from htmpc_stack.messages import Message, MessageError
from htmpc_stack.node import Node

C = TypeVar("C", bound=Message)
"""The stack command message the driver executes."""
R = TypeVar("R")
"""The backend's reading type."""

BACKEND_SILENT_S = 1.0
"""A backend without a new reading for this long is reported (log, ``degraded`` status) [s]."""
MAX_TICK_GAP_PERIODS = 2.0
"""The limiter's time step is the measured time since the previous send, capped at this many periods."""


class VelocityDriver(Node, ABC, Generic[C, R]):
    """A driver node: stack commands of type ``C`` in, backend readings of type ``R`` published.

    Subclasses say how a command becomes a velocity vector (:meth:`command_velocity`) and how a
    reading is published (:meth:`publish_reading`); the backend comes from ``make_backend(self)``.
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
        self.commands = self.subscribe(command_key, command_type)
        self._period_s = 1.0 / config.rate_hz
        self._last_send_s = time.monotonic()
        self._last_reading_s = time.monotonic()
        self._backend_silent = False
        self._rejected_readings = 0
        try:
            self.backend = make_backend(self)
        except BaseException:
            self.close()
            raise

    @abstractmethod
    def command_velocity(self, command: C) -> NDArray[np.float64]:
        """The velocity vector a (valid) command asks for, in the backend's axis order and units."""

    @abstractmethod
    def publish_reading(self, reading: R) -> None:
        """Publish one backend reading on the stack's state key; may raise MessageError if implausible."""

    @property
    def rejected_readings(self) -> int:
        """Backend readings not published because they failed validation (implausible values)."""
        return self._rejected_readings

    def step(self) -> None:
        now_s = time.monotonic()
        dt_s = min(now_s - self._last_send_s, MAX_TICK_GAP_PERIODS * self._period_s)
        self._last_send_s = now_s
        command = self.commands.get()
        if command is not None and self.watchdog.fresh(self.commands.age_s()):
            velocity = self.limiter.limit(self.command_velocity(command), dt_s)
        else:
            velocity = self.limiter.decelerate(dt_s)
        self.backend.send(velocity)
        self._publish_newest_reading(now_s)

    def degraded(self) -> bool:
        """Degraded while the backend is silent."""
        return self._backend_silent

    def on_shutdown(self) -> None:
        """Decelerate to rest within the limits (bounded by the stop time), command zero, close the backend."""
        if not hasattr(self, "backend"):
            return  # the backend failed to start: there is nothing to stop
        try:
            # A bounded number of nominal periods reaches rest whatever the machine load (a wall-clock
            # deadline would cut the ramp short, and the last step would then exceed the limits).
            steps = math.ceil(self.limiter.limits.stop_time_s(self.limiter.output) / self._period_s) + 1
            if not self.limiter.at_rest():
                self.log.info("stopping: decelerating from %s", self.limiter.output)
            for _ in range(steps):
                if self.limiter.at_rest():
                    break
                time.sleep(self._period_s)
                self.backend.send(self.limiter.decelerate(self._period_s))
            self.backend.send(np.zeros(self.limiter.limits.size))
        finally:
            self.backend.close()

    def _publish_newest_reading(self, now_s: float) -> None:
        reading = self.backend.read()
        if reading is None:
            if not self._backend_silent and now_s - self._last_reading_s > BACKEND_SILENT_S:
                self._backend_silent = True
                self.log.warning("no reading from the %s backend for %.1f s", self.config.backend, BACKEND_SILENT_S)
            return
        self._last_reading_s = now_s
        if self._backend_silent:
            self._backend_silent = False
            self.log.info("the %s backend is reading again", self.config.backend)
        try:
            self.publish_reading(reading)
        except MessageError as error:
            self._rejected_readings += 1
            if math.log2(self._rejected_readings).is_integer():  # 1st, 2nd, 4th, ...: never a flood
                self.log.warning("implausible reading not published (%d so far): %s", self._rejected_readings, error)
