"""A live view for the Foxglove app: the foxglove-sdk WebSocket server on loopback, fed message by message.

``LiveView(host="127.0.0.1", port=8765)`` starts the server (WebSocket subprotocol ``foxglove.sdk.v1`` in
foxglove-sdk 0.30, the successor of ``foxglove.websocket.v1``, which this server refuses);
:meth:`LiveView.add_channel` advertises a channel with its schema (the stack's channels: ``json`` messages
with a ``jsonschema``; Foxglove's well-known channels likewise), :meth:`LiveView.log` sends one payload
as is, :meth:`LiveView.close` stops the server. The recorder (when its ``live_view`` setting is on) and
``htmpc-stack replay --live-view`` use it. Open Foxglove, "Open connection", ``ws://127.0.0.1:8765``.
"""

from __future__ import annotations

import ipaddress
import threading

import foxglove

from stackbase.errors import ConfigError

DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port."""


def check_loopback_host(host: str) -> str:
    """``host`` if it is an IPv4 loopback address (or ``localhost``), else raise ConfigError."""
    if host == "localhost":
        return "127.0.0.1"
    try:
        loopback = ipaddress.IPv4Address(host).is_loopback
    except (ipaddress.AddressValueError, ValueError):
        loopback = False
    if not loopback:
        raise ConfigError(f"live view host {host!r}: the live view serves on the IPv4 loopback only (127.x.x.x)")
    return host


class LiveView:
    """The Foxglove WebSocket server of one recording or replay; thread-safe.

    ``port`` 0 lets the OS choose (see :attr:`port`). Raises ConfigError for a non-loopback ``host``.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, *, name: str = "htmpc-stack") -> None:
        self.host = check_loopback_host(host)
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise ConfigError(f"live view port {port!r}: expected 0-65535")
        self._context = foxglove.Context()
        self._lock = threading.Lock()
        self._channels: dict[str, foxglove.Channel] = {}
        self._server = foxglove.start_server(name=name, host=self.host, port=port, context=self._context)
        self._closed = False

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    def add_channel(self, topic: str, schema_name: str, schema_encoding: str, schema: bytes) -> None:
        """Advertise ``topic`` (``json`` messages) with its schema; a topic added twice keeps its first channel."""
        with self._lock:
            if self._closed or topic in self._channels:
                return
            self._channels[topic] = foxglove.Channel(
                topic, schema=foxglove.Schema(name=schema_name, encoding=schema_encoding, data=bytes(schema)),
                message_encoding="json", context=self._context)

    def log(self, topic: str, payload: bytes, log_time_ns: int) -> None:
        """Send ``payload`` on ``topic`` stamped ``log_time_ns`` [ns]; a topic never added is refused (KeyError)."""
        with self._lock:
            if self._closed:
                return
            channel = self._channels.get(topic)
            if channel is None:
                raise KeyError(f"live view: no channel {topic!r}; add_channel first")
            channel.log(bytes(payload), log_time=log_time_ns)

    def close(self) -> None:
        """Stop the server; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for channel in self._channels.values():
                channel.close()
            self._server.stop()
