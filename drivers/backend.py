"""The hardware side of a velocity-controlled driver: what every backend (sim, RTDE, CAN) implements."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

R = TypeVar("R")
"""The backend's reading type (e.g. arm joint state, base wheel odometry)."""


class VelocityBackend(ABC, Generic[R]):
    """Sends velocity commands to the hardware and returns its readings.

    The driver calls :meth:`send` and :meth:`read` once per tick from its loop thread, then
    :meth:`close` once on shutdown after it has commanded zero. Commands arrive already limited.
    """

    @abstractmethod
    def send(self, velocity: NDArray[np.float64]) -> None:
        """Command ``velocity`` (one value per axis, in the driver's units), held until the next call."""

    @abstractmethod
    def read(self) -> R | None:
        """The newest reading not returned before, or None if there is none."""

    def close(self) -> None:
        """Release the connection; the default has none to release."""
