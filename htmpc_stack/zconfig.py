"""The one place Zenoh sessions are configured and opened.

Machine policy, enforced here: multicast scouting is off, every endpoint is explicit (``tcp/<host>:<port>``
or ``tls/<host>:<port>``), and an endpoint's host is an IPv4 loopback address (127.0.0.0/8) unless it is one
the configuration *declares* (``declared_hosts``: the addresses a profile's ``hosts:`` section gives each
machine's router, :mod:`htmpc_stack.profile`). Nothing else may be dialled or listened on.

Two topologies (docs/DEPLOYMENT.md says why):

* one machine, open bus (the profiles as shipped): after rmw_zenoh, one router listens on loopback for
  discovery, nodes are *peers* that connect to it and learn each other by gossip, then talk peer to peer over
  their own loopback listeners;
* several machines or an authenticated bus: a router per machine; every process is a *client* of its own
  machine's router (the sessions a router's access control applies to), and the routers of the other machines
  connect to the robot's. With :class:`TlsFiles`, every link is TLS with mutual authentication and a router can
  carry Zenoh's ``access_control`` block.

:func:`open_session` accepts only a :class:`SessionConfig`, so no session can be opened with Zenoh's default
configuration (which listens on all interfaces and scouts by multicast).
"""

from __future__ import annotations

import ipaddress
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import zenoh

from htmpc_stack.keys import ZENOH_MAX_MESSAGE_BYTES
from stackbase.checks import choice, integer
from stackbase.errors import ConfigError

DEFAULT_ROUTER_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where the supervisor's router listens and every peer connects by default."""

EPHEMERAL_LOOPBACK_ENDPOINT = "tcp/127.0.0.1:0"
"""A peer's own listener: loopback, port chosen by the OS, advertised to other peers by gossip."""

PROTOCOLS = ("tcp", "tls")
"""The link protocols of the stack: TCP, or TLS over TCP (mutual authentication with certificates)."""

_ENDPOINT = re.compile(r"(?P<proto>[a-z]+)/(?P<host>[^/:\[\]]+|\[[0-9A-Fa-f:.]+\]):(?P<port>[0-9]{1,5})")


@dataclass(frozen=True)
class Endpoint:
    """A parsed endpoint: ``<proto>/<host>:<port>``."""

    proto: str
    host: str
    port: int

    @property
    def loopback(self) -> bool:
        """The host is an IPv4 loopback address (127.x.x.x)."""
        return is_loopback(self.host)


def is_loopback(host: str) -> bool:
    """``host`` is an IPv4 loopback address literal (127.x.x.x); names such as ``localhost`` are not."""
    try:
        return ipaddress.IPv4Address(host).is_loopback
    except ipaddress.AddressValueError:
        return False


def parse_endpoint(endpoint: object) -> Endpoint:
    """The parts of ``tcp/<host>:<port>`` or ``tls/<host>:<port>``; ConfigError for anything else."""
    match = _ENDPOINT.fullmatch(endpoint) if isinstance(endpoint, str) else None
    if match is None or match["proto"] not in PROTOCOLS:
        raise ConfigError(f"endpoint {endpoint!r}: expected 'tcp/<host>:<port>' or 'tls/<host>:<port>', "
                          f"e.g. {DEFAULT_ROUTER_ENDPOINT!r}")
    return Endpoint(match["proto"], match["host"].strip("[]"), int(match["port"]))


def loopback_endpoint(port: int, proto: str = "tcp") -> str:
    """``<proto>/127.0.0.1:<port>``; ``port`` 0 lets the OS choose (listen only)."""
    return f"{choice('proto', proto, PROTOCOLS)}/127.0.0.1:{port}"


def check_endpoint(endpoint: str, *, listen: bool, declared_hosts: Sequence[str] = ()) -> str:
    """Return ``endpoint`` if it is well formed and allowed by the policy, else raise ConfigError.

    ``<host>`` must be an IPv4 loopback address or one of ``declared_hosts`` (the machines' addresses a
    profile's ``hosts:`` declares); port 0 is only meaningful for a listener.
    """
    parts = parse_endpoint(endpoint)
    if parts.port > 65535 or (parts.port == 0 and not listen):
        raise ConfigError(f"endpoint {endpoint!r}: port must be 1-65535 (0 only to listen)")
    if not parts.loopback and parts.host not in declared_hosts:
        declared = f" (declared: {', '.join(declared_hosts)})" if declared_hosts else ""
        raise ConfigError(
            f"endpoint {endpoint!r}: host must be an IPv4 loopback address (127.x.x.x) or a machine's address "
            f"declared in the profile's hosts: section{declared}")
    return endpoint


