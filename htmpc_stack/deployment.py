"""Where the processes of a profile run and how their machines' buses authenticate: ``hosts:`` and ``security:``.

A profile without either runs on one machine on an open loopback bus (the profiles as shipped). With them::

    hosts:
      robot:                                  # the robot's onboard computer: its router is the hub
        router: [tls/10.0.0.1:7447, tls/127.0.0.1:7447]   # listens on its LAN address and on loopback
        processes: [router_robot, ur10, ridgeback]
      compute:
        router: [tls/127.0.0.1:7447]          # its own processes connect here
        connect: [robot]                      # its router connects to the robot's (LAN endpoints)
        processes: [router_compute, htmpc, planner, recorder]
      operator:
        router: [tls/127.0.0.1:7447]
        connect: [{host: robot, via: tcp/127.0.0.1:7450}]   # through a tunnel or relay on this machine
        processes: [router_operator, mocap]
    security:
      certs: /etc/htmpc/certs                 # ca.pem, <role>.pem/.key, router-<host>.pem/.key (htmpc-stack certs)

Rules, each refused with the file and the line: every process runs on exactly one host; each host runs one
router (module ``htmpc_stack.router``) and its router listens on a loopback endpoint (where the host's own
processes connect); a non-loopback address belongs to one host; ``connect`` names another known host, which
must listen on a LAN address unless the link goes ``via`` an endpoint (loopback: a relay or tunnel on this
machine; otherwise one of that host's own endpoints); every host is reachable from the others through the
links; endpoints are ``tls/`` when ``security:`` is on and ``tcp/`` when it is off.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from htmpc_stack.keys import HOST_NAME
from htmpc_stack.yaml_doc import Key, YamlDoc
from htmpc_stack.zconfig import TlsFiles, check_endpoint, parse_endpoint
from stackbase.errors import ConfigError

ROUTER_MODULE = "htmpc_stack.router"


@dataclass(frozen=True)
class Link:
    """A router's connection to another host's router: to that host's LAN endpoints, or ``via`` one endpoint
    (a relay or a tunnel on this machine)."""

    host: str
    via: str | None = None


@dataclass(frozen=True)
class HostSpec:
    """One machine: its router's listen endpoints, the routers it connects to, the processes it runs."""

    name: str
    router: tuple[str, ...]
    connect: tuple[Link, ...] = ()
    processes: tuple[str, ...] = ()

    @property
    def local_endpoint(self) -> str:
        """The loopback endpoint of its router: where the host's own processes connect."""
        return next(e for e in self.router if parse_endpoint(e).loopback)

    @property
    def lan_endpoints(self) -> tuple[str, ...]:
        """Its router's endpoints on other addresses than loopback: where other hosts' routers connect."""
        return tuple(e for e in self.router if not parse_endpoint(e).loopback)

    @property
    def addresses(self) -> tuple[str, ...]:
        """The host names or IP addresses of :attr:`lan_endpoints` (a router certificate's subjectAltNames)."""
        return tuple(dict.fromkeys(parse_endpoint(e).host for e in self.lan_endpoints))


@dataclass(frozen=True)
class Security:
    """TLS with mutual authentication on every link and access control on every router.

    ``certs``: the folder of ``ca.pem`` and the certificates (``<role>.pem`` and ``<role>.key``) of the roles
    this machine runs, from ``htmpc-stack certs --out DIR`` (never committed).
    """

    certs: Path

    def files(self, role: str) -> TlsFiles:
        """The TLS files of a session of ``role`` (a process's role, or a router's :func:`router_role`)."""
        return TlsFiles.of(self.certs, role)


Error = Callable[[str], Exception]


def parse_security(doc: YamlDoc, raw: object, error: Error) -> Security:
    """The ``security:`` section: ``{certs: DIR}``."""
    at: tuple[Key, ...] = ("security",)
    if not isinstance(raw, dict):
        raise error(f"{doc.where(*at)}: expected a mapping {{certs: <folder of the certificates>}}, got {raw!r}")
    unknown = sorted(set(raw) - {"certs"})
    if unknown:
        raise error(f"{doc.where(*at, unknown[0])}: unknown keys {unknown}; valid: certs")
    certs = raw.get("certs")
    if not isinstance(certs, str) or not certs.strip():
        raise error(f"{doc.where(*at, 'certs')}: expected the folder of ca.pem and the certificates "
                    f"(htmpc-stack certs --out DIR), got {certs!r}")
    return Security(Path(certs))


