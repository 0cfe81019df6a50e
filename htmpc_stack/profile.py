"""Profiles: the files a user edits to choose backends, rates and endpoints (not code).

A profile is YAML::

    robot: mm1
    router: tcp/127.0.0.1:7447        # every node connects here; the supervisor runs the router
    lease_ms: 2000                    # liveliness lease: a frozen process disappears after this
    groups: [[router], [simplant], [ur10, ridgeback, mocap], [htmpc], [planner]]
    processes:
      ur10:
        module: drivers.ur10          # started as: python -m drivers.ur10 --profile FILE --name ur10
        hardware: false               # a hardware driver is never restarted silently
        restart: {max_restarts: 3, backoff_s: 1.0}
        nice: 0                       # scheduling priority (-20..19; below 0 needs privileges)
        settings: {backend: sim, state_rate_hz: 125}   # the node's own typed configuration
        role: plant                   # its certificate, when security: is on (default: from its module)

Across machines, ``hosts:`` replaces ``router:`` and says which machine runs which process, and ``security:``
turns on TLS with mutual authentication and access control (:mod:`htmpc_stack.deployment`; docs/DEPLOYMENT.md).
With either, every process is a Zenoh client of its own machine's router; without them, the one-machine
topology of peers of one loopback router.

Each node reads its ``settings`` into its own frozen configuration dataclass with
:func:`node_config`; unknown keys and wrong values are errors that name the profile and the field.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from htmpc_stack.deployment import (
    ROUTER_MODULE,
    HostSpec,
    Security,
    declared_addresses,
    link_endpoints,
    parse_hosts,
    parse_security,
)
from htmpc_stack.keys import ROLES, check_name, router_role
from htmpc_stack.profiles import find_profile
from htmpc_stack.registry import SECTION_FIELD
from htmpc_stack.yaml_doc import At, Key, YamlDoc, dotted, load_yaml, mapping, placeholders
from htmpc_stack.zconfig import (
    SessionConfig,
    check_endpoint,
    client_config,
    parse_endpoint,
    peer_config,
    router_config,
)
from stackbase.checks import Integer, Number, boolean, integer
from stackbase.errors import ConfigError, SettingError
from stackbase.settings import Settings, setting

T = TypeVar("T")


class ProfileError(ConfigError):
    """A profile file is missing, malformed or inconsistent; the message names the file and the key."""


@dataclass(frozen=True, kw_only=True)
class RestartPolicy(Settings):
    """Restart a crashed process at most ``max_restarts`` times, waiting ``backoff_s`` [s], doubling."""

    max_restarts: int = setting(Integer(lo=0), 0, "restarts of a crashed process before the stack stops")
    backoff_s: float = setting(Number(lo=0.0, unit="s"), 1.0, "wait before the first restart, doubled each time")


@dataclass(frozen=True)
class ProcessSpec:
    """One process of the stack: the module to run, its settings and its restart policy."""

    name: str
    module: str
    settings: dict[str, Any] = field(default_factory=dict)
    hardware: bool = False
    restart: RestartPolicy = field(default_factory=RestartPolicy)
    nice: int = 0
    """Scheduling niceness of the process (-20 highest priority .. 19); below 0 needs privileges."""
    role: str | None = None
    """Its certificate's role when ``security:`` is on; None: the role of its module
    (:func:`htmpc_stack.security.acl.role_of`)."""


@dataclass(frozen=True)
class Profile:
    """A loaded profile (see the module docstring for the file format)."""

    path: Path
    robot: str
    router: str | None
    """The one router's endpoint on one machine; None with ``hosts:`` (each host's router: :attr:`hosts`)."""
    lease_ms: int
    groups: tuple[tuple[str, ...], ...]
    processes: dict[str, ProcessSpec]
    doc: YamlDoc | None = field(default=None, compare=False, repr=False)
    """The file as parsed, for the line of a setting in error messages."""
    hosts: dict[str, HostSpec] = field(default_factory=dict)
    """The machines and what each runs (empty: one machine)."""
    security: Security | None = None
    """TLS and access control (None: an open bus)."""

    def where(self, *path: Key) -> str:
        """``file:line: key.path`` of a value of this profile (without a line if unknown)."""
        return self.doc.where(*path) if self.doc is not None else f"{self.path}: {dotted(path)}"

    def where_key(self, *path: Key) -> str:
        """``file:line: parent.path`` for a message that names the last key itself."""
        return self.doc.where_key(*path) if self.doc is not None else f"{self.path}: {dotted(path[:-1])}"

    @property
    def client_mode(self) -> bool:
        """Processes are clients of their machine's router (with ``hosts:`` or ``security:``), not peers."""
        return bool(self.hosts) or self.security is not None

    @property
    def declared_hosts(self) -> tuple[str, ...]:
        """The machines' non-loopback addresses the profile declares: the only ones a session may dial."""
        return declared_addresses(self.hosts)

    def host_of(self, name: str) -> str | None:
        """The host that runs process ``name`` (None on one machine)."""
        self.process(name)
        return next((h.name for h in self.hosts.values() if name in h.processes), None)

    def host(self, name: str) -> HostSpec:
        if name not in self.hosts:
            known = f"hosts: {sorted(self.hosts)}" if self.hosts else "it has no hosts: section (one machine)"
            raise ProfileError(f"{self.path}: no host {name!r}; {known}")
        return self.hosts[name]

    def check_host(self, host: str | None) -> str | None:
        """``host`` if it suits the profile: a name of :attr:`hosts` with ``hosts:``, None without."""
        if self.hosts and host is None:
            raise ProfileError(f"{self.path}: runs on several hosts ({', '.join(self.hosts)}): say which this "
                               "machine is (--host NAME)")
        if host is not None:
            self.host(host)
        return host

    def router_endpoint(self, host: str | None = None) -> str:
        """Where the sessions of ``host`` (None: the one machine) connect: its router's loopback endpoint."""
        if self.check_host(host) is None:
            assert self.router is not None  # load_profile: router: without hosts:
            return self.router
        return self.host(host).local_endpoint  # type: ignore[arg-type]

    def role(self, name: str) -> str:
        """The certificate role of process ``name``: its ``role:``, else the role of its module."""
        spec = self.process(name)
        if spec.module == ROUTER_MODULE:
            return router_role(self.host_of(name))
        from htmpc_stack.security.acl import role_of  # noqa: PLC0415  (only with security:)

        return role_of(spec)

    def _client(self, host: str | None, role: str, lease_ms: int | None) -> SessionConfig:
        tls = None if self.security is None else self.security.files(role)
        return client_config((self.router_endpoint(host),), lease_ms=lease_ms or self.lease_ms,
                             declared_hosts=self.declared_hosts, tls=tls)

    def session(self, name: str | None = None) -> SessionConfig:
        """Session of process ``name``: a peer of the profile's router on one open machine; otherwise a client of
        its own host's router, with its role's certificate when ``security:`` is on."""
        if not self.client_mode:
            return peer_config(connect=(self.router_endpoint(),), lease_ms=self.lease_ms)
        if name is None:
            raise ProfileError(f"{self.path}: a session of this profile belongs to a process (hosts: or security:)")
        return self._client(self.host_of(name), self.role(name) if self.security is not None else "", None)

    def tool_session(self, host: str | None = None, *, role: str = "operator", lease_ms: int | None = None,
                     scouting_delay_ms: int | None = None) -> SessionConfig:
        """Session of a tool on ``host`` (the supervisor, the CLI, a bench): routed through the router (no
        listener of its own); a client of the host's router with ``role``'s certificate in client mode."""
        if not self.client_mode:
            return peer_config(connect=(self.router_endpoint(host),), listen=(), lease_ms=lease_ms or self.lease_ms,
                               scouting_delay_ms=scouting_delay_ms)
        return self._client(host, role, lease_ms)

    def router_session(self, name: str = "router") -> SessionConfig:
        """Session of the router process ``name``: its host's listen endpoints and the routers it connects to;
        with ``security:``, its certificate and the access control rules."""
        host = self.host_of(name)
        listen: tuple[str, ...]
        connect: tuple[str, ...]
        if host is None:
            assert self.router is not None
            listen, connect = (self.router,), ()
        else:
            listen, connect = self.hosts[host].router, link_endpoints(self.hosts, host)
        if self.security is None:
            return router_config(listen, connect=connect, lease_ms=self.lease_ms, declared_hosts=self.declared_hosts)
        from htmpc_stack.security.acl import access_control, payload_filters  # noqa: PLC0415  (only with security:)

        nodes = {n: self.role(n) for n, p in self.processes.items() if p.module != ROUTER_MODULE}
        acl = access_control(self.robot, routers=list(self.hosts), nodes=nodes)
        return router_config(listen, connect=connect, lease_ms=self.lease_ms, declared_hosts=self.declared_hosts,
                             tls=self.security.files(router_role(host)), access_control=acl,
                             low_pass_filter=payload_filters(self.robot))

    def routers(self, host: str | None = None) -> list[str]:
        """The router processes (module ``htmpc_stack.router``) of ``host`` (None: of every host)."""
        return [n for n, p in self.processes.items() if p.module == ROUTER_MODULE
                and (host is None or self.host_of(n) == host)]

    def listen_endpoints(self, host: str | None = None) -> tuple[str, ...]:
        """The endpoints ``host``'s router listens on (None: the one machine's router)."""
        if self.check_host(host) is None:
            assert self.router is not None
            return (self.router,)
        return self.host(host).router  # type: ignore[arg-type]

    def process(self, name: str) -> ProcessSpec:
        if name not in self.processes:
            raise ProfileError(f"{self.path}: no process {name!r}; known: {sorted(self.processes)}")
        return self.processes[name]