@dataclass(frozen=True)
class TlsFiles:
    """The PEM files of a TLS session: the certificate authority it trusts and, for mutual authentication,
    its own certificate and private key (``htmpc-stack certs`` makes them; docs/SECURITY.md).

    A router presents its certificate to the sessions that connect to it and to the routers it connects to;
    a client presents it to its router. Without a certificate (a CA alone) the session can still verify a
    router, but a router that requires mutual authentication refuses it (the tests' certificate-less intruder).
    """

    root_ca_certificate: Path
    certificate: Path | None = None
    private_key: Path | None = None

    def __post_init__(self) -> None:
        if (self.certificate is None) != (self.private_key is None):
            raise ConfigError("TLS: a certificate needs its private key and a private key its certificate; "
                              f"got certificate {self.certificate} and private key {self.private_key}")

    @classmethod
    def of(cls, certs_dir: str | Path, cn: str) -> TlsFiles:
        """``ca.pem``, ``<cn>.pem`` and ``<cn>.key`` in ``certs_dir``, as ``htmpc-stack certs`` writes them (a
        role's, or a router's ``router-<host>``); :meth:`check_files` names what is missing."""
        folder = Path(certs_dir)
        return cls(folder / "ca.pem", folder / f"{cn}.pem", folder / f"{cn}.key")

    @property
    def mutual(self) -> bool:
        """The session presents a certificate of its own."""
        return self.certificate is not None

    def check_files(self) -> None:
        """Raise ConfigError naming each file that is missing (before Zenoh reports it in its own words)."""
        missing = [str(p) for p in (self.root_ca_certificate, self.certificate, self.private_key)
                   if p is not None and not Path(p).is_file()]
        if missing:
            raise ConfigError(f"TLS: missing {', '.join(missing)} (made by htmpc-stack certs --out DIR; "
                              "docs/DEPLOYMENT.md says which files go to which machine)")


@dataclass(frozen=True, kw_only=True)
class SessionConfig:
    """A validated Zenoh session configuration.

    ``lease_ms`` [ms] overrides ``transport/link/tx/lease`` (Zenoh default 10 000): how long a
    silent (frozen, or cut off) session keeps its liveliness tokens before it is declared gone.
    ``scouting_delay_ms`` [ms] overrides ``scouting/delay`` (Zenoh default 500): how long opening a
    session may wait to find the rest of the system first. Tests shorten both.
    ``declared_hosts``: the non-loopback hosts its endpoints may name (a profile's machines).
    ``tls``: every endpoint is then ``tls/``, and the session authenticates with these files.
    ``access_control``: Zenoh's ``access_control`` block (a router's; :mod:`htmpc_stack.security.acl`).
    ``low_pass_filter``: Zenoh's ``low_pass_filter`` block (a router's: each key's payload cap).
    """

    mode: Literal["router", "peer", "client"]
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    lease_ms: int | None = None
    scouting_delay_ms: int | None = None
    declared_hosts: tuple[str, ...] = ()
    tls: TlsFiles | None = None
    access_control: Mapping[str, Any] | None = field(default=None, compare=False)
    low_pass_filter: Sequence[Mapping[str, Any]] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        choice("mode", self.mode, ("router", "peer", "client"))
        if isinstance(self.declared_hosts, str) or not all(isinstance(h, str) for h in self.declared_hosts):
            raise ConfigError(f"declared_hosts {self.declared_hosts!r}: expected a sequence of host names")
        if self.tls is not None and not isinstance(self.tls, TlsFiles):
            raise ConfigError(f"tls: expected TlsFiles, got {type(self.tls).__name__}")
        proto = "tls" if self.tls is not None else "tcp"
        for endpoints, listen in ((self.listen, True), (self.connect, False)):
            for endpoint in endpoints:
                check_endpoint(endpoint, listen=listen, declared_hosts=self.declared_hosts)
                if parse_endpoint(endpoint).proto != proto:
                    raise ConfigError(f"endpoint {endpoint!r}: this session is {proto.upper()} "
                                      f"({'TLS files given' if self.tls else 'no TLS files'}); every endpoint "
                                      f"must be {proto}/<host>:<port>")
        if self.mode == "router" and not self.listen:
            raise ConfigError("a router needs at least one listen endpoint")
        if self.mode == "client" and (self.listen or not self.connect):
            raise ConfigError("a client connects to its router (at least one connect endpoint) and listens on none")
        if not (self.listen or self.connect):
            raise ConfigError("a session needs at least one listen or connect endpoint")
        if self.lease_ms is not None:
            integer("lease_ms", self.lease_ms, lo=1, unit="ms")
        if self.scouting_delay_ms is not None:
            integer("scouting_delay_ms", self.scouting_delay_ms, lo=0, unit="ms")
        if self.access_control is not None:
            if self.mode != "router":
                raise ConfigError("access_control: only a router enforces access control (the sessions it serves "
                                  "are clients)")
            if not isinstance(self.access_control, Mapping) or self.access_control.get("enabled") is not True:
                raise ConfigError("access_control: expected Zenoh's access_control block with enabled: true")
        if self.low_pass_filter is not None and self.mode != "router":
            raise ConfigError("low_pass_filter: only the routers filter payloads by size")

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
        # Zenoh's receive limit drops a larger message at the link, keeping the link; it applies only with shared
        # memory off (on one host Zenoh would hand a large payload over unfragmented). docs/SECURITY.md.
        link: dict[str, object] = {"rx": {"max_message_size": ZENOH_MAX_MESSAGE_BYTES}}
        if self.lease_ms is not None:
            link["tx"] = {"lease": self.lease_ms}
        if self.tls is not None:
            link["tls"] = self._tls_block(self.tls)
        doc["transport"] = {"link": link, "shared_memory": {"enabled": False}}
        if self.access_control is not None:
            doc["access_control"] = dict(self.access_control)
        if self.low_pass_filter is not None:
            doc["low_pass_filter"] = [dict(f) for f in self.low_pass_filter]
        return json.dumps(doc)

    def _tls_block(self, tls: TlsFiles) -> dict[str, object]:
        # verify_name_on_connect: the router's certificate must name the host dialled (its subjectAltNames);
        # close_link_on_expiration: a link ends with the other side's certificate (htmpc_stack.security.tls).
        block: dict[str, object] = {"root_ca_certificate": str(tls.root_ca_certificate), "enable_mtls": tls.mutual,
                                    "verify_name_on_connect": True, "close_link_on_expiration": True}
        if tls.certificate is not None and tls.private_key is not None:
            block["connect_certificate"] = str(tls.certificate)
            block["connect_private_key"] = str(tls.private_key)
            if self.listen:  # a router's (or a listening peer's) side of the links others open to it
                block["listen_certificate"] = str(tls.certificate)
                block["listen_private_key"] = str(tls.private_key)
        return block

    def to_zenoh(self) -> zenoh.Config:
        return zenoh.Config.from_json5(self.to_json5())


