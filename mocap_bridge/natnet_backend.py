"""Motion-capture backend ``natnet``: an OptiTrack Motive NatNet client, unicast (never multicast), written on
:mod:`protocols.natnet` (no third-party client: see docs/MOCAP_EMULATOR.md).

One UDP socket on a free port (bound to 127.0.0.1 when Motive is on loopback, as in the tests and the hil
profile; to every interface for a Motive on the lab network) talks to Motive's command port (``natnet.command_port``):
it sends CONNECT with the wanted bitstream (``natnet.version``; ``server``: whatever the server streams), settles
the bitstream (below), asks for the model definitions (rigid body names by id) and receives the frames Motive
sends to that address (the SDK's PacketClient reads unicast frames on its command socket too,
whoenig/NatNetSDKCrossplatform@a2eb0c0 ``samples/PacketClient/PacketClient.cpp:478-480``). A receive thread does
it all; it sends KEEPALIVE every second, CONNECT again every second while there is no SERVERINFO or no packet for
``RECONNECT_AFTER_S`` (a restarted Motive has forgotten its unicast clients), and asks for the model definitions
again when a frame holds an id it does not know or flags "tracked models changed" (params bit 1); a body no
longer in the definitions is dropped at once (a body renamed in Motive is published under its new name).

The bitstream: SERVERINFO names the server's own NatNet version S (the SDK's PacketClient keeps it apart from the
stream's, PacketClient.cpp:418-430). With ``natnet.version: server`` and S one this bridge decodes (3.0, 3.1, 4.0,
4.1), S is streamed; with a version W set and S the same, W. Otherwise the bridge asks for a bitstream with the
REQUEST ``Bitstream,M.m`` (as the SDK's Python sample does, Vortex5Root/NatNetSDK_4.1.0@6764d86
``natnetsdk/NatNetClient.py:158``): W first when set and not newer than S, then 4.1 and down, each not newer
than S, until one is answered 0 (a RESPONSE string also counts as success, as in PacketClient.cpp:445-453). A
request unanswered for ``REQUEST_TIMEOUT_S`` is sent again, ``REQUEST_TRIES`` times in all, then counts as
refused. When every candidate is refused the bridge logs an error naming S and what it decodes, and connects again
only after ``NEGOTIATION_RETRY_S``. Frames are not decoded until the bitstream is settled.

Frames: rigid bodies are mapped by NAME. Each pose is converted once from the capture frame (``up_axis``,
:func:`mocap_bridge.axes.capture_to_world`) to the world frame; ``base_body`` becomes the planar base
pose (x, y and the yaw of its orientation), the others (``bodies``, or all when empty) tracked bodies. A body
whose params bit 0 is clear, or which was not updated for ``stale_after_s``, is lost: named in the frame's
``lost``, and for the base ``base`` is None, so the bridge withholds the pose. When the stream stops, once
``stale_after_s`` has passed :meth:`read` returns one frame with every known body lost, then None.

Stamps: NatNet >= 3 carries the camera mid-exposure and transmit stamps in ticks of the server's clock
(SERVERINFO's frequency), so a frame is stamped at its arrival on the stack clock minus the latency the
server reports (transmit - mid-exposure); the network delay on loopback is not corrected for.

The decisions are :class:`~mocap_bridge.natnet_session.NatNetSession` (datagrams and time in, packets out); this
module is the shell around it: the socket, the receive thread and a lock.
"""

from __future__ import annotations

import ipaddress
import socket
import threading
import time

from htmpc_stack.node import Node
from mocap_bridge.backend_settings import NatNetSettings
from mocap_bridge.capture_backend import CaptureBackend
from mocap_bridge.config import MocapConfig
from mocap_bridge.errors import MocapError
from mocap_bridge.frame import MocapFrame
from mocap_bridge.natnet_session import NatNetSession
from protocols.natnet.packets import MessageId, Version, encode_empty

RECEIVE_TIMEOUT_S = 0.1
"""The socket's receive timeout [s]: how often the thread sends what is due and looks at the stop flag."""


def _loopback(host: str) -> bool:
    """Whether ``host`` names this machine's loopback (a name that does not resolve is not)."""
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


class NatNetMocapBackend(CaptureBackend):
    """The ``natnet`` backend (see the module): built by the bridge as ``NatNetMocapBackend(node, config)``."""

    Settings = NatNetSettings

    def __init__(self, node: Node, config: MocapConfig) -> None:
        self._log = node.log
        self._now_ns = node.now_ns
        settings = NatNetSettings.of(config)
        self._server = (settings.host, settings.command_port)
        self._lock = threading.Lock()  # the session, against the receive thread
        self._stop = threading.Event()
        self._session = NatNetSession(settings, self._log)
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        local = "127.0.0.1" if _loopback(settings.host) else ""
        try:
            self._socket.bind((local, 0))
            self._socket.settimeout(RECEIVE_TIMEOUT_S)
        except OSError as error:
            self._socket.close()
            raise MocapError(f"natnet: cannot open a UDP socket on {local or 'any interface'}: {error}") from None
        self._thread = threading.Thread(target=self._run, name="natnet-backend", daemon=True)
        self._thread.start()

    # -- the bridge's side ----------------------------------------------------------------------------------
    def read(self) -> MocapFrame | None:
        with self._lock:
            return self._session.take_frame(time.monotonic(), self._now_ns())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._send([encode_empty(MessageId.DISCONNECT)])
        self._socket.close()

    @property
    def version(self) -> Version | None:
        """The bitstream version streamed to this client (None until settled)."""
        return self._session.version

    @property
    def server_version(self) -> Version | None:
        """The server's own NatNet version, from SERVERINFO."""
        return self._session.server_version

    @property
    def connected(self) -> bool:
        """SERVERINFO received (and not lost to silence since)."""
        return self._session.version is not None

    @property
    def body_names(self) -> dict[int, str]:
        with self._lock:
            return dict(self._session.names)

    @property
    def frames_received(self) -> int:
        return self._session.frames_received

    @property
    def rejected_packets(self) -> int:
        return self._session.rejected_packets

    @property
    def session(self) -> NatNetSession:
        """The decisions (for tests; hold no reference across threads)."""
        return self._session

    # -- the receive thread -----------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                packets = self._session.tick(time.monotonic())
            self._send(packets)
            try:
                datagram, address = self._socket.recvfrom(65535)
            except TimeoutError:
                continue
            except OSError:  # ICMP port unreachable from a server that is down, or the socket closed
                if self._stop.wait(0.1):
                    return
                continue
            with self._lock:
                packets = self._session.datagram(datagram, time.monotonic(), self._now_ns(), address)
            self._send(packets)

    def _send(self, packets: list[bytes]) -> None:
        for packet in packets:
            try:
                self._socket.sendto(packet, self._server)
            except OSError as error:
                self._log.debug("natnet: send failed: %s", error)
