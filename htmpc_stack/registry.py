"""Backends by name, imported only when chosen: a real backend's SDK is never loaded in simulation.

A backend owns its settings, as ros2_control's hardware interfaces own their parameters. Each backend class
(:class:`Backend`) declares them as a frozen dataclass (:class:`BackendSettings`, ``Settings``), says whether it
runs on simulated time (``supports_lockstep``) and answers ``probe(config)`` (``htmpc-stack check``). A profile
names the backend and gives its settings in a section of their own, under the backend's name::

    settings: {backend: rtde, rtde: {host: 192.168.1.10}}

:class:`BackendRegistry` is the one place backend names are compared: the node's configuration asks it for the
chosen backend's settings (:meth:`~BackendRegistry.settings`), whether lockstep is allowed
(:meth:`~BackendRegistry.check_lockstep`) and, from a profile's mapping, which keys are the backend's section
(:meth:`~BackendRegistry.sections`).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import typing
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, TypeVar

from stackbase.errors import ConfigError, SettingError

SECTION_FIELD = "backend_settings"
"""The configuration field that holds the chosen backend's settings (a :class:`BackendSettings`)."""

S = TypeVar("S", bound="BackendSettings")


@dataclass(frozen=True, kw_only=True)
class BackendSettings:
    """A backend's own settings; a backend's subclass adds its fields and checks them in ``__post_init__``
    (with :mod:`stackbase.checks`, each message starting with the field's name)."""

    def check_with(self, config: Any) -> None:
        """Checks against the node's shared settings (e.g. a timeout of at least two of its periods); none here."""

    @classmethod
    def of(cls: type[S], config: Any) -> S:
        """The settings of ``config`` (a node configuration with a ``backend_settings`` field), typed as ``cls``."""
        settings = getattr(config, SECTION_FIELD, None)
        if not isinstance(settings, cls):
            raise ConfigError(f"{SECTION_FIELD}: expected {cls.__name__}, got {type(settings).__name__}")
        return settings


@dataclass(frozen=True, kw_only=True)
class NoSettings(BackendSettings):
    """The settings of a backend that has none of its own."""


class Backend:
    """What every backend class declares for its registry (the drivers' and the motion-capture bridge's)."""

    Settings: ClassVar[type[BackendSettings]] = NoSettings
    """The backend's settings, read from the profile's section named after the backend."""

    supports_lockstep: ClassVar[bool] = False
    """True for a backend on the plant's simulated time: only such a backend runs in lockstep."""

    device: ClassVar[str] = ""
    """What the backend drives, for :meth:`probe`'s default (e.g. ``"the simulated arm"``)."""

    @classmethod
    def probe(cls, config: Any) -> list[str]:
        """``--probe`` (``htmpc-stack check``): what the device says about itself, one line each; nothing is
        commanded. An unreachable or refusing device raises. The default: a backend without a device."""
        what = cls.device or f"backend {config.backend}"
        return [f"{config.name}: backend {config.backend}: {what}, no device to probe"]


