"""The hardware side of a velocity-controlled driver: what every backend (sim, RTDE, CAN) implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

R = TypeVar("R")
"""The backend's reading type (e.g. arm joint state, base wheel odometry)."""


class VelocityBackend(ABC, Generic[R]):
    """Sends velocity commands to the hardware and returns its readings.

    The driver calls :meth:`send` and :meth:`read` once per tick from its loop thread, then
    :meth:`close` once on shutdown after it has commanded zero. Commands arrive already limited.
    A backend whose readings arrive on a thread of its own (a receive loop, a subscription) calls
    :meth:`notify_reading` on arrival, so that the driver publishes them without waiting for its tick.
    """

    _reading_listener: Callable[[], None] | None = None

    def on_reading(self, listener: Callable[[], None]) -> None:
        """Register the driver's ``listener``, called (on the backend's thread) when a reading arrives."""
        self._reading_listener = listener

    def notify_reading(self) -> None:
        """Tell the driver a new reading is available (cheap; the driver then calls :meth:`read`)."""
        if self._reading_listener is not None:
            self._reading_listener()

    @abstractmethod
    def send(self, velocity: NDArray[np.float64]) -> None:
        """Command ``velocity`` (one value per axis, in the driver's units), held until the next call."""

    @abstractmethod
    def read(self) -> R | None:
        """The newest reading not returned before, or None if there is none."""

    def close(self) -> None:
        """Release the connection; the default has none to release."""
