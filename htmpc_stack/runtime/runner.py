"""What a runner is: it decides when a node's tick runs; choosing one is the only real-time/lockstep decision."""

from __future__ import annotations

import threading
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


class Runner(ABC):
    """Calls a node's tick until stopped: paced by the wall clock, or back to back in lockstep.

    A node's shell that needs a different engine per mode (a control thread or an instant-by-instant
    engine) asks :meth:`select` for it, so no node body tests a ``lockstep`` flag.
    """

    deadline_misses: int = 0
    """Ticks whose work overran the period, since start (always 0 in lockstep)."""

    @abstractmethod
    def run(self, tick: Callable[[], None], stop: threading.Event, stopping: Callable[[], bool]) -> None:
        """Call ``tick`` until ``stopping()``; ``stop`` is set to end any wait early."""

    @abstractmethod
    def select(self, *, realtime: Callable[[], T], lockstep: Callable[[], T]) -> T:
        """Build the mode-specific part of a node: ``realtime()`` or ``lockstep()``, as this runner is."""

    @property
    @abstractmethod
    def blocking_publishers(self) -> bool:
        """Publishers block rather than drop under congestion (lockstep: a lost message would stall the run)."""