def _require(doc: YamlDoc, mapping: dict, path: tuple[Key, ...], key: str, kind: type) -> Any:
    if key not in mapping:
        raise ProfileError(f"{doc.where(*path)}: missing '{key}'" if path else f"{doc.where()}: missing '{key}'")
    value = mapping[key]
    if not isinstance(value, kind):
        raise ProfileError(f"{doc.where(*path, key)}: expected {kind.__name__}, got {type(value).__name__}"
                           f" {value!r}")
    return value


def _checked(doc: YamlDoc, at: tuple[Key, ...], build: Callable[[], T]) -> T:
    """``build()``; a :class:`SettingError` it raises re-raised as a ProfileError naming the file and the line of
    the failing setting (its path, under ``at``), any other ConfigError with the line of ``at``."""
    try:
        return build()
    except ProfileError:
        raise
    except SettingError as exc:
        raise ProfileError(f"{doc.where_key(*at, *exc.path)}: {exc}") from exc
    except ConfigError as exc:
        raise ProfileError(f"{doc.where(*at)}: {exc}") from exc


MIN_LEASE_MS = 500
"""Shortest liveliness lease a profile may set [ms]: below it, a loaded machine loses tokens of live
processes (every stall longer than the lease reads as a frozen process)."""


TOP_KEYS = ("robot", "router", "lease_ms", "groups", "processes", "hosts", "security")
PROCESS_KEYS = ("module", "settings", "hardware", "restart", "nice", "role")


