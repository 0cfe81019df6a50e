"""``SocketcandBusServer``: the bus for python-can's ``socketcand`` clients (raw mode), over TCP.

``can.Bus(interface="socketcand", host="127.0.0.1", port=PORT, channel="can0")``. The server greets
``< hi >``, answers ``< open CHANNEL >`` (only its own channel name, else ``< error could not open bus >``)
and ``< rawmode >`` with ``< ok >``, then delivers every bus frame as ``< frame ID SECS.USECS DATA >`` and
puts every ``< send ... >`` on the bus (sending is allowed once the channel is open). ``< echo >`` is
answered ``< echo >``; any other element, and garbage, is logged and ignored (an ``< error ... >`` reply
would reach python-can as a malformed error frame).

python-can reads each ``< ok >`` with a single ``recv`` and fails if a frame is glued to it, so a client
receives the bus's frames only from :data:`RAWMODE_GRACE_S` after its ``< ok >`` to ``< rawmode >``
(like a node joining a bus, it misses what was sent before; 0.2 s leaves a loaded machine time to read
the ``< ok >``).

Bus off, unlike SLCAN, is expressed: on going off every raw-mode client receives
``< error 00000040 ... >`` (Linux CAN_ERR_BUSOFF: python-can yields an error frame with arbitration id
0x40), on coming back ``< error 00000100 ... >`` (CAN_ERR_RESTARTED); in between nothing is delivered and
sends are dropped.
"""

from __future__ import annotations

import logging
import socket
import time
from typing import Final

from emulators.can_bus.bus import VirtualCanBus
from emulators.can_bus.tcp import TcpBusServer, TcpClient
from protocols.can_frame import CanFrame
from protocols.socketcand.codec import (
    CAN_ERR_BUSOFF,
    CAN_ERR_RESTARTED,
    HI,
    OK,
    SocketcandCommand,
    SocketcandDecoder,
    SocketcandElementError,
    encode_command,
    encode_error,
    encode_frame,
)

log = logging.getLogger(__name__)

RAWMODE_GRACE_S: Final = 0.2


class _SocketcandClient(TcpClient):
    def __init__(self, server: TcpBusServer, conn: socket.socket, number: int) -> None:
        super().__init__(server, conn, number)
        self.decoder = SocketcandDecoder()
        self.opened = False
        self.raw_since: float | None = None

    @property
    def is_receiving(self) -> bool:
        with self.state_lock:
            return (self.alive and self.raw_since is not None
                    and time.monotonic() - self.raw_since >= RAWMODE_GRACE_S)

    def greet(self) -> None:
        self.write(HI)

    def receive(self, frame: CanFrame) -> None:
        if frame.is_remote or not self.is_receiving:
            return
        self.write(encode_frame(frame, time.time()))

    def on_bus_off(self, off: bool) -> None:
        with self.state_lock:
            raw = self.raw_since is not None
        if raw:
            self.write(encode_error(CAN_ERR_BUSOFF if off else CAN_ERR_RESTARTED, time.time()))

    def on_bytes(self, chunk: bytes) -> None:
        server = self.server
        assert isinstance(server, SocketcandBusServer)
        for item in self.decoder.feed(chunk):
            if isinstance(item, SocketcandElementError):
                log.info("socketcand client %d: %s", self.number, item.reason)
            elif isinstance(item, CanFrame):
                with self.state_lock:
                    opened = self.opened
                if opened:
                    server.bus.publish(item, self.node)
                else:
                    log.info("socketcand client %d sent a frame before < open >", self.number)
            else:
                self._command(item, server)

    def _command(self, command: SocketcandCommand, server: SocketcandBusServer) -> None:
        if command.verb == "open":
            if command.args == (server.can_channel,):
                with self.state_lock:
                    self.opened = True
                self.write(OK)
            else:
                self.write(b"< error could not open bus >")
        elif command.verb == "rawmode" and not command.args:
            with self.state_lock:
                opened = self.opened
            if opened:
                self.write(OK)
                with self.state_lock:
                    self.raw_since = time.monotonic()
            else:
                log.info("socketcand client %d asked for raw mode before < open >", self.number)
        elif command.verb == "echo":
            self.write(encode_command("echo"))
        else:
            log.info("socketcand client %d: unsupported element %s %s", self.number, command.verb, command.args)


class SocketcandBusServer(TcpBusServer):
    """A CAN bus served over TCP as socketcand raw mode, one node per connection (see the module docstring)."""

    client_type = _SocketcandClient

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, bus: VirtualCanBus | None = None,
                 seed: int | None = 0, can_channel: str = "can0") -> None:
        self.can_channel = can_channel
        super().__init__(host, port, bus=bus, seed=seed)
