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
import os
import re
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from htmpc_stack.keys import check_name
from htmpc_stack.yaml_doc import Key, YamlDoc, dotted, load_yaml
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
    doc: YamlDoc | None = field(default=None, compare=False, repr=False)
    """The file as parsed, for the line of a setting in error messages."""

    def where(self, *path: Key) -> str:
        """``file:line: key.path`` of a value of this profile (without a line if unknown)."""
        return self.doc.where(*path) if self.doc is not None else f"{self.path}: {dotted(path)}"

    def where_key(self, *path: Key) -> str:
        """``file:line: parent.path`` for a message that names the last key itself."""
        return self.doc.where_key(*path) if self.doc is not None else f"{self.path}: {dotted(path[:-1])}"

    def session(self) -> SessionConfig:
        """Session of a node: a peer connected to the profile's router."""
        return peer_config(connect=(self.router,), lease_ms=self.lease_ms)

    def router_session(self) -> SessionConfig:
        return router_config(listen=(self.router,), lease_ms=self.lease_ms)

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


def _checked(doc: YamlDoc, path: tuple[Key, ...], check: Callable[..., T], value: object, **bounds: Any) -> T:
    """``check(key, value, **bounds)`` for the value at ``path``; its ConfigError re-raised as a ProfileError
    naming the file and the line."""
    try:
        return check(str(path[-1]), value, **bounds)
    except ConfigError as exc:
        raise ProfileError(f"{doc.where_key(*path)}: {exc}") from exc


MIN_LEASE_MS = 500
"""Shortest liveliness lease a profile may set [ms]: below it, a loaded machine loses tokens of live
processes (every stall longer than the lease reads as a frozen process)."""


def load_profile(path: str | Path) -> Profile:
    """Read and check a profile file; every error names the file, the line and the key."""
    doc = load_yaml(path, ProfileError, "profile")
    path = Path(path)
    raw = doc.data
    if not isinstance(raw, dict):
        raise ProfileError(f"{doc.where()}: expected a mapping at the top level (robot, router, groups, processes)")
    unknown = sorted(set(raw) - {"robot", "router", "lease_ms", "groups", "processes"})
    if unknown:
        raise ProfileError(f"{doc.where(unknown[0])}: unknown keys {unknown}; "
                           "valid: robot, router, lease_ms, groups, processes")
    robot = _require(doc, raw, (), "robot", str)
    try:
        check_name(robot, "robot")
    except ValueError as exc:
        raise ProfileError(f"{doc.where('robot')}: {exc}") from exc
    try:
        router = check_endpoint(_require(doc, raw, (), "router", str), listen=True)
    except ValueError as exc:
        raise ProfileError(f"{doc.where('router')}: {exc}") from exc
    lease_ms = _checked(doc, ("lease_ms",), integer, raw.get("lease_ms", 2000), lo=MIN_LEASE_MS, unit="ms")
    processes: dict[str, ProcessSpec] = {}
    for name, spec in _require(doc, raw, (), "processes", dict).items():
        at: tuple[Key, ...] = ("processes", name)
        if not isinstance(spec, dict):
            raise ProfileError(f"{doc.where(*at)}: expected a mapping (module, settings, hardware, restart, nice)")
        extra = sorted(set(spec) - {"module", "settings", "hardware", "restart", "nice"})
        if extra:
            raise ProfileError(f"{doc.where(*at, extra[0])}: unknown keys {extra}; "
                               "valid: module, settings, hardware, restart, nice")
        restart = spec.get("restart", {}) or {}
        if not isinstance(restart, dict):
            raise ProfileError(f"{doc.where(*at, 'restart')}: expected a mapping {{max_restarts, backoff_s}}, "
                               f"got {restart!r}")
        extra = sorted(set(restart) - {"max_restarts", "backoff_s"})
        if extra:
            raise ProfileError(f"{doc.where(*at, 'restart', extra[0])}: unknown keys {extra}; "
                               "valid: max_restarts, backoff_s")
        policy = RestartPolicy(
            max_restarts=_checked(doc, (*at, "restart", "max_restarts"), integer, restart.get("max_restarts", 0), lo=0),
            backoff_s=_checked(doc, (*at, "restart", "backoff_s"), non_negative, restart.get("backoff_s", 1.0),
                               unit="s"),
        )
        settings = spec.get("settings") or {}
        if not isinstance(settings, dict):
            raise ProfileError(f"{doc.where(*at, 'settings')}: expected a mapping, got {settings!r}")
        processes[name] = ProcessSpec(
            name=name, module=_require(doc, spec, at, "module", str), settings=dict(settings),
            hardware=_checked(doc, (*at, "hardware"), boolean, spec.get("hardware", False)), restart=policy,
            nice=_checked(doc, (*at, "nice"), integer, spec.get("nice", 0), lo=-20, hi=19),
        )
    raw_groups = _require(doc, raw, (), "groups", list)
    for i, group in enumerate(raw_groups):
        if not isinstance(group, list) or not all(isinstance(n, str) for n in group):
            raise ProfileError(
                f"{doc.where('groups', i)}: each group is a list of process names started together, e.g. "
                f"groups: [[router], [simplant], [ur10, ridgeback, mocap], [htmpc], [planner]]; got {group!r}")
    groups = tuple(tuple(g) for g in raw_groups)
    listed = [n for g in groups for n in g]
    missing = sorted(set(listed) - set(processes))
    if missing:
        raise ProfileError(f"{doc.where('groups')}: groups name processes that are not defined: {missing}; "
                           f"defined: {sorted(processes)}")
    if len(listed) != len(set(listed)):
        twice = sorted({n for n in listed if listed.count(n) > 1})
        raise ProfileError(f"{doc.where('groups')}: {twice} appear in more than one group")
    return Profile(path, robot, router, lease_ms, groups, processes, doc)


