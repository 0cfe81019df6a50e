"""The real-time runner: a node's tick every ``1 / rate_hz`` on a fixed schedule of the monotonic clock."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TypeVar

from htmpc_stack.runtime.clock import Clock, SystemClock
from htmpc_stack.runtime.runner import Runner
from htmpc_stack.runtime.schedule import TickSchedule

T = TypeVar("T")


class RealTimeRunner(Runner):
    """Ticks at ``rate_hz`` [Hz] without drift; a tick that overruns its period is a deadline miss, and the
    ticks it overran are skipped, not burst."""

    def __init__(self, rate_hz: float, clock: Clock | None = None) -> None:
        self.period_s = 1.0 / rate_hz
        self.clock: Clock = clock or SystemClock()
        self.deadline_misses = 0

    def run(self, tick: Callable[[], None], stop: threading.Event, stopping: Callable[[], bool]) -> None:
        clock = self.clock
        schedule = TickSchedule(self.period_s, clock.monotonic_s())
        while not stopping():
            tick()
            if schedule.done(clock.monotonic_s()):
                self.deadline_misses += 1
            stop.wait(max(0.0, schedule.due_s - clock.monotonic_s()))

    def select(self, *, realtime: Callable[[], T], lockstep: Callable[[], T]) -> T:
        return realtime()

    @property
    def blocking_publishers(self) -> bool:
        return False
