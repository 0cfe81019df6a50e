"""The one place Zenoh sessions are configured and opened.

Machine policy, enforced here: multicast scouting is off, every endpoint is explicit, and endpoints
are TCP on the IPv4 loopback (127.0.0.0/8) unless a config says ``allow_non_loopback=True``. The
topology follows rmw_zenoh: one router listens on loopback for discovery, nodes are peers that
connect to it and learn each other by gossip, then talk peer to peer over their own loopback
listeners. :func:`open_session` accepts only a :class:`SessionConfig`, so no session can be opened
with Zenoh's default configuration (which listens on all interfaces and scouts by multicast).
"""

from __future__ import annotations

import ipaddress
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import zenoh

from mm_description.errors import ConfigError
from mm_description.validate import boolean, choice, integer

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the supervisor's router listens and every peer connects by default."""

EPHEMERAL_LOOPBACK_ENDPOINT = "tcp/127.0.0.1:0"
"""A peer's own listener: loopback, port chosen by the OS, advertised to other peers by gossip."""

_ENDPOINT = re.compile(r"tcp/(?P<host>[^/:\[\]]+|\[[0-9A-Fa-f:.]+\]):(?P<port>[0-9]{1,5})")


def loopback_endpoint(port: int) -> str:
    """``tcp/127.0.0.1:<port>``; ``port`` 0 lets the OS choose (listen only)."""
    return f"tcp/127.0.0.1:{port}"


def check_endpoint(endpoint: str, *, listen: bool, allow_non_loopback: bool = False) -> str:
    """Return ``endpoint`` if it is ``tcp/<host>:<port>`` and allowed by the policy, else raise ConfigError.

    ``<host>`` must be an IPv4 loopback address unless ``allow_non_loopback``; port 0 is only
    meaningful for a listener.
    """
    match = _ENDPOINT.fullmatch(endpoint) if isinstance(endpoint, str) else None
    if match is None:
        raise ConfigError(f"endpoint {endpoint!r}: expected 'tcp/<host>:<port>', e.g. {DEFAULT_ROUTER_ENDPOINT!r}")
    port = int(match["port"])
    if port > 65535 or (port == 0 and not listen):
        raise ConfigError(f"endpoint {endpoint!r}: port must be 1-65535 (0 only to listen)")
    if not allow_non_loopback:
        try:
            loopback = ipaddress.IPv4Address(match["host"]).is_loopback
        except ipaddress.AddressValueError:
            loopback = False
        if not loopback:
            raise ConfigError(
                f"endpoint {endpoint!r}: host must be an IPv4 loopback address (127.x.x.x); "
                "pass allow_non_loopback=True to reach other hosts"
            )
    return endpoint


@dataclass(frozen=True, kw_only=True)
class SessionConfig:
    """A validated Zenoh session configuration.

    ``lease_ms`` [ms] overrides ``transport/link/tx/lease`` (Zenoh default 10 000): how long a
    silent (frozen) peer keeps its liveliness tokens before it is declared gone.
    ``scouting_delay_ms`` [ms] overrides ``scouting/delay`` (Zenoh default 500): how long opening a
    session may wait to find the rest of the system first. Tests shorten both.
    """

    mode: Literal["router", "peer"]
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lease_ms: int | None = None
    scouting_delay_ms: int | None = None
    allow_non_loopback: bool = False

    def __post_init__(self) -> None:
        choice("mode", self.mode, ("router", "peer"))
        boolean("allow_non_loopback", self.allow_non_loopback)  # before it relaxes the endpoint checks
        for endpoint in self.listen:
            check_endpoint(endpoint, listen=True, allow_non_loopback=self.allow_non_loopback)
        for endpoint in self.connect:
            check_endpoint(endpoint, listen=False, allow_non_loopback=self.allow_non_loopback)
        if self.mode == "router" and not self.listen:
            raise ConfigError("a router needs at least one listen endpoint")
        if not (self.listen or self.connect):
            raise ConfigError("a session needs at least one listen or connect endpoint")
        if self.lease_ms is not None:
            integer("lease_ms", self.lease_ms, lo=1, unit="ms")
        if self.scouting_delay_ms is not None:
            integer("scouting_delay_ms", self.scouting_delay_ms, lo=0, unit="ms")

    def to_json5(self) -> str:
        """The Zenoh configuration document (JSON, a subset of JSON5)."""
        scouting: dict[str, object] = {"multicast": {"enabled": False}, "gossip": {"enabled": True}}
        if self.scouting_delay_ms is not None:
            scouting["delay"] = self.scouting_delay_ms
        doc: dict[str, object] = {
            "mode": self.mode,
            "scouting": scouting,
            "listen": {"endpoints": list(self.listen)},
            "connect": {"endpoints": list(self.connect)},
        }
        if self.lease_ms is not None:
            doc["transport"] = {"link": {"tx": {"lease": self.lease_ms}}}
        return json.dumps(doc)

    def to_zenoh(self) -> zenoh.Config:
        return zenoh.Config.from_json5(self.to_json5())


def _endpoints(endpoints: Sequence[str]) -> tuple[str, ...]:
    if isinstance(endpoints, str):  # a lone string would otherwise split into characters
        raise ConfigError(f"expected a sequence of endpoints, got the string {endpoints!r}")
    return tuple(endpoints)


def router_config(
    listen: Sequence[str] = (DEFAULT_ROUTER_ENDPOINT,),
    *,
    lease_ms: int | None = None,
    scouting_delay_ms: int | None = None,
    allow_non_loopback: bool = False,
) -> SessionConfig:
    """A discovery router listening on ``listen`` (loopback :7447 by default)."""
    return SessionConfig(
        mode="router",
        listen=_endpoints(listen),
        lease_ms=lease_ms,
        scouting_delay_ms=scouting_delay_ms,
        allow_non_loopback=allow_non_loopback,
    )


def peer_config(
    connect: Sequence[str] = (DEFAULT_ROUTER_ENDPOINT,),
    listen: Sequence[str] = (EPHEMERAL_LOOPBACK_ENDPOINT,),
    *,
    lease_ms: int | None = None,
    scouting_delay_ms: int | None = None,
    allow_non_loopback: bool = False,
) -> SessionConfig:
    """A peer that connects to the router(s) in ``connect``.

    It listens on an OS-chosen loopback port by default so other peers can connect to it directly;
    ``listen=()`` routes all its traffic through the router instead. A peer opened before its router
    keeps retrying in the background.
    """
    return SessionConfig(
        mode="peer",
        connect=_endpoints(connect),
        listen=_endpoints(listen),
        lease_ms=lease_ms,
        scouting_delay_ms=scouting_delay_ms,
        allow_non_loopback=allow_non_loopback,
    )


def open_session(config: SessionConfig) -> zenoh.Session:
    """Open a Zenoh session; the only way sessions are opened in this project."""
    if not isinstance(config, SessionConfig):
        raise ConfigError(f"expected a SessionConfig, got {type(config).__name__}")
    return zenoh.open(config.to_zenoh())
