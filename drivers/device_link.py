"""A device's link, the same for every hardware backend (RTDE, CAN, NatNet, VRPN): start-up retry until a
deadline, reconnection at most once a period after a loss, and the fault latch.

Everything here reads time from a :class:`~htmpc_stack.runtime.clock.Clock` and sleeps through a :data:`Wait`,
so it is tested on a fake clock; the backends pass :class:`~htmpc_stack.runtime.clock.SystemClock` and their stop
event's ``wait`` (a sleep that :meth:`close` interrupts). Nothing here holds a lock: a backend calls it under its
own.

* :func:`until_reachable` (and :meth:`DeviceLink.start`): ``attempt()`` again every ``period_s`` while the
  device does not answer (one of ``unreachable``), each failure logged with its count, until a
  :class:`Deadline`; then a :class:`~stackbase.errors.DeviceError` naming the device, the timeout and the last
  error. Any other exception (a refusal) goes through at once.
* :class:`RetryTimer`: "at most once every ``period_s``" (a datagram protocol's periodic CONNECT, a reconnection).
* :class:`DeviceLink`: a connection-oriented device: :meth:`~DeviceLink.start` at start-up, then after
  :meth:`~DeviceLink.lost` each :meth:`~DeviceLink.reconnect` tries again once the period has passed.
* :class:`FaultLatch`: commanding or not, and the fault that stopped it, kept until commanding resumes, which
  it may after a fault only with ``resume_after_fault``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from htmpc_stack.runtime.clock import Clock
from stackbase.errors import DeviceError

T = TypeVar("T")

STARTUP_SETTING = "startup_timeout_s"
"""The setting a start-up deadline comes from, named in its error."""


Wait = Callable[[float], bool]
"""Sleeps ``seconds`` [s]; True if asked to stop meanwhile (``threading.Event.wait``)."""


@dataclass(frozen=True)
class Deadline:
    """``at_s`` [s, the clock's]: when the start must be done; ``timeout_s`` [s] the setting it came from."""

    at_s: float
    timeout_s: float
    setting: str = STARTUP_SETTING

    @classmethod
    def after(cls, timeout_s: float, clock: Clock, setting: str = STARTUP_SETTING) -> Deadline:
        return cls(clock.monotonic_s() + timeout_s, timeout_s, setting)

    def left_s(self, now: float) -> float:
        """Time left [s] (<= 0: passed)."""
        return self.at_s - now

    def passed(self, now: float) -> bool:
        return now > self.at_s


def until_reachable(attempt: Callable[[], T], *, what: str, deadline: Deadline, period_s: float,
                    log: logging.Logger, clock: Clock, wait: Wait,
                    unreachable: tuple[type[BaseException], ...] = (OSError,), failed: str = "not reachable") -> T:
    """``attempt()``, again every ``period_s`` [s] while it raises one of ``unreachable``, until ``deadline``.

    ``what`` names the device (``the UR Dashboard at 127.0.0.1:29999``), ``failed`` what went wrong (``not
    reachable``, ``cannot be opened``): ``DeviceError("<what> <failed> within startup_timeout_s 30 s (12
    attempts): <error>")``. Stopped while waiting (``wait`` True): a DeviceError saying so."""
    count = 0
    while True:
        count += 1
        try:
            return attempt()
        except unreachable as error:
            left = deadline.left_s(clock.monotonic_s())
            if left <= 0.0:
                raise DeviceError(f"{what} {failed} within {deadline.setting} {deadline.timeout_s:g} s ({count} "
                                  f"attempts): {error}") from None
            pause = min(period_s, left)
            log.warning("start-up: %s %s (attempt %d): %s; trying again in %.1f s", what, failed, count, error, pause)
            if wait(pause):
                raise DeviceError(f"{what} {failed}: stopped during the start-up ({count} attempts)") from None


class RetryTimer:
    """At most once every ``period_s`` [s]: :meth:`due` is True once, then not before the period has passed."""

    def __init__(self, period_s: float, *, first_s: float = -float("inf")) -> None:
        self.period_s = period_s
        self._next_s = first_s

    def due(self, now: float) -> bool:
        """True (and the next one a period later) if the time has come."""
        if now < self._next_s:
            return False
        self._next_s = now + self.period_s
        return True

    def postpone(self, now: float, delay_s: float | None = None) -> None:
        """Not due before ``now + delay_s`` (default: a period)."""
        self._next_s = now + (self.period_s if delay_s is None else delay_s)

    def wait_s(self, now: float) -> float:
        """Time until due [s] (0: due now)."""
        return max(0.0, self._next_s - now)


class DeviceLink(Generic[T]):
    """A connection-oriented device's link: ``open()`` makes the connection (or raises).

    :meth:`start` opens it at start-up (:func:`until_reachable`); after :meth:`lost`, :meth:`reconnect` tries
    ``open()`` again at most once every ``period_s``; a failure is logged (``first_level`` for the first after a
    loss, debug for the rest) and counted. ``reconnecting_on``: what a failed re-opening may raise (a refusal
    included: the device is tried again later), ``unreachable``: what at start-up means "try again"."""

    def __init__(self, what: str, open_link: Callable[[], T], *, period_s: float, log: logging.Logger,
                 clock: Clock, wait: Wait, unreachable: tuple[type[BaseException], ...] = (OSError,),
                 reconnecting_on: tuple[type[BaseException], ...] = (OSError,), failed: str = "not reachable",
                 first_level: int = logging.DEBUG) -> None:
        self.what = what
        self._open = open_link
        self._log = log
        self._clock = clock
        self._wait = wait
        self._unreachable = unreachable
        self._reconnecting_on = reconnecting_on
        self._failed = failed
        self._first_level = first_level
        self._timer = RetryTimer(period_s)
        self._failures = 0
        self.connections = 0
        """Connections made (the first and each reconnection)."""

    def start(self, deadline: Deadline) -> T:
        """The first connection, retried until ``deadline`` (see :func:`until_reachable`)."""
        link = until_reachable(self._open, what=self.what, deadline=deadline, period_s=self._timer.period_s,
                               log=self._log, clock=self._clock, wait=self._wait, unreachable=self._unreachable,
                               failed=self._failed)
        self.connections += 1
        return link

    def lost(self, now: float) -> None:
        """The connection is gone: the next attempt a period from ``now``."""
        self._timer.postpone(now)
        self._failures = 0

    def wait_s(self, now: float) -> float:
        """Time until the next attempt [s]."""
        return self._timer.wait_s(now)

    def reconnect(self, now: float) -> T | None:
        """A new connection if an attempt is due and succeeds, else None."""
        if not self._timer.due(now):
            return None
        try:
            link = self._open()
        except self._reconnecting_on as error:
            self._failures += 1
            level = self._first_level if self._failures == 1 else logging.DEBUG
            self._log.log(level, "%s %s (attempt %d): %s; trying again every %g s", self.what, self._failed,
                          self._failures, error, self._timer.period_s)
            return None
        self._failures = 0
        self.connections += 1
        return link


class FaultLatch:
    """Whether the backend commands the device, and the fault that stopped it, kept until it commands again.

    :meth:`trip` stops commanding; the first fault while commanding is the cause (one while stopped replaces no
    cause). After a fault the backend may start again (:attr:`may_start`) only with ``resume_after_fault``;
    :meth:`resume` commands again and clears the cause. Pure state: the caller holds its own lock."""

    def __init__(self, resume_after_fault: bool) -> None:
        self.resume_after_fault = resume_after_fault
        self.commanding = False
        self.may_start = True
        self.cause: str | None = None

    def trip(self, why: str) -> bool:
        """A fault: commanding stops; True if it was commanding (the cause is then ``why``)."""
        was = self.commanding
        self.commanding = False
        if self.cause is None or was:
            self.cause = why
        if was:
            self.may_start = self.resume_after_fault
        return was

    def resume(self) -> str | None:
        """Commanding (again): returns the cause it clears (None at the first start)."""
        was, self.cause = self.cause, None
        self.commanding = True
        return was

    def release(self) -> None:
        """Closing: not commanding (the cause stays for :attr:`cause`)."""
        self.commanding = False
