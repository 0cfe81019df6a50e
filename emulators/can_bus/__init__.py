"""An emulated CAN bus for the Ridgeback's Puma motor drivers: an in-process bus and its TCP front-ends.

``bus.VirtualCanBus``: nodes, listeners, fault injection; ``slcan_server.SlcanBusServer``: the bus over
TCP for python-can's ``slcan`` interface (``channel="socket://127.0.0.1:PORT"``);
``socketcand_server.SocketcandBusServer``: the same for python-can's ``socketcand`` interface. Both
servers may share one bus (``bus=``); ``tcp``: their common threads and close.
"""

from emulators.can_bus.bus import VirtualCanBus
from emulators.can_bus.slcan_server import SlcanBusServer
from emulators.can_bus.socketcand_server import SocketcandBusServer

__all__ = ["SlcanBusServer", "SocketcandBusServer", "VirtualCanBus"]
