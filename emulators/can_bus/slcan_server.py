"""``SlcanBusServer``: a TCP server on 127.0.0.1 that *is* a CAN bus for python-can's ``slcan`` clients.

Each TCP client is one node, seen as a USB-serial SLCAN adapter would be (python-can:
``can.Bus(interface="slcan", channel="socket://127.0.0.1:PORT")``, which needs pyserial for its
``socket://`` URL; the robot's MCU bridges its CAN bus as SLCAN text, PROTOCOLS.md). The adapter
behaviour (answers to ``C``, ``S8``, ``O``, ``V``, ``N``, ``F``, frame acks, ``\\a`` for errors) is
:class:`protocols.slcan.adapter.SlcanAdapter`; a garbage line is answered ``\\a`` and the stream
resynchronises at the next ``\\r`` (the connection survives it).

Every data or remote frame a client transmits (channel open) reaches every other client whose channel
is open, and data frames reach the in-process listeners; :meth:`send` reaches every open client.
A client that asks for timestamps (``Z1``) gets each frame stamped with the emulated adapter's millisecond
counter at its delivery (the monotonic clock modulo 60 000), as a Lawicel adapter stamps a frame off the bus.
Bus off (:meth:`set_bus_off`): SLCAN cannot express an error frame, so clients see silence (their own
transmissions are answered ``\\a``, which python-can ignores; ``F`` reports the bus error).
:attr:`drop_rate` loses frames at random (seeded). Threads and close: :mod:`emulators.can_bus.tcp`.
"""

from __future__ import annotations

import logging
import socket
import time

from emulators.can_bus.tcp import TcpBusServer, TcpClient
from protocols.can_frame import CanFrame
from protocols.slcan.adapter import SlcanAdapter
from protocols.slcan.codec import TIMESTAMP_MODULO_MS, SlcanDecoder, SlcanLineError

log = logging.getLogger(__name__)


def adapter_millis() -> int:
    """The emulated adapter's receive timestamp: a millisecond counter (the monotonic clock) modulo 60 000."""
    return int(time.monotonic() * 1000.0) % TIMESTAMP_MODULO_MS


class _SlcanClient(TcpClient):
    def __init__(self, server: TcpBusServer, conn: socket.socket, number: int) -> None:
        super().__init__(server, conn, number)
        self.adapter = SlcanAdapter(serial_number=f"EMU{number}")
        self.decoder = SlcanDecoder()

    @property
    def is_receiving(self) -> bool:
        with self.state_lock:
            return self.alive and self.adapter.is_open and not self.adapter.bus_off

    def receive(self, frame: CanFrame) -> None:
        with self.state_lock:
            line = self.adapter.deliver(frame, adapter_millis())
        self.write(line)

    def on_bus_off(self, off: bool) -> None:
        with self.state_lock:
            self.adapter.bus_off = off

    def on_bytes(self, chunk: bytes) -> None:
        for item in self.decoder.feed(chunk):
            if isinstance(item, SlcanLineError):
                log.info("SLCAN client %d: %s", self.number, item.reason)
            with self.state_lock:
                response = self.adapter.handle(item)
            self.write(response.reply)
            if response.transmit is not None:
                self.server.bus.publish(response.transmit, self.node)


class SlcanBusServer(TcpBusServer):
    """A CAN bus served over TCP as SLCAN, one node per connection (see the module docstring)."""

    client_type = _SlcanClient

    @property
    def channel(self) -> str:
        """python-can's channel for this server: ``socket://127.0.0.1:PORT``."""
        return f"socket://127.0.0.1:{self.port}"

    @property
    def open_channel_count(self) -> int:
        """Clients whose SLCAN channel is open (they receive the bus's frames)."""
        return self.receiving_client_count