def _endpoints(endpoints: Sequence[str]) -> tuple[str, ...]:
    if isinstance(endpoints, str):  # a lone string would otherwise split into characters
        raise ConfigError(f"expected a sequence of endpoints, got the string {endpoints!r}")
    return tuple(endpoints)


def _hosts(hosts: Sequence[str]) -> tuple[str, ...]:
    if isinstance(hosts, str):
        raise ConfigError(f"declared_hosts {hosts!r}: expected a sequence of host names")
    return tuple(hosts)


def router_config(
    listen: Sequence[str] = (DEFAULT_ROUTER_ENDPOINT,),
    *,
    connect: Sequence[str] = (),
    lease_ms: int | None = None,
    scouting_delay_ms: int | None = None,
    declared_hosts: Sequence[str] = (),
    tls: TlsFiles | None = None,
    access_control: Mapping[str, Any] | None = None,
    low_pass_filter: Sequence[Mapping[str, Any]] | None = None,
) -> SessionConfig:
    """A router listening on ``listen`` (loopback :7447 by default) and connecting to the routers in
    ``connect`` (other machines'; Zenoh retries them for ever)."""
    return SessionConfig(
        mode="router",
        listen=_endpoints(listen),
        connect=_endpoints(connect),
        lease_ms=lease_ms,
        scouting_delay_ms=scouting_delay_ms,
        declared_hosts=_hosts(declared_hosts),
        tls=tls,
        access_control=access_control,
        low_pass_filter=low_pass_filter,
    )


def peer_config(
    connect: Sequence[str] = (DEFAULT_ROUTER_ENDPOINT,),
    listen: Sequence[str] = (EPHEMERAL_LOOPBACK_ENDPOINT,),
    *,
    lease_ms: int | None = None,
    scouting_delay_ms: int | None = None,
    declared_hosts: Sequence[str] = (),
) -> SessionConfig:
    """A peer that connects to the router(s) in ``connect`` (the one-machine, open-bus topology).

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
        declared_hosts=_hosts(declared_hosts),
    )


def client_config(
    connect: Sequence[str],
    *,
    lease_ms: int | None = None,
    declared_hosts: Sequence[str] = (),
    tls: TlsFiles | None = None,
) -> SessionConfig:
    """A client of the router in ``connect`` (its own machine's): all its traffic goes through that router,
    whose access control applies to it. Opening fails if the router does not answer; once open, the session
    reconnects by itself after its router restarts."""
    return SessionConfig(
        mode="client",
        connect=_endpoints(connect),
        lease_ms=lease_ms,
        declared_hosts=_hosts(declared_hosts),
        tls=tls,
    )


def open_session(config: SessionConfig) -> zenoh.Session:
    """Open a Zenoh session; the only way sessions are opened in this project."""
    if not isinstance(config, SessionConfig):
        raise ConfigError(f"expected a SessionConfig, got {type(config).__name__}")
    if config.tls is not None:
        config.tls.check_files()
    return zenoh.open(config.to_zenoh())
