"""What a motion-capture backend is: newest frames out; and the registry of backends."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

from htmpc_stack.registry import Backend, BackendRegistry
from mocap_bridge.errors import MocapError
from mocap_bridge.frame import MocapFrame

FrameSink = Callable[[MocapFrame, int], None]
"""Lockstep: publishes a frame with its transmit stamp [ns, simulated time]; must not raise."""


class MocapBackend(Backend, ABC):
    """A source of motion-capture frames; the bridge calls :meth:`read` once per tick, then :meth:`close`.

    As every :class:`~htmpc_stack.registry.Backend`, the class declares its ``Settings``, whether it
    ``supports_lockstep`` and ``probe(config)``.

    In lockstep the bridge instead calls :meth:`start_lockstep` once, never :meth:`read`, then :meth:`close`.
    """

    @abstractmethod
    def read(self) -> MocapFrame | None:
        """The newest frame not returned before, or None if there is none."""

    def start_lockstep(self, sink: FrameSink) -> None:
        """From now on hand ``sink`` exactly one frame per instant of simulated time, as the instant arrives.

        Only a backend on the plant's simulated time can; the default raises MocapError.
        """
        raise MocapError(f"{type(self).__name__} does not run on simulated time: it cannot run in lockstep")

    def close(self) -> None:  # noqa: B027  (an optional hook, not an abstract method)
        """Release the connection (in lockstep, stop calling the sink); the default has none to release."""


MOCAP_BACKENDS = BackendRegistry("motion-capture backend", {
    "sim": "mocap_bridge.sim_backend:SimMocapBackend",
    "natnet": "mocap_bridge.natnet_backend:NatNetMocapBackend",
    "vrpn": "mocap_bridge.vrpn_backend:VrpnMocapBackend",
})
"""Backends by the profile's ``backend`` setting; each is built as ``cls(node, config)``."""