def node_config(profile: Profile, name: str, cls: type[T], **overrides: Any) -> T:
    """Build ``cls`` (a frozen dataclass extending NodeConfig) from the profile's settings of ``name``.

    ``name``, ``robot`` and ``session`` come from the profile; ``overrides`` win over the file. An error
    names the file and the line of the setting it is about (the first setting its message names).
    """
    spec = profile.process(name)
    at: tuple[Key, ...] = ("processes", name, "settings")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    settings = {**spec.settings, **overrides}
    unknown = sorted(set(settings) - set(fields))
    if unknown:
        valid = sorted(set(fields) - {"name", "robot", "session"})
        raise ProfileError(f"{profile.where(*at, unknown[0])}: unknown settings {unknown}; valid: {valid}")
    hints = typing.get_type_hints(cls)
    for key, value in list(settings.items()):
        if isinstance(value, list) and "tuple" in str(hints.get(key, "")):
            settings[key] = tuple(value)
    try:
        return cls(name=name, robot=profile.robot, session=profile.session(), **settings)  # type: ignore[call-arg]
    except (TypeError, ValueError) as exc:
        named = _SETTING_NAMED.match(str(exc))
        where = (profile.where_key(*at, named.group(1)) if named and named.group(1) in settings
                 else profile.where(*at))
        raise ProfileError(f"{where}: {exc}") from exc


_SETTING_NAMED = re.compile(r"^([A-Za-z_]\w*)")
"""The setting an error message is about: the validators' messages start with the field's name."""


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


RECORDER = "recorder"
RECORDER_MODULE = "recordings.recorder"
RECORD_DIR_ENV = "HTMPC_RECORD_DIR"
"""Overrides the recorder's folder (its ``dir`` setting, default ``results/recordings``)."""
DEFAULT_RECORD_DIR = "results/recordings"


def recording_profile(profile: Profile, work_dir: Path, *, record: bool) -> Profile:
    """The profile to run: with a ``recorder`` process (``recordings.recorder``) in its own group right after the
    router's group (first if there is no router), so it records from the start; without any recorder if not
    ``record``. Unchanged if it already is so; otherwise written to ``work_dir/<stem>.run.yaml`` and loaded."""
    recorders = {n for n, p in profile.processes.items() if p.module == RECORDER_MODULE}
    if record == bool(recorders):
        return profile
    raw = yaml.safe_load(profile.path.read_text(encoding="utf-8"))
    groups = [list(group) for group in raw["groups"]]
    if record:
        if RECORDER in raw["processes"]:
            raise ProfileError(f"{profile.path}: a process is called {RECORDER!r} but does not run {RECORDER_MODULE}; "
                               "rename it or pass --no-record")
        raw["processes"][RECORDER] = {"module": RECORDER_MODULE, "settings": {}}
        router = next((i for i, g in enumerate(groups)
                       if any(profile.processes[n].module == "htmpc_stack.router" for n in g)), -1)
        groups.insert(router + 1, [RECORDER])
    else:
        for name in recorders:
            del raw["processes"][name]
        groups = [[n for n in g if n not in recorders] for g in groups]
        groups = [g for g in groups if g]
    raw["groups"] = groups
    work_dir.mkdir(parents=True, exist_ok=True)
    target = work_dir / f"{profile.path.stem}.run.yaml"
    target.write_text(f"# {profile.path} as run by htmpc-stack ({'with' if record else 'without'} the recorder)\n"
                      + yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    return load_profile(target)


def recording_files(profile: Profile, run_id: str) -> list[Path]:
    """The MCAP files the recorder of ``profile`` wrote for run ``run_id`` (none without a recorder)."""
    for spec in profile.processes.values():
        if spec.module == RECORDER_MODULE:
            folder = Path(os.environ.get(RECORD_DIR_ENV) or spec.settings.get("dir") or DEFAULT_RECORD_DIR)
            return sorted(folder.glob(f"{run_id}-*.mcap"), key=lambda p: int(p.stem.rpartition("-")[2]))
    return []
