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

from htmpc_stack.keys import check_name
from htmpc_stack.zconfig import SessionConfig, check_endpoint, peer_config, router_config
from mm_description.errors import ConfigError
from mm_description.validate import boolean, integer, non_negative

T = TypeVar("T")


class ProfileError(ConfigError):
    """A profile file is missing, malformed or inconsistent; the message names the file and the key."""


@dataclass(frozen=True)
class RestartPolicy:
    """Restart a crashed process at most ``max_restarts`` times, waiting ``backoff_s`` [s], doubling."""

    max_restarts: int = 0
    backoff_s: float = 1.0

    def __post_init__(self) -> None:
        integer("max_restarts", self.max_restarts, lo=0)
        non_negative("backoff_s", self.backoff_s, unit="s")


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


@dataclass(frozen=True)
class Profile:
    """A loaded profile (see the module docstring for the file format)."""

    path: Path
    robot: str
    router: str
    lease_ms: int
    groups: tuple[tuple[str, ...], ...]
    processes: dict[str, ProcessSpec]

    def session(self) -> SessionConfig:
        """Session of a node: a peer connected to the profile's router."""
        return peer_config(connect=(self.router,), lease_ms=self.lease_ms)

    def router_session(self) -> SessionConfig:
        return router_config(listen=(self.router,), lease_ms=self.lease_ms)

    def process(self, name: str) -> ProcessSpec:
        if name not in self.processes:
            raise ProfileError(f"{self.path}: no process {name!r}; known: {sorted(self.processes)}")
        return self.processes[name]


def _require(mapping: dict, key: str, kind: type, where: str) -> Any:
    if key not in mapping:
        raise ProfileError(f"{where}: missing '{key}'")
    value = mapping[key]
    if not isinstance(value, kind):
        raise ProfileError(f"{where}.{key}: expected {kind.__name__}, got {type(value).__name__}")
    return value


def _checked(where: str, check: Callable[..., T], key: str, value: object, **bounds: Any) -> T:
    """``check(key, value, **bounds)``, its ConfigError re-raised as a ProfileError naming ``where``."""
    try:
        return check(key, value, **bounds)
    except ConfigError as exc:
        raise ProfileError(f"{where}: {exc}") from exc


def load_profile(path: str | Path) -> Profile:
    """Read and check a profile file."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ProfileError(f"cannot read profile {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ProfileError(f"profile {path} is not valid YAML: {exc}") from exc
    if not isinstance(raw, dict):
        raise ProfileError(f"profile {path}: expected a mapping at the top level")
    where = str(path)
    unknown = set(raw) - {"robot", "router", "lease_ms", "groups", "processes"}
    if unknown:
        raise ProfileError(f"{where}: unknown keys {sorted(unknown)}")
    robot = _require(raw, "robot", str, where)
    try:
        check_name(robot, "robot")
        router = check_endpoint(_require(raw, "router", str, where), listen=True)
    except ValueError as exc:
        raise ProfileError(f"{where}: {exc}") from exc
    lease_ms = _checked(where, integer, "lease_ms", raw.get("lease_ms", 2000), lo=1, unit="ms")
    processes: dict[str, ProcessSpec] = {}
    for name, spec in _require(raw, "processes", dict, where).items():
        w = f"{where}: processes.{name}"
        if not isinstance(spec, dict):
            raise ProfileError(f"{w}: expected a mapping")
        extra = set(spec) - {"module", "settings", "hardware", "restart", "nice"}
        if extra:
            raise ProfileError(f"{w}: unknown keys {sorted(extra)}")
        restart = spec.get("restart", {}) or {}
        if not isinstance(restart, dict):
            raise ProfileError(f"{w}.restart: expected a mapping {{max_restarts, backoff_s}}, got {restart!r}")
        try:
            policy = RestartPolicy(**restart)
        except (TypeError, ConfigError) as exc:
            raise ProfileError(f"{w}.restart: {exc}") from exc
        settings = spec.get("settings") or {}
        if not isinstance(settings, dict):
            raise ProfileError(f"{w}.settings: expected a mapping, got {settings!r}")
        processes[name] = ProcessSpec(
            name=name, module=_require(spec, "module", str, w), settings=dict(settings),
            hardware=_checked(w, boolean, "hardware", spec.get("hardware", False)), restart=policy,
            nice=_checked(w, integer, "nice", spec.get("nice", 0), lo=-20, hi=19),
        )
    groups = tuple(tuple(g) for g in _require(raw, "groups", list, where) if isinstance(g, list))
    if len(groups) != len(raw["groups"]) or not all(isinstance(n, str) for g in groups for n in g):
        raise ProfileError(f"{where}: groups: expected a list of lists of process names, got {raw['groups']!r}")
    listed = [n for g in groups for n in g]
    missing = sorted(set(listed) - set(processes))
    if missing:
        raise ProfileError(f"{where}: groups name processes that are not defined: {missing}")
    if len(listed) != len(set(listed)):
        raise ProfileError(f"{where}: a process appears in more than one group")
    return Profile(path, robot, router, lease_ms, groups, processes)


def node_config(profile: Profile, name: str, cls: type[T], **overrides: Any) -> T:
    """Build ``cls`` (a frozen dataclass extending NodeConfig) from the profile's settings of ``name``.

    ``name``, ``robot`` and ``session`` come from the profile; ``overrides`` win over the file.
    """
    spec = profile.process(name)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    settings = {**spec.settings, **overrides}
    unknown = set(settings) - set(fields)
    if unknown:
        valid = sorted(set(fields) - {"name", "robot", "session"})
        raise ProfileError(f"{profile.path}: processes.{name}.settings: unknown {sorted(unknown)}; valid: {valid}")
    hints = typing.get_type_hints(cls)
    for key, value in list(settings.items()):
        if isinstance(value, list) and "tuple" in str(hints.get(key, "")):
            settings[key] = tuple(value)
    try:
        return cls(name=name, robot=profile.robot, session=profile.session(), **settings)  # type: ignore[call-arg]
    except (TypeError, ValueError) as exc:
        raise ProfileError(f"{profile.path}: processes.{name}.settings: {exc}") from exc


def derive_profile(source: str | Path, target: str | Path, *, router: str | None = None,
                   settings: dict[str, dict[str, Any]] | None = None,
                   restart: dict[str, dict[str, Any]] | None = None, drop: tuple[str, ...] = ()) -> Profile:
    """Write a copy of the profile ``source`` to ``target`` with another router endpoint, merged
    per-process ``settings`` / ``restart`` overrides and the processes in ``drop`` left out (for tests
    and benchmarks), and load it."""
    raw = yaml.safe_load(Path(source).read_text())
    if router is not None:
        raw["router"] = router
    raw["groups"] = [[n for n in group if n not in drop] for group in raw["groups"]]
    raw["groups"] = [group for group in raw["groups"] if group]
    for name, values in (settings or {}).items():
        if name not in raw.get("processes", {}):
            raise ProfileError(f"{source}: no process {name!r} to override; known: {sorted(raw['processes'])}")
        raw["processes"][name]["settings"] = {**(raw["processes"][name].get("settings") or {}), **values}
    for name, policy in (restart or {}).items():
        raw["processes"][name]["restart"] = policy
    Path(target).write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_profile(target)