def parse_hosts(doc: YamlDoc, raw: object, processes: dict[str, Any], *, tls: bool,
                error: Error) -> dict[str, HostSpec]:
    """The ``hosts:`` section, checked against the profile's ``processes`` (name -> ProcessSpec); see the
    module docstring for the rules."""
    if not isinstance(raw, dict) or not raw:
        raise error(f"{doc.where('hosts')}: expected a mapping of host names to "
                    "{router: [endpoints], connect: [hosts], processes: [names]}")
    hosts: dict[str, HostSpec] = {}
    for name, spec in raw.items():
        at: tuple[Key, ...] = ("hosts", name)
        if not isinstance(name, str) or HOST_NAME.fullmatch(name) is None:
            raise error(f"{doc.where_key(*at)}: invalid host name {name!r}: expected 1-63 lowercase letters, digits "
                        "or '-', starting with a letter (it names the host's router certificate, router-<host>)")
        if not isinstance(spec, dict):
            raise error(f"{doc.where(*at)}: expected a mapping (router, connect, processes)")
        unknown = sorted(set(spec) - {"router", "connect", "processes"})
        if unknown:
            raise error(f"{doc.where(*at, unknown[0])}: unknown keys {unknown}; valid: router, connect, processes")
        hosts[name] = HostSpec(name, _strings(doc, spec, (*at, "router"), error, "endpoints", required=True),
                               _links(doc, spec, at, error),
                               _strings(doc, spec, (*at, "processes"), error, "process names", required=True))
    declared = _check_addresses(doc, hosts, tls=tls, error=error)
    _check_processes(doc, hosts, processes, error)
    _check_links(doc, hosts, declared, error)
    return hosts


def declared_addresses(hosts: dict[str, HostSpec]) -> tuple[str, ...]:
    """Every non-loopback host name or address the hosts' routers listen on: what sessions may dial."""
    return tuple(dict.fromkeys(a for host in hosts.values() for a in host.addresses))


def _strings(doc: YamlDoc, spec: dict, at: tuple[Key, ...], error: Error, what: str, *,
             required: bool) -> tuple[str, ...]:
    value = spec.get(at[-1])
    if value is None and not required:
        return ()
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise error(f"{doc.where(*at)}: expected a non-empty list of {what}, got {value!r}")
    if len(set(value)) != len(value):
        raise error(f"{doc.where(*at)}: {sorted({v for v in value if value.count(v) > 1})} listed twice")
    return tuple(value)


def _links(doc: YamlDoc, spec: dict, at: tuple[Key, ...], error: Error) -> tuple[Link, ...]:
    value = spec.get("connect")
    if value is None:
        return ()
    if not isinstance(value, list):
        raise error(f"{doc.where(*at, 'connect')}: expected a list of host names (or {{host, via}}), got {value!r}")
    links = []
    for i, item in enumerate(value):
        if isinstance(item, str):
            links.append(Link(item))
        elif isinstance(item, dict) and set(item) == {"host", "via"} and all(isinstance(v, str) for v in item.values()):
            links.append(Link(item["host"], item["via"]))
        else:
            raise error(f"{doc.where(*at, 'connect', i)}: expected a host name, or {{host: NAME, via: ENDPOINT}}, "
                        f"got {item!r}")
    return tuple(links)


def _check_addresses(doc: YamlDoc, hosts: dict[str, HostSpec], *, tls: bool, error: Error) -> tuple[str, ...]:
    """Each endpoint well formed, of the bus's protocol; a loopback one per host; each address one host's."""
    proto = "tls" if tls else "tcp"
    owner: dict[str, str] = {}
    for host in hosts.values():
        for i, endpoint in enumerate(host.router):
            where = doc.where("hosts", host.name, "router", i)
            try:
                parts = parse_endpoint(endpoint)
                check_endpoint(endpoint, listen=True, declared_hosts=(parse_endpoint(endpoint).host,))
            except ConfigError as exc:
                raise error(f"{where}: {exc}") from exc
            if parts.proto != proto:
                raise error(f"{where}: {endpoint!r}: {'security: is on: every link is TLS' if tls else 'no security:'}"
                            f"; expected {proto}/<host>:<port>")
            if parts.port == 0:
                raise error(f"{where}: {endpoint!r}: a router needs a fixed port (other machines dial it)")
            if not parts.loopback:
                if parts.host in owner and owner[parts.host] != host.name:
                    raise error(f"{where}: {endpoint!r}: {parts.host} is host {owner[parts.host]}'s address, not "
                                f"{host.name}'s")
                owner[parts.host] = host.name
        if not any(parse_endpoint(e).loopback for e in host.router):
            raise error(f"{doc.where('hosts', host.name, 'router')}: host {host.name}'s router needs a loopback "
                        f"endpoint ({proto}/127.0.0.1:<port>): its own processes connect there")
    return tuple(owner)