def load_profile(path: str | Path) -> Profile:
    """Read and check a profile file; every error names the file, the line and the key."""
    path = find_profile(path)  # a bare name: the packaged profile
    doc = load_yaml(path, ProfileError, "profile")
    raw = mapping(doc.data, At(doc), (), TOP_KEYS, ProfileError, what="at the top level (robot, router, groups, "
                  "processes)")
    robot = _require(doc, raw, (), "robot", str)
    try:
        check_name(robot, "robot")
    except ValueError as exc:
        raise ProfileError(f"{doc.where('robot')}: {exc}") from exc
    _refuse_placeholders(doc, path, raw)
    security = parse_security(doc, raw["security"], ProfileError) if "security" in raw else None
    router = _router(doc, raw, security)
    lease_ms = _checked(doc, (), lambda: integer("lease_ms", raw.get("lease_ms", 2000), lo=MIN_LEASE_MS, unit="ms"))
    processes = {name: _process(doc, name, spec) for name, spec in _require(doc, raw, (), "processes", dict).items()}
    groups = _groups(doc, _require(doc, raw, (), "groups", list), processes)
    hosts = (parse_hosts(doc, raw["hosts"], processes, tls=security is not None, error=ProfileError)
             if "hosts" in raw else {})
    profile = Profile(path, robot, router, lease_ms, groups, processes, doc, hosts, security)
    if security is not None:
        for name in processes:  # every process has a role, before anything asks for its certificate
            try:
                profile.role(name)
            except ValueError as exc:
                raise ProfileError(f"{doc.where_key('processes', name, 'module')}: {exc}") from exc
    return profile


def _refuse_placeholders(doc: YamlDoc, path: Path, raw: dict[str, Any]) -> None:
    unfilled = [f"{doc.where(*at)}: {value}" for section in ("router", "hosts", "security", "processes")
                for at, value in placeholders(raw.get(section) or {}, (section,), within=section != "processes")]
    if unfilled:
        raise ProfileError(f"{path}: {len(unfilled)} placeholder{'s' if len(unfilled) > 1 else ''} to fill in "
                           "with the robot's own values:\n  " + "\n  ".join(unfilled))


