"""Backends by name, imported only when chosen: a real backend's SDK is never loaded in simulation."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from stackbase.errors import ConfigError


@dataclass(frozen=True)
class BackendRegistry:
    """The backends of one driver: name -> ``"package.module:ClassName"``.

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
        if name not in self.entries:
            raise ConfigError(f"unknown {self.kind} {name!r}; known: {', '.join(self.names)}")
        return name

    def load(self, name: str) -> Any:
        """Import and return the backend class registered as ``name``."""
        module, _, attribute = self.entries[self.check(name)].partition(":")
        return getattr(importlib.import_module(module), attribute)
