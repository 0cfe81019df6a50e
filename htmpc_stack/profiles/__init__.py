"""The profiles the stack ships (package data: ``sim``, ``lockstep``, ``hil``, ``hardware``, ...) and the one
lookup of a profile by name or path.

``--profile lockstep`` (a bare name: no ``/``, no ``.yaml``) is the packaged ``lockstep.yaml``, read with
:mod:`importlib.resources` so that an installed wheel finds it as a checkout does; ``--profile my/lab.yaml``
(anything with a ``/`` or ending ``.yaml``/``.yml``) is that file. ``htmpc-stack profiles export DIR`` writes
editable copies (:func:`export_profiles`).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from stackbase.errors import ConfigError

SUFFIX = ".yaml"
DEFAULT = "sim"
"""The profile of ``up`` and ``demo`` when none is given: the simulated stack in real time."""


def _root() -> Path:
    """The folder of the packaged profiles (an unpacked installation: a checkout, an editable or a wheel's)."""
    root = resources.files(__name__)
    if not isinstance(root, Path):  # e.g. imported from a zip archive: child processes need a real file
        raise ConfigError(f"the packaged profiles are not files on disk ({root}); install htmpc-stack unpacked "
                          "(pip does) or give a profile file")
    return root


def packaged_names() -> list[str]:
    """The names of the packaged profiles, sorted."""
    return sorted(p.name.removesuffix(SUFFIX) for p in _root().iterdir() if p.name.endswith(SUFFIX))


def packaged_profile(name: str) -> Path:
    """The file of the packaged profile ``name`` (e.g. ``"lockstep"``); ConfigError listing the names if unknown."""
    path = _root() / f"{name}{SUFFIX}"
    if not path.is_file():
        raise ConfigError(f"no packaged profile {name!r}; the packaged profiles: {', '.join(packaged_names())} "
                          "(or give a profile file: a path with a '/' or ending .yaml)")
    return path


def is_path(text: str | Path) -> bool:
    """Whether ``text`` names a file rather than a packaged profile: a Path, or a '/' or a YAML suffix in it."""
    if isinstance(text, Path):
        return True
    return "/" in text or os.sep in text or text.endswith((".yaml", ".yml"))


def find_profile(text: str | Path) -> Path:
    """The profile file ``text`` names: a bare name is a packaged profile, a path is that file (it must exist).

    Raises ConfigError for an unknown name (listing the packaged ones) or a missing file."""
    if not is_path(text):
        return packaged_profile(str(text))
    path = Path(text)
    if path.is_file():
        return path
    hint = ""
    if path.stem in packaged_names():  # e.g. profiles/sim.yaml, the checkout's path before they were package data
        hint = f"; the packaged profile of that name is --profile {path.stem}"
    raise ConfigError(f"no profile file {str(text)!r}{hint} (packaged profiles, by name: "
                      f"{', '.join(packaged_names())})")


def export_profiles(directory: str | Path, *, force: bool = False, names: list[str] | None = None) -> list[Path]:
    """Write editable copies of the packaged profiles (all, or ``names``) into ``directory`` (created); the files
    written. Refuses, writing nothing, if one of them exists, unless ``force``."""
    folder = Path(directory)
    sources = [packaged_profile(name) for name in (names or packaged_names())]
    targets = [folder / source.name for source in sources]
    existing = [str(t) for t in targets if t.exists()]
    if existing and not force:
        raise ConfigError(f"{len(existing)} file{'s' if len(existing) > 1 else ''} would be overwritten: "
                          f"{', '.join(existing)}; nothing written (--force replaces them)")
    folder.mkdir(parents=True, exist_ok=True)
    for source, target in zip(sources, targets, strict=True):
        target.write_bytes(source.read_bytes())
    return targets
