"""Named parameter sets of the controller, one TOML file each with its provenance written in it.

``load_params("published")`` (the default: the authors' paper-era snapshot) or ``load_params("july-2023")``
(their earlier weights), or a path to a file of the same layout. :meth:`ParamSet.config` gives the
:class:`HTMPCConfig`; every summary names the set (``HTMPCConfig.params_name``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from htmpc.config import HTMPCConfig, LineSearchParams
from htmpc.errors import ConfigError
from htmpc.lexform import lex_form_named
from htmpc.params import BarrierParams, EffortWeights, SoftConstraintParams

DEFAULT_PARAMS = "published"
_PACKAGE_DIR = "param_sets"
_SECTIONS = {"name", "provenance", "controller", "tasks", "effort", "soft"}
_CONTROLLER_KEYS = {"horizon", "dt", "max_iter", "lex_form", "lex_tolerance", "hessian_regularisation", "line_search"}
_SOFT_KEYS = {"bounds", "collision", "collision_margin", "jerk_barrier", "self_collision", "jerk_bounds"}


@dataclass(frozen=True)
class ParamSet:
    """A named parameter set: its name, where it came from (text), the file, and the configuration."""

    name: str
    provenance: str
    source: str
    base_config: HTMPCConfig

    def config(self, **overrides: Any) -> HTMPCConfig:
        """The controller configuration of this set, with any field replaced (e.g. ``lex_form``, ``limits``)."""
        return replace(self.base_config, **overrides) if overrides else self.base_config

    def describe(self) -> dict:
        """JSON-ready name, file and provenance (for summaries)."""
        return {"name": self.name, "source": self.source, "provenance": self.provenance}


def available_params() -> list[str]:
    """Names of the parameter sets shipped with the package."""
    folder = resources.files("htmpc").joinpath(_PACKAGE_DIR)
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def load_params(name_or_path: str | Path | None = None) -> ParamSet:
    """The parameter set called ``name_or_path`` (see :func:`available_params`) or read from that file."""
    key = str(name_or_path) if name_or_path is not None else DEFAULT_PARAMS
    packaged = resources.files("htmpc").joinpath(_PACKAGE_DIR, f"{key}.toml")
    if packaged.is_file():
        text, source = packaged.read_text(encoding="utf-8"), f"htmpc/{_PACKAGE_DIR}/{key}.toml"
    else:
        path = Path(key)
        if not path.is_file():
            raise ConfigError(f"parameter set {key!r}: neither a known set {available_params()} nor a file")
        text, source = path.read_text(encoding="utf-8"), str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"parameter set {source}: {exc}") from None
    return _parse(data, source)


def _require(data: dict, key: str, source: str) -> Any:
    if key not in data:
        raise ConfigError(f"parameter set {source}: missing {key!r}")
    return data[key]


def _unknown(section: str, data: dict, allowed: set[str], source: str) -> None:
    extra = sorted(set(data) - allowed)
    if extra:
        raise ConfigError(f"parameter set {source}: unknown keys in {section}: {extra} (known: {sorted(allowed)})")


def _parse(data: dict, source: str) -> ParamSet:
    _unknown("the file", data, _SECTIONS, source)
    name = str(_require(data, "name", source))
    provenance = str(_require(data, "provenance", source)).strip()
    ctrl = dict(data.get("controller", {}))
    _unknown("[controller]", ctrl, _CONTROLLER_KEYS, source)
    if "line_search" in ctrl:
        ctrl["line_search"] = LineSearchParams(**ctrl["line_search"])
    if "lex_form" in ctrl:
        try:
            ctrl["lex_form"] = lex_form_named(ctrl["lex_form"])
        except ConfigError as exc:
            raise ConfigError(f"parameter set {source}: [controller] {exc}") from None
    if isinstance(ctrl.get("lex_tolerance"), list):
        ctrl["lex_tolerance"] = tuple(ctrl["lex_tolerance"])
    tasks = tuple((kind, float(w["stage"]), float(w["terminal"])) for kind, w in data.get("tasks", {}).items())
    effort = EffortWeights(**{k: np.asarray(v, dtype=float) for k, v in data.get("effort", {}).items()})
    soft_data = dict(data.get("soft", {}))
    _unknown("[soft]", soft_data, _SOFT_KEYS, source)
    for key in ("bounds", "collision"):
        if key in soft_data:
            soft_data[key] = BarrierParams(**soft_data[key])
    try:
        config = HTMPCConfig(**ctrl, task_weights=tasks, effort=effort, soft=SoftConstraintParams(**soft_data),
                             params_name=name)
    except TypeError as exc:
        raise ConfigError(f"parameter set {source}: {exc}") from None
    return ParamSet(name, provenance, source, config)


__all__ = ["DEFAULT_PARAMS", "ParamSet", "available_params", "load_params"]
