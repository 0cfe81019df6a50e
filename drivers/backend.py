"""The hardware side of a velocity-controlled driver: what every backend (sim, RTDE, CAN) implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar, Generic, Protocol, TypeVar

import numpy as np
from numpy.typing import NDArray

from htmpc_stack.registry import Backend


class StampedReading(Protocol):
    """What the driver needs of every reading: its time."""

    @property
    def stamp_ns(self) -> int:
        """Time of the measurement [ns, stack clock]."""
        ...


R = TypeVar("R", bound=StampedReading)
"""The backend's reading type (e.g. arm joint state, base wheel odometry)."""


class VelocityBackend(Backend, ABC, Generic[R]):
    """Sends velocity commands to the hardware and returns its readings.

    As every :class:`~htmpc_stack.registry.Backend`, the class declares its ``Settings``, whether it
    ``supports_lockstep`` and ``probe(config)``; the driver builds it as ``cls(node, config)``.

    The driver calls :meth:`send` from its loop thread once per tick in real time, and from the thread
    that delivered the stack command in lockstep (one call at a time, never concurrently); it calls
    :meth:`close` once on shutdown after it has commanded zero. Commands arrive already limited.

    Readings: a backend whose readings arrive on a thread of its own (a receive loop, a subscription)
    sets :attr:`announces_readings` and calls :meth:`announce` with each reading as it arrives, so that
    the driver publishes it without waiting for its tick; the driver then never calls :meth:`read`.
    Otherwise the driver calls :meth:`read` once per tick.
    """

    announces_readings: ClassVar[bool] = False
    """True if the backend calls :meth:`announce` with every reading."""

    _reading_listener: Callable[[R], None] | None = None

    @abstractmethod
    def send(self, velocity: NDArray[np.float64], *, stamp_ns: int | None = None, source_stamp_ns: int = 0) -> None:
        """Command ``velocity`` (one value per axis, in the driver's units), held until the next call.

        ``stamp_ns`` [ns, stack clock]: the time the command is for, that of the stack command it executes
        in lockstep; None: now. ``source_stamp_ns``: the stack command's provenance (0: none). A backend
        whose hardware has no use for them ignores both.
        """

    @abstractmethod
    def read(self) -> R | None:
        """The newest reading not returned before, or None if there is none."""

    def close(self) -> None:
        """Release the connection; the default has none to release."""

    def fault(self) -> str | None:
        """Why the hardware does not execute commands now (in its own words where it gave any), or None.

        The driver reports the node ``degraded`` while there is one; the default backend has no faults.
        """
        return None

    @property
    def executing(self) -> bool:
        """True while :meth:`send` reaches the hardware's motion; False while the backend drops commands (a
        fault, waiting for the robot to be ready). The driver then holds its limiter at rest, so that commanding
        resumes from rest within the acceleration bounds, never with a step. The default always executes."""
        return True

    def on_reading(self, listener: Callable[[R], None]) -> None:
        """Register the driver's ``listener`` for announced readings; readings announced before are dropped."""
        self._reading_listener = listener

    def announce(self, reading: R) -> None:
        """Hand a reading that just arrived to the driver, on the backend's thread (see the class docstring)."""
        listener = self._reading_listener
        if listener is not None:
            listener(reading)
