"""What a motion-capture backend is: newest frames out; and the registry of backends."""

from __future__ import annotations

from abc import ABC, abstractmethod

from drivers.registry import BackendRegistry
from mocap_bridge.frame import MocapFrame


class MocapBackend(ABC):
    """A source of motion-capture frames; the bridge calls :meth:`read` once per tick, then :meth:`close`."""

    @abstractmethod
    def read(self) -> MocapFrame | None:
        """The newest frame not returned before, or None if there is none."""

    def close(self) -> None:  # noqa: B027  (an optional hook, not an abstract method)
        """Release the connection; the default has none to release."""


MOCAP_BACKENDS = BackendRegistry("motion-capture backend", {"sim": "mocap_bridge.sim_backend:SimMocapBackend"})
"""Backends by the profile's ``backend`` setting; each is built as ``cls(node, config)``."""
