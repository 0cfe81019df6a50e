"""The TCP plumbing the bus servers share: an accepting thread, one thread per client, a clean close.

Each client is one node of a :class:`~emulators.can_bus.bus.VirtualCanBus`. A client's thread reads its
socket and hands the bytes to the protocol (:meth:`TcpClient.on_bytes`); deliveries from the bus are
written by the delivering thread with a send timeout (a client that stops reading for
``SEND_TIMEOUT_S`` leaves the bus). :meth:`TcpBusServer.close` stops accepting, shuts every client
socket down, joins every thread and closes every socket (the life cycle of :class:`~emulators.service.EmulatorService`).
"""

from __future__ import annotations

import socket
import threading

from emulators.can_bus.bus import Listener, VirtualCanBus
from emulators.service import JOIN_TIMEOUT_S, EmulatorService
from protocols.can_frame import CanFrame

POLL_S = 0.1
SEND_TIMEOUT_S = 5.0


class TcpClient:
    """One connection: a bus node. Subclasses implement :meth:`on_bytes` and :meth:`receive`."""

    def __init__(self, server: TcpBusServer, conn: socket.socket, number: int) -> None:
        self.server = server
        self.conn = conn
        self.number = number
        self.write_lock = threading.Lock()
        self.state_lock = threading.Lock()  # the protocol state, against the bus-delivery threads
        self.alive = True
        self.node = 0
        self.thread = threading.Thread(target=self.run, name=f"{type(server).__name__}-client-{number}", daemon=True)

    @property
    def is_receiving(self) -> bool:
        """Whether the bus's frames are delivered to this client now."""
        return self.alive

    def write(self, data: bytes) -> None:
        if not data or not self.alive:
            return
        with self.write_lock:
            try:
                self.conn.sendall(data)
            except OSError:  # a client that does not read, or is gone, leaves the bus
                self.alive = False

    def greet(self) -> None:
        """Called once on the client's thread before reading (socketcand's ``< hi >``)."""

    def on_bytes(self, chunk: bytes) -> None:
        raise NotImplementedError

    def receive(self, frame: CanFrame) -> None:
        raise NotImplementedError

    def on_bus_off(self, off: bool) -> None:
        """The bus went off (True) or back on (False)."""

    def run(self) -> None:
        bus = self.server.bus
        self.node = bus.attach(self.receive, self.on_bus_off)
        try:
            self.greet()
            while self.alive and not self.server.closing:
                try:
                    chunk = self.conn.recv(4096)
                except TimeoutError:
                    continue
                except OSError:
                    break
                if not chunk:
                    break
                self.on_bytes(chunk)
        finally:
            bus.detach(self.node, self.on_bus_off)
            self.alive = False
            try:
                self.conn.close()
            except OSError:
                pass


class TcpBusServer(EmulatorService):
    """A CAN bus served over TCP on ``host`` (127.0.0.1) and ``port`` (0 = any free port), from construction on."""

    client_type: type[TcpClient] = TcpClient

    def __init__(self, host: str = "127.0.0.1", port: int = 0, *, bus: VirtualCanBus | None = None,
                 seed: int | None = 0) -> None:
        super().__init__()
        self.thread_name = type(self).__name__
        self.bus = bus if bus is not None else VirtualCanBus(seed=seed)
        self._clients: list[TcpClient] = []
        self._clients_lock = threading.Lock()
        self._listener = socket.create_server((host, port))
        self._listener.settimeout(POLL_S)
        self.start()

    def _open(self) -> None:
        self._on_close(self._disconnect_clients)
        self._spawn(self._accept, "accept")

    @property
    def closing(self) -> bool:
        """:meth:`close` has been called: the accepting and client threads end."""
        return self.stopping

    @property
    def port(self) -> int:
        return int(self._listener.getsockname()[1])

    @property
    def client_count(self) -> int:
        """Connected clients."""
        with self._clients_lock:
            return sum(1 for client in self._clients if client.alive)

    @property
    def receiving_client_count(self) -> int:
        """Clients the bus's frames are delivered to (an SLCAN channel open, a socketcand client in raw mode)."""
        with self._clients_lock:
            return sum(1 for client in self._clients if client.is_receiving)

    def add_listener(self, listener: Listener) -> None:
        """``listener(arbitration_id, data, is_extended)`` for every client's data frame (on its thread)."""
        self.bus.add_listener(listener)

    def remove_listener(self, listener: Listener) -> None:
        self.bus.remove_listener(listener)

    def send(self, arbitration_id: int, data: bytes, is_extended: bool = True) -> bool:
        """A data frame from in-process to every client; False if it was lost (bus off, drop)."""
        return self.bus.send(arbitration_id, data, is_extended)

    def set_bus_off(self, off: bool) -> None:
        """Take the bus off or back on (the bus is shared with any other server on it)."""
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
            conn.settimeout(SEND_TIMEOUT_S)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            number += 1
            client = self.client_type(self, conn, number)
            with self._clients_lock:
                self._clients = [c for c in self._clients if c.thread.is_alive()]
                self._clients.append(client)
            client.thread.start()

    def _wake(self) -> None:
        try:
            self._listener.close()
        except OSError:
            pass

    def _disconnect_clients(self) -> None:
        """Disconnect every client and join its thread (after the accepting thread has ended)."""
        with self._clients_lock:
            clients, self._clients = self._clients, []
        for client in clients:
            try:
                client.conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        for client in clients:
            if client.thread.ident is not None:
                client.thread.join(JOIN_TIMEOUT_S)