def _check_processes(doc: YamlDoc, hosts: dict[str, HostSpec], processes: dict[str, Any], error: Error) -> None:
    """Every process on exactly one host; one router per host."""
    placed: dict[str, str] = {}
    for host in hosts.values():
        for i, name in enumerate(host.processes):
            where = doc.where("hosts", host.name, "processes", i)
            if name not in processes:
                raise error(f"{where}: no process {name!r}; defined: {sorted(processes)}")
            if name in placed:
                raise error(f"{where}: {name!r} is on two hosts, {placed[name]!r} and {host.name!r}; a process runs "
                            "on one")
            placed[name] = host.name
        routers = [n for n in host.processes if processes[n].module == ROUTER_MODULE]
        if len(routers) != 1:
            raise error(f"{doc.where('hosts', host.name, 'processes')}: host {host.name!r} runs "
                        f"{len(routers)} routers ({routers}); each host runs one (module {ROUTER_MODULE})")
    nowhere = sorted(set(processes) - set(placed))
    if nowhere:
        raise error(f"{doc.where('hosts')}: {nowhere} on no host; list each under one host's processes "
                    f"(hosts: {sorted(hosts)})")


def _check_links(doc: YamlDoc, hosts: dict[str, HostSpec], declared: tuple[str, ...], error: Error) -> None:
    """Each link to another known host, by an endpoint that is that host's (or a relay's on loopback); every host
    reachable."""
    for host in hosts.values():
        for i, link in enumerate(host.connect):
            where = doc.where("hosts", host.name, "connect", i)
            if link.host not in hosts:
                raise error(f"{where}: unknown host {link.host!r}; hosts: {sorted(hosts)}")
            if link.host == host.name:
                raise error(f"{where}: host {host.name!r} connects to itself")
            target = hosts[link.host]
            if link.via is None:
                if not target.lan_endpoints:
                    raise error(f"{where}: host {link.host}'s router listens on loopback only; give it a LAN "
                                f"endpoint, or connect via a relay or tunnel endpoint")
                continue
            try:
                parts = parse_endpoint(link.via)
                check_endpoint(link.via, listen=False, declared_hosts=declared)
            except ConfigError as exc:
                raise error(f"{where}: via: {exc}") from exc
            if parts.proto != parse_endpoint(target.router[0]).proto:
                raise error(f"{where}: via {link.via!r}: expected the bus's protocol, "
                            f"{parse_endpoint(target.router[0]).proto}")
            if not parts.loopback and link.via not in target.lan_endpoints:
                raise error(f"{where}: via {link.via!r} is not one of host {link.host}'s endpoints "
                            f"({', '.join(target.lan_endpoints) or 'none'}) nor a relay on loopback")
    reached = _reachable(hosts)
    unreached = sorted(set(hosts) - reached)
    if unreached:
        raise error(f"{doc.where('hosts')}: {unreached} not connected to the others: give them (or a host that "
                    "connects to them) a connect entry")


def _reachable(hosts: dict[str, HostSpec]) -> set[str]:
    edges: dict[str, set[str]] = {name: set() for name in hosts}
    for host in hosts.values():
        for link in host.connect:
            if link.host in edges:
                edges[host.name].add(link.host)
                edges[link.host].add(host.name)
    start = next(iter(hosts))
    seen, todo = {start}, [start]
    while todo:
        for other in edges[todo.pop()] - seen:
            seen.add(other)
            todo.append(other)
    return seen


def link_endpoints(hosts: dict[str, HostSpec], host: str) -> tuple[str, ...]:
    """The endpoints ``host``'s router connects to: each link's ``via``, or its target's LAN endpoints."""
    out: list[str] = []
    for link in hosts[host].connect:
        out.extend((link.via,) if link.via is not None else hosts[link.host].lan_endpoints)
    return tuple(out)