def _router(doc: YamlDoc, raw: dict[str, Any], security: Security | None) -> str | None:
    """The one machine's router endpoint (None with ``hosts:``, where each host has its own)."""
    if "hosts" in raw:
        if "router" in raw:
            raise ProfileError(f"{doc.where('router')}: with hosts:, each host's router has its own endpoints "
                               "(hosts.<host>.router); remove router:")
        return None
    try:
        router = check_endpoint(_require(doc, raw, (), "router", str), listen=True)
    except ValueError as exc:
        raise ProfileError(f"{doc.where('router')}: {exc}") from exc
    proto = "tls" if security is not None else "tcp"
    if parse_endpoint(router).proto != proto:
        raise ProfileError(f"{doc.where('router')}: {router!r}: "
                           f"{'security: is on: every link is TLS' if security else 'no security:'}; "
                           f"expected {proto}/<host>:<port>")
    return router


def _process(doc: YamlDoc, name: str, raw: object) -> ProcessSpec:
    """One entry of ``processes:``."""
    at: tuple[Key, ...] = ("processes", name)
    spec = mapping(raw, At(doc, at), (), PROCESS_KEYS, ProfileError, what="(" + ", ".join(PROCESS_KEYS) + ")")
    restart = mapping(spec.get("restart") or {}, At(doc, (*at, "restart")), (), ("max_restarts", "backoff_s"),
                      ProfileError, what="{max_restarts, backoff_s}")
    settings = spec.get("settings") or {}
    if not isinstance(settings, dict):
        raise ProfileError(f"{doc.where(*at, 'settings')}: expected a mapping, got {settings!r}")
    return _checked(doc, at, lambda: ProcessSpec(
        name=name, module=_require(doc, spec, at, "module", str), settings=dict(settings),
        hardware=boolean("hardware", spec.get("hardware", False)),
        restart=_checked(doc, (*at, "restart"), lambda: RestartPolicy(**restart)),
        nice=integer("nice", spec.get("nice", 0), lo=-20, hi=19), role=_role(doc, at, spec.get("role"))))


def _groups(doc: YamlDoc, raw: list[Any], processes: dict[str, ProcessSpec]) -> tuple[tuple[str, ...], ...]:
    """``groups:``: lists of process names started together, each process defined and in one group only."""
    for i, group in enumerate(raw):
        if not isinstance(group, list) or not all(isinstance(n, str) for n in group):
            raise ProfileError(
                f"{doc.where('groups', i)}: each group is a list of process names started together, e.g. "
                f"groups: [[router], [simplant], [ur10, ridgeback, mocap], [htmpc], [planner]]; got {group!r}")
    groups = tuple(tuple(g) for g in raw)
    listed = [n for g in groups for n in g]
    missing = sorted(set(listed) - set(processes))
    if missing:
        raise ProfileError(f"{doc.where('groups')}: groups name processes that are not defined: {missing}; "
                           f"defined: {sorted(processes)}")
    if len(listed) != len(set(listed)):
        twice = sorted({n for n in listed if listed.count(n) > 1})
        raise ProfileError(f"{doc.where('groups')}: {twice} appear in more than one group")
    return groups


def _role(doc: YamlDoc, at: tuple[Key, ...], value: object) -> str | None:
    """A process's ``role:`` (its certificate when security is on), checked against the roles there are."""
    if value is None:
        return None
    if value not in ROLES:
        raise ProfileError(f"{doc.where(*at, 'role')}: role {value!r}: expected one of {', '.join(ROLES)}")
    return str(value)


