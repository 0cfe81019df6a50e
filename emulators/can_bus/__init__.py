"""An emulated CAN bus for the Ridgeback's Puma motor drivers: an in-process bus and its TCP front-ends.

``bus.VirtualCanBus``: nodes, listeners, fault injection; ``slcan_server.SlcanBusServer``: the bus over
TCP for python-can's ``slcan`` interface (``channel="socket://127.0.0.1:PORT"``).
"""

from emulators.can_bus.bus import VirtualCanBus
from emulators.can_bus.slcan_server import SlcanBusServer

__all__ = ["SlcanBusServer", "VirtualCanBus"]
