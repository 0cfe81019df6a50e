"""``SlcanBusServer``: a TCP server on 127.0.0.1 that *is* a CAN bus for python-can's ``slcan`` clients.

Each TCP client is one node, seen as a USB-serial SLCAN adapter would be (python-can:
``can.Bus(interface="slcan", channel="socket://127.0.0.1:PORT")``; the robot's MCU bridges its CAN bus as
SLCAN text, PROTOCOLS.md). The adapter behaviour (answers to ``C``, ``S8``, ``O``, ``V``, ``N``, ``F``,
frame acks, ``\\a`` for errors) is :class:`protocols.slcan.adapter.SlcanAdapter`; a garbage line is
answered ``\\a`` and the stream resynchronises at the next ``\\r`` (the connection survives it).

Every data or remote frame a client transmits (channel open) reaches every other client whose channel
is open, and data frames reach the in-process listeners; :meth:`SlcanBusServer.send` reaches every client.
Bus off (:meth:`SlcanBusServer.set_bus_off`): SLCAN cannot express an error frame, so clients see silence
(their own transmissions are answered ``\\a``; ``F`` reports the bus error). :attr:`drop_rate` loses frames
at random (seeded).

Threads: one accepting, one per client (it reads, answers, and delivers on the bus). :meth:`close` stops
them all, joins them and closes every socket; the server is also a context manager.
"""

from __future__ import annotations

import logging
import socket
import threading
from types import TracebackType

from emulators.can_bus.bus import Listener, VirtualCanBus
from protocols.can_frame import CanFrame
from protocols.slcan.adapter import SlcanAdapter
from protocols.slcan.codec import SlcanDecoder, SlcanLineError

log = logging.getLogger(__name__)

_POLL_S = 0.1
_SEND_TIMEOUT_S = 5.0
_JOIN_TIMEOUT_S = 5.0


class _Client:
    def __init__(self, server: SlcanBusServer, conn: socket.socket, number: int) -> None:
        self.server = server
        self.conn = conn
        self.adapter = SlcanAdapter(serial_number=f"EMU{number}")
        self.decoder = SlcanDecoder()
        self.write_lock = threading.Lock()
        self.alive = True
        self.node = 0
        self.thread = threading.Thread(target=self.run, name=f"slcan-bus-client-{number}", daemon=True)

    def write(self, data: bytes) -> None:
        if not data or not self.alive:
            return
        with self.write_lock:
            try:
                self.conn.sendall(data)
            except OSError:  # a client that does not read, or is gone, leaves the bus
                self.alive = False

    def receive(self, frame: CanFrame) -> None:
        with self.server.bus_lock:
            line = self.adapter.deliver(frame)
        self.write(line)

    def on_bus_off(self, off: bool) -> None:
        self.adapter.bus_off = off

    def run(self) -> None:
        bus = self.server.bus
        self.node = bus.attach(self.receive, self.on_bus_off)
        try:
            while self.alive and not self.server.closing:
                try:
                    chunk = self.conn.recv(4096)
                except TimeoutError:
                    continue
                except OSError:
                    break
                if not chunk:
                    break
                for item in self.decoder.feed(chunk):
                    if isinstance(item, SlcanLineError):
                        log.info("SLCAN client %s: %s", self.thread.name, item.reason)
                    with self.server.bus_lock:
                        response = self.adapter.handle(item)
                    self.write(response.reply)
                    if response.transmit is not None:
                        bus.publish(response.transmit, self.node)
        finally:
            bus.detach(self.node, self.on_bus_off)
            self.alive = False
            try:
                self.conn.close()
            except OSError:
                pass


class SlcanBusServer:
    """A CAN bus served over TCP as SLCAN, one node per connection (see the module docstring)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, bus: VirtualCanBus | None = None,
                 seed: int | None = 0) -> None:
        self.bus = bus if bus is not None else VirtualCanBus(seed=seed)
        self.bus_lock = threading.Lock()  # guards the adapters' state against the bus-delivery threads
        self.closing = False
        self._clients: list[_Client] = []
        self._clients_lock = threading.Lock()
        self._listener = socket.create_server((host, port))
        self._listener.settimeout(_POLL_S)
        self._accept_thread = threading.Thread(target=self._accept, name="slcan-bus-accept", daemon=True)
        self._accept_thread.start()

    @property
    def port(self) -> int:
        return int(self._listener.getsockname()[1])

    @property
    def channel(self) -> str:
        """python-can's channel for this server: ``socket://127.0.0.1:PORT``."""
        return f"socket://127.0.0.1:{self.port}"

    @property
    def client_count(self) -> int:
        with self._clients_lock:
            return sum(1 for client in self._clients if client.alive)

    @property
    def open_channel_count(self) -> int:
        """Clients whose SLCAN channel is open (they receive the bus's frames)."""
        with self._clients_lock, self.bus_lock:
            return sum(1 for client in self._clients if client.alive and client.adapter.is_open)

    def add_listener(self, listener: Listener) -> None:
        """``listener(arbitration_id, data, is_extended)`` for every client's data frame."""
        self.bus.add_listener(listener)

    def remove_listener(self, listener: Listener) -> None:
        self.bus.remove_listener(listener)

    def send(self, arbitration_id: int, data: bytes, is_extended: bool = True) -> bool:
        """A data frame from in-process to every client; False if it was lost (bus off, drop)."""
        return self.bus.send(arbitration_id, data, is_extended)

    def set_bus_off(self, off: bool) -> None:
        self.bus.set_bus_off(off)

    @property
    def drop_rate(self) -> float:
        return self.bus.drop_rate

    @drop_rate.setter
    def drop_rate(self, rate: float) -> None:
        self.bus.drop_rate = rate

    def _accept(self) -> None:
        number = 0
        while not self.closing:
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            if self.closing:
                conn.close()
                break
            conn.settimeout(_SEND_TIMEOUT_S)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            number += 1
            client = _Client(self, conn, number)
            with self._clients_lock:
                self._clients = [c for c in self._clients if c.thread.is_alive()]
                self._clients.append(client)
            client.thread.start()

    def close(self) -> None:
        """Stop accepting, disconnect every client, join every thread, close every socket (idempotent)."""
        self.closing = True
        try:
            self._listener.close()
        except OSError:
            pass
        self._accept_thread.join(_JOIN_TIMEOUT_S)
        with self._clients_lock:
            clients, self._clients = self._clients, []
        for client in clients:
            try:
                client.conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        for client in clients:
            if client.thread.ident is not None:
                client.thread.join(_JOIN_TIMEOUT_S)

    def __enter__(self) -> SlcanBusServer:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
