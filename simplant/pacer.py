"""Keep a loop in step with wall-clock time, for hardware-in-the-loop runs.

Lockstep runs need no pacer: call ``Plant.step(n)`` as fast as the caller likes. For real time, call
``wait()`` once per loop iteration::

    pacer = RealTimePacer(100.0)     # 100 Hz loop, 5 physics steps of 2 ms per tick
    while running:
        plant.apply_velocity_command(latest_command)
        plant.step(5)
        publish(plant.state())
        pacer.wait()
"""

import logging
import math
import time
from collections.abc import Callable

from simplant.errors import PlantError

logger = logging.getLogger(__name__)

_WARN_EVERY_N_OVERRUNS = 100


class RealTimePacer:
    """Sleeps so that successive ``wait()`` calls return ``1 / rate_hz`` seconds apart.

    An iteration that overruns its deadline is counted and logged (the 1st and every 100th at WARNING)
    and the schedule restarts from now: missed ticks are dropped, never caught up in a burst.
    clock: monotonic time source [s]; sleep: sleeps for a duration [s] (both injectable for tests).
    """

    def __init__(
        self,
        rate_hz: float,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise PlantError(f"pacer rate must be finite and > 0 Hz, got {rate_hz}")
        self._period_s = 1.0 / rate_hz
        self._clock = clock
        self._sleep = sleep
        self._deadline_s = clock() + self._period_s
        self._ticks = 0
        self._overruns = 0
        self._worst_lateness_s = 0.0

    @property
    def period_s(self) -> float:
        """Loop period [s]."""
        return self._period_s

    @property
    def ticks(self) -> int:
        """Number of ``wait()`` calls."""
        return self._ticks

    @property
    def overruns(self) -> int:
        """Number of iterations that finished after their deadline."""
        return self._overruns

    @property
    def worst_lateness_s(self) -> float:
        """Largest overrun so far [s]."""
        return self._worst_lateness_s

    def wait(self) -> bool:
        """Sleep until the next tick; return False if this iteration overran its deadline."""
        self._ticks += 1
        now = self._clock()
        if now < self._deadline_s:
            self._sleep(self._deadline_s - now)
            self._deadline_s += self._period_s
            return True
        lateness = now - self._deadline_s
        self._overruns += 1
        self._worst_lateness_s = max(self._worst_lateness_s, lateness)
        warn = self._overruns == 1 or self._overruns % _WARN_EVERY_N_OVERRUNS == 0
        (logger.warning if warn else logger.debug)(
            "real-time overrun %d of %d ticks: %.2f ms late (period %.2f ms)",
            self._overruns,
            self._ticks,
            1e3 * lateness,
            1e3 * self._period_s,
        )
        self._deadline_s = now + self._period_s
        return False
