"""An in-process classic CAN bus: nodes attach, every frame a node puts on it reaches all the others.

The bus is the shared core of the TCP servers of this package (``SlcanBusServer``, and any other
front-end): each connected client is a node, and in-process code (the emulated motor drivers) is one more
node through :meth:`VirtualCanBus.send` and :meth:`VirtualCanBus.add_listener`.

Decisions:

- Like a real CAN controller, a node never receives its own frames; the in-process side counts as one
  node, so a listener does not see what :meth:`send` puts on the bus, only the clients' data frames
  (remote frames reach the clients only).
- Deliveries are serialised by one re-entrant lock, so every node sees the frames in the same order and a
  listener may :meth:`send` a reply from inside its call (it runs on the thread of the client whose frame
  it receives). A listener that raises is logged and the bus goes on.
- Fault injection: :meth:`set_bus_off` (nothing is delivered, either way, while off) and
  :attr:`drop_rate` (the probability a frame is lost on the wire for every receiver; seeded RNG).
"""

from __future__ import annotations

import logging
import math
import random
import threading
from collections.abc import Callable
from itertools import count

from protocols.can_frame import CanFrame
from stackbase.errors import InputError

log = logging.getLogger(__name__)

Listener = Callable[[int, bytes, bool], None]
"""``listener(arbitration_id, data, is_extended)``."""
NodeSink = Callable[[CanFrame], None]
"""A node's receive callback (it must not block for long: a TCP client writes with a timeout)."""


class VirtualCanBus:
    """A thread-safe in-process CAN bus with fault injection."""

    def __init__(self, *, seed: int | None = 0) -> None:
        self._lock = threading.RLock()
        self._nodes: dict[int, NodeSink] = {}
        self._listeners: list[Listener] = []
        self._ids = count(1)
        self._rng = random.Random(seed)
        self._drop_rate = 0.0
        self._bus_off = False
        self._bus_off_hooks: list[Callable[[bool], None]] = []
        self.delivered = 0
        """Frames put on the bus and delivered (to zero or more receivers)."""
        self.dropped = 0
        """Frames lost: by :attr:`drop_rate` or because the bus was off."""

    # Nodes and listeners.
    def attach(self, sink: NodeSink, on_bus_off: Callable[[bool], None] | None = None) -> int:
        """Attach a node; returns its id (for :meth:`publish` and :meth:`detach`)."""
        with self._lock:
            node = next(self._ids)
            self._nodes[node] = sink
            if on_bus_off is not None:
                self._bus_off_hooks.append(on_bus_off)
                on_bus_off(self._bus_off)
            return node

    def detach(self, node: int, on_bus_off: Callable[[bool], None] | None = None) -> None:
        with self._lock:
            self._nodes.pop(node, None)
            if on_bus_off is not None and on_bus_off in self._bus_off_hooks:
                self._bus_off_hooks.remove(on_bus_off)

    @property
    def node_count(self) -> int:
        with self._lock:
            return len(self._nodes)

    def add_listener(self, listener: Listener) -> None:
        """Call ``listener(arbitration_id, data, is_extended)`` for every data frame from a node."""
        with self._lock:
            self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        with self._lock:
            if listener in self._listeners:
                self._listeners.remove(listener)

    # Fault injection.
    @property
    def drop_rate(self) -> float:
        return self._drop_rate

    @drop_rate.setter
    def drop_rate(self, rate: float) -> None:
        if not (isinstance(rate, int | float) and math.isfinite(rate) and 0.0 <= rate <= 1.0):
            raise InputError(f"drop_rate is a probability in [0, 1], got {rate!r}")
        with self._lock:
            self._drop_rate = float(rate)

    @property
    def bus_off(self) -> bool:
        return self._bus_off

    def set_bus_off(self, off: bool) -> None:
        """Take the bus off (True) or back on (False): nothing is delivered, either way, while off."""
        with self._lock:
            self._bus_off = bool(off)
            for hook in list(self._bus_off_hooks):
                hook(self._bus_off)

    # Traffic.
    def send(self, arbitration_id: int, data: bytes, is_extended: bool = True) -> bool:
        """Put a data frame on the bus from in-process (to every node); False if it was lost."""
        return self.publish(CanFrame(arbitration_id, bytes(data), is_extended), None)

    def publish(self, frame: CanFrame, source: int | None) -> bool:
        """Deliver ``frame`` from node ``source`` (None = in-process) to every other node and, when it comes
        from a node and is a data frame, to the listeners. False if it was lost."""
        with self._lock:
            if self._bus_off or (self._drop_rate > 0.0 and self._rng.random() < self._drop_rate):
                self.dropped += 1
                return False
            self.delivered += 1
            for node, sink in list(self._nodes.items()):
                if node != source:
                    try:
                        sink(frame)
                    except Exception:  # a node's failure is its own: the bus goes on
                        log.exception("CAN node %d failed to receive a frame", node)
            if source is not None and not frame.is_remote:
                for listener in list(self._listeners):
                    try:
                        listener(frame.arbitration_id, frame.data, frame.is_extended)
                    except Exception:
                        log.exception("CAN bus listener %r failed", listener)
            return True