def node_config(profile: Profile, name: str, cls: type[T], *, missing_ok: bool = False, **overrides: Any) -> T:
    """Build ``cls`` (a frozen dataclass extending NodeConfig) from the profile's settings of ``name``.

    ``name``, ``robot`` and ``session`` come from the profile; ``overrides`` win over the file. An error
    names the file and the line of the setting it is about (the first setting its message names). With
    ``missing_ok``, a process the file does not declare gets the defaults (the recorder the CLI adds).
    """
    spec = ProcessSpec(name, "") if missing_ok and name not in profile.processes else profile.process(name)
    at: tuple[Key, ...] = ("processes", name, "settings")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    given = {**spec.settings, **overrides}
    try:  # a driver's backend section (drivers.config.DriverConfig.profile_settings)
        settings = getattr(cls, "profile_settings", dict)(given)
    except ConfigError as exc:
        raise ProfileError(f"{_where(profile, at, exc, given)}: {exc}") from exc
    unknown = sorted(set(settings) - set(fields))
    if unknown:
        valid = sorted(set(fields) - {"name", "robot", "session", SECTION_FIELD})  # a section: under its name
        raise ProfileError(f"{profile.where(*at, unknown[0])}: unknown settings {unknown}; valid: {valid}")
    hints = typing.get_type_hints(cls)
    for key, value in list(settings.items()):
        if isinstance(value, list) and "tuple" in str(hints.get(key, "")):
            settings[key] = tuple(value)
    try:
        return cls(name=name, robot=profile.robot, session=profile.session(name), **settings)  # type: ignore[call-arg]
    except SettingError as exc:
        raise ProfileError(f"{_where(profile, at, exc, given)}: {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise ProfileError(f"{profile.where(*at)}: {exc}") from exc


def _where(profile: Profile, at: tuple[Key, ...], exc: ConfigError, settings: dict[str, Any]) -> str:
    """The file and line of the setting a :class:`SettingError` names by its path (a backend's setting in its
    section: ``("rtde", "rtde_port")``), as far as the file has it; else the settings' own line."""
    path = exc.path if isinstance(exc, SettingError) else ()
    if not path or path[0] not in settings:
        return profile.where(*at)
    section = settings[path[0]]
    if len(path) > 1 and isinstance(section, dict) and path[1] not in section:  # a default: the section's line
        return profile.where_key(*at, path[0])
    return profile.where_key(*at, *path)


def derive_profile(source: str | Path, target: str | Path, *, router: str | None = None,
                   settings: dict[str, dict[str, Any]] | None = None,
                   restart: dict[str, dict[str, Any]] | None = None, drop: tuple[str, ...] = (),
                   hosts: dict[str, Any] | None = None, tls_certs: str | Path | None = None) -> Profile:
    """Write a copy of the profile ``source`` to ``target`` with another router endpoint, merged
    per-process ``settings`` / ``restart`` overrides, the processes in ``drop`` left out, another ``hosts:``
    section, and with ``tls_certs`` (a folder made by ``htmpc-stack certs``) security on: every endpoint
    ``tls/`` (for tests and benchmarks), and load it."""
    raw = yaml.safe_load(find_profile(source).read_text())
    if router is not None:
        raw["router"] = router
    if hosts is not None:
        raw["hosts"] = hosts
    if tls_certs is not None:
        raw = _with_tls(raw, Path(tls_certs))
    raw["groups"] = [[n for n in group if n not in drop] for group in raw["groups"]]
    raw["groups"] = [group for group in raw["groups"] if group]
    if raw.get("hosts"):  # a dropped process runs on no host: it is not defined either
        for name in drop:
            raw["processes"].pop(name, None)
        for host in raw["hosts"].values():
            if isinstance(host, dict) and isinstance(host.get("processes"), list):
                host["processes"] = [n for n in host["processes"] if n not in drop]
    for name, values in (settings or {}).items():
        if name not in raw.get("processes", {}):
            raise ProfileError(f"{source}: no process {name!r} to override; known: {sorted(raw['processes'])}")
        raw["processes"][name]["settings"] = _merged(raw["processes"][name].get("settings") or {}, values)
    for name, policy in (restart or {}).items():
        raw["processes"][name]["restart"] = policy
    Path(target).write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_profile(target)


def _merged(settings: dict[str, Any], values: dict[str, Any]) -> dict[str, Any]:
    """``settings`` with ``values`` over them; a section (a backend's mapping) merged key by key."""
    out = dict(settings)
    for key, value in values.items():
        old = out.get(key)
        out[key] = {**old, **value} if isinstance(old, dict) and isinstance(value, dict) else value
    return out


def _with_tls(raw: dict[str, Any], certs: Path) -> dict[str, Any]:
    """A raw profile with ``security: {certs}`` and every ``tcp/`` endpoint (router, hosts, vias) made ``tls/``."""
    def tls(endpoint: Any) -> Any:
        return f"tls/{endpoint[4:]}" if isinstance(endpoint, str) and endpoint.startswith("tcp/") else endpoint

    raw = dict(raw, security={"certs": str(certs)})
    if "router" in raw:
        raw["router"] = tls(raw["router"])
    for host in (raw.get("hosts") or {}).values():
        host["router"] = [tls(e) for e in host.get("router") or ()]
        host["connect"] = [dict(link, via=tls(link["via"])) if isinstance(link, dict) else link
                           for link in host.get("connect") or ()]
    return raw
