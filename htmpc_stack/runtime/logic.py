"""What node logic is: inputs in, outputs out, time passed in; no bus, no clock, no threads.

A node's logic is a plain class. A runner (:mod:`htmpc_stack.runtime.realtime`,
:mod:`htmpc_stack.runtime.lockstep`) or a test calls it with the newest inputs, each an :class:`Input`
snapshot, and a :class:`Now`; the logic returns what to publish, and the node's shell publishes it.
Tests drive logic with scripted inputs and a :class:`~htmpc_stack.runtime.clock.FakeClock`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

from htmpc_stack.runtime.clock import Clock

T = TypeVar("T")
I_contra = TypeVar("I_contra", contravariant=True)
O_co = TypeVar("O_co", covariant=True)


@dataclass(frozen=True)
class Now:
    """The time of one call into logic: ``monotonic_s`` [s] for ages and periods, ``stamp_ns`` [ns] the stack
    clock (wall time in real time, simulated time in lockstep) for stamps and controller time."""

    monotonic_s: float
    stamp_ns: int

    @classmethod
    def of(cls, clock: Clock) -> Now:
        """The clock's current time."""
        return cls(clock.monotonic_s(), clock.wall_ns())


@dataclass(frozen=True)
class Input(Generic[T]):
    """One input at the time of a call: its newest valid message (None before the first), how long ago that
    arrived [s] (inf before the first; 0 in lockstep, where an instant's inputs are current by their stamps),
    how many valid messages arrived so far, and ``conflict``: the words of live evidence that the key is fed by
    two sources (:mod:`htmpc_stack.runtime.publishers`), None when there is none."""

    message: T | None = None
    age_s: float = math.inf
    received: int = 0
    conflict: str | None = None

    @classmethod
    def current(cls, message: T | None) -> Input[T]:
        """An input that is current whatever the wall clock says (lockstep, scripted tests)."""
        return cls(message, 0.0 if message is not None else math.inf, 0 if message is None else 1)

    def fresh(self, timeout_s: float) -> bool:
        """Present and no older than ``timeout_s`` [s]."""
        return self.message is not None and self.age_s <= timeout_s


class NodeLogic(Protocol[I_contra, O_co]):
    """The interface of a node's logic: one call per tick, and a health flag for the NodeStatus."""

    def tick(self, inputs: I_contra, now: Now) -> O_co:
        """Compute this tick's outputs from ``inputs`` at ``now``."""
        ...

    def degraded(self) -> bool:
        """True to report the node ``degraded`` (e.g. stale inputs); asked once per status period."""
        ...