@dataclass(frozen=True)
class BackendRegistry:
    """The backends of one node: name -> ``"package.module:ClassName"`` (a :class:`Backend`).

    kind: what the backends drive, for messages (e.g. ``"UR10 backend"``).
    """

    kind: str
    entries: Mapping[str, str]

    def __post_init__(self) -> None:
        object.__setattr__(self, "entries", MappingProxyType(dict(self.entries)))
        for name, target in self.entries.items():
            module, _, attribute = target.partition(":")
            if not (module and attribute):
                raise ConfigError(f"{self.kind} {name!r}: expected 'package.module:ClassName', got {target!r}")

    @property
    def names(self) -> tuple[str, ...]:
        """The registered backend names, sorted."""
        return tuple(sorted(self.entries))

    def check(self, name: str) -> str:
        """Return ``name`` if it is registered, else raise ConfigError listing the known ones."""
        if not isinstance(name, str) or name not in self.entries:
            raise ConfigError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names)}")
        return name

    def load(self, name: str) -> Any:
        """Import and return the backend class registered as ``name``."""
        module, _, attribute = self.entries[self.check(name)].partition(":")
        return getattr(importlib.import_module(module), attribute)

    def settings_class(self, name: str) -> type[BackendSettings]:
        """The settings dataclass of backend ``name`` (:class:`NoSettings` for a class that declares none)."""
        settings = getattr(self.load(name), "Settings", NoSettings)
        return settings if isinstance(settings, type) and issubclass(settings, BackendSettings) else NoSettings

    def settings(self, name: str, value: object, config: Any) -> BackendSettings:
        """Backend ``name``'s settings from ``value``: its profile section (a mapping; None: every default) or
        already its settings, checked against the node's ``config`` (:meth:`BackendSettings.check_with`).
        Errors are :class:`SettingError` with the path from the section: ``rtde.rtde_port 0: expected ...``."""
        cls = self.settings_class(name)
        if value is None:
            value = {}
        if not isinstance(value, (cls, Mapping)):
            raise SettingError(name, f"{value!r}: expected the {name} backend's settings, a mapping")
        settings = value if isinstance(value, BackendSettings) else _build(cls, name, value)
        try:
            settings.check_with(config)
        except ConfigError as error:
            raise _within(name, error) from None
        return settings

    def check_lockstep(self, name: str, lockstep: bool) -> None:
        """Raise ConfigError if ``lockstep`` is asked of a backend that does not run on simulated time."""
        if lockstep and not getattr(self.load(name), "supports_lockstep", False):
            able = [n for n in self.names if getattr(self.load(n), "supports_lockstep", False)]
            raise ConfigError(f"lockstep: only the {', '.join(map(repr, able)) or 'no'} backend runs on simulated "
                              f"time, not {name!r}")

    def probe(self, config: Any) -> list[str]:
        """``--probe``: the chosen backend's :meth:`Backend.probe` of ``config``."""
        return list(self.load(config.backend).probe(config))

    def sections(self, settings: Mapping[str, Any], fields: Collection[str]) -> dict[str, Any]:
        """A profile's ``settings`` mapping as the node configuration's keywords: the chosen backend's section
        (the key named after it) becomes ``backend_settings``. ``fields``: the configuration's own fields.

        Refused with a ConfigError that shows the profile's form: a section of a backend not chosen, and a
        setting of a backend written at the node's level (the flat form before backends owned their settings)."""
        backend = settings.get("backend")
        out = {key: value for key, value in settings.items() if key not in self.entries}
        for key in settings:
            if key in self.entries and key != backend:
                raise SettingError(key, f"(a section): the settings of the {key!r} backend, but backend is "
                                        f"{backend!r}: give only the chosen backend's section "
                                        f"(backend: {key}, {key}: {{...}})")
        if SECTION_FIELD in settings:
            raise SettingError(SECTION_FIELD, f"(in a profile): write the backend's settings under its name: "
                                              f"settings: {{backend: {backend}, {backend}: {{...}}}}")
        if isinstance(backend, str) and backend in settings:
            out[SECTION_FIELD] = settings[backend]
        for key in out:
            if key not in fields and key != SECTION_FIELD:
                self._refuse_flat(key, out[key], backend)
        return out

    def _refuse_flat(self, key: str, value: object, backend: object) -> None:
        """Raise the new form if ``key`` is a setting of one of the backends (the chosen one first)."""
        names = sorted(self.names, key=lambda n: n != backend)
        owner = next((n for n in names if key in _field_names(self.settings_class(n))), None)
        if owner is not None:
            shown = json.dumps(value, default=str)
            raise SettingError(key, f"{shown}: a setting of the {owner!r} backend, given in its own section: "
                                    f"settings: {{backend: {owner}, {owner}: {{{key}: {shown}}}}}")


class BackendChoice:
    """The part of a node's configuration that chooses a backend from its ``BACKENDS`` registry and holds that
    backend's settings (the drivers' and the mocap bridge's): the dataclass declares the fields ``backend``,
    ``backend_settings`` and ``lockstep``; its ``_check`` calls :meth:`_check_backend`."""

    BACKENDS: ClassVar[BackendRegistry]
    backend: str
    backend_settings: BackendSettings | Mapping[str, Any] | None
    lockstep: bool

    def _check_backend(self) -> None:
        """The backend registered, lockstep only with a backend that supports it, its own settings (its section)
        checked and kept as its ``Settings``."""
        self.BACKENDS.check(self.backend)
        self.BACKENDS.check_lockstep(self.backend, self.lockstep)
        object.__setattr__(self, "backend_settings", self.BACKENDS.settings(self.backend, self.backend_settings, self))

    @property
    def settings(self) -> BackendSettings:
        """The backend's own settings (checked: a :class:`BackendSettings` once constructed)."""
        settings = self.backend_settings
        return settings if isinstance(settings, BackendSettings) else NoSettings()


def _field_names(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _build(cls: type[S], name: str, section: Mapping[str, Any]) -> S:
    """``cls(**section)``, unknown keys refused with the valid ones, lists made tuples for tuple fields."""
    valid = _field_names(cls)
    unknown = sorted(set(section) - valid)
    if unknown:
        raise SettingError((name, unknown[0]), f"(unknown): not a setting of the {name!r} backend; valid: "
                                               f"{', '.join(sorted(valid)) or 'none'}")
    hints = typing.get_type_hints(cls)
    values = {key: tuple(v) if isinstance(v, list) and "tuple" in str(hints.get(key, "")) else v
              for key, v in section.items()}
    try:
        return cls(**values)
    except ConfigError as error:
        raise _within(name, error) from None


def _within(name: str, error: ConfigError) -> SettingError:
    """``error`` of a setting of backend ``name``'s section, its path from the node's settings."""
    return error.within(name) if isinstance(error, SettingError) else SettingError(name, str(error))
