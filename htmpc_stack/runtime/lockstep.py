"""The lockstep runner and its tools: nodes follow simulated time, driven by message stamps, not the wall clock.

In lockstep the arm joint state and the odometry are stamped with the plant instant they were read at,
and the base pose is transmitted at it (its ``stamp_ns`` is the capture time, up to the motion-capture
latency earlier). A node that follows simulated time serves an instant once all three belong to it
(:func:`state_instant`). Its tick waits for its inputs on an :class:`InstantGate`, which input hooks
notify; the runner calls the tick back to back.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

from htmpc_stack.messages import ArmJointState, BaseOdometry, BasePose
from htmpc_stack.runtime.runner import Runner

T = TypeVar("T")

POLL_S = 0.05
"""Longest single wait of a gate before it checks for shutdown again [s]."""


def state_instant(arm: ArmJointState | None, odom: BaseOdometry | None, pose: BasePose | None) -> int | None:
    """The instant [ns] all three state messages belong to, or None (one missing, or they differ)."""
    if arm is None or odom is None or pose is None:
        return None
    if odom.stamp_ns != arm.stamp_ns or pose.transmit_stamp_ns != arm.stamp_ns:
        return None
    return arm.stamp_ns


class InstantGate:
    """Where a lockstep tick waits for its inputs: subscription hooks call :meth:`notify` (cheap, any thread)."""

    def __init__(self, stopping: Callable[[], bool]) -> None:
        self._condition = threading.Condition()
        self._stopping = stopping

    def notify(self, _message: object = None) -> None:
        """An input arrived (or the node stops): wake the waiting tick. Usable as an ``on_message`` hook."""
        with self._condition:
            self._condition.notify_all()

    def wait(self, ready: Callable[[], bool], timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` [s, wall time] for ``ready()``; False at the timeout or once the node stops."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while not ready():
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or self._stopping():
                    return False
                self._condition.wait(min(remaining, POLL_S))
        return True


class LockstepRunner(Runner):
    """Runs a node on simulated time: no deadlines, nothing waits on the wall clock for the run's sake.

    Without ``idle_period_s`` the tick is called back to back: each waits for its own instant's inputs (on
    an :class:`InstantGate`). With it, the node's lockstep work happens as messages arrive (its hooks) and
    the tick is housekeeping (silence watch), called once per ``idle_period_s`` [s].
    """

    def __init__(self, idle_period_s: float | None = None) -> None:
        self.idle_period_s = idle_period_s
        self.deadline_misses = 0

    def run(self, tick: Callable[[], None], stop: threading.Event, stopping: Callable[[], bool]) -> None:
        while not stopping():
            tick()
            if self.idle_period_s is not None:
                stop.wait(self.idle_period_s)

    def select(self, *, realtime: Callable[[], T], lockstep: Callable[[], T]) -> T:
        return lockstep()

    @property
    def blocking_publishers(self) -> bool:
        return True
