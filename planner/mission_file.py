"""Mission files: a task sequence in YAML, loaded into a :class:`planner.mission.Mission`.

Format (world frame: x, y on the floor, z up; SI units)::

    name: delivery              # optional label for logs
    window_size: 2              # optional: L, tasks the controller sees at once (2: HT-Arch)
    rounds: 1                   # optional: run the task list this many times (names get _r<k> if > 1)
    tasks:
      - kind: base_line         # the base drives a straight line from where it is when the task starts
        name: base_to_person_1
        position: [0.0, 1.2]    # target (x, y) [m]
        speed: 0.5              # along the line [m/s]
        tolerance: 0.8          # done within this distance of the target [m]
        hold: 0.0               # optional: ... for this long [s] (default 0)
        serves: person_1        # optional: the ee_target this base target was derived from
      - kind: ee_target         # the end effector holds a point
        name: person_1
        position: [0.0, 2.0, 0.8]   # (x, y, z) [m]
        frame: world            # optional: world (default) or base (placed with the base pose at start)
        tolerance: 0.02         # [m]
        hold: 1.0               # [s]

Task names become task ids on the bus: 1-64 characters, a lowercase letter then lowercase letters,
digits, '_' or '-'. Every error names the file, the line and the offending field. Targets are checked
against the robot's workspace (:mod:`mm_description.workspace`): a base target outside the base
workspace, or an EE target above the arm's highest point, under the floor or out of reach, is refused
at load, before anything moves.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

from htmpc_stack.keys import check_name
from htmpc_stack.yaml_doc import At, YamlDoc, load_yaml, mapping
from mm_description.workspace import check_base_target, check_ee_target
from planner.mission import BaseLine, Completion, EETarget, Mission, TaskSpec
from stackbase.checks import Vector
from stackbase.errors import ConfigError, InputError, SettingError

DEFAULT_WINDOW_SIZE = 2
"""L of the hierarchical-task architecture."""

_TOP_REQUIRED = ("tasks",)
_TOP_OPTIONAL = ("name", "window_size", "rounds")


class MissionFileError(ConfigError):
    """A mission file is missing, malformed or inconsistent; the message names the file and the field."""


def load_mission(path: str | Path) -> Mission:
    """Read and check the mission file at ``path``; every error names the file, the line and the field."""
    return parse_document(load_yaml(path, MissionFileError, "mission file"))


def parse_mission(document: object, source: str = "<mission>") -> Mission:
    """The mission described by an already parsed YAML ``document``; ``source`` names it in errors."""
    return parse_document(YamlDoc(source, document))


def parse_document(doc: YamlDoc) -> Mission:
    """The mission of a parsed mission file, checked against the robot's workspace."""
    top_at = At(doc)
    top = _mapping(doc.data, top_at, _TOP_REQUIRED, _TOP_OPTIONAL)
    name = top.get("name", Path(doc.source).stem)
    if not isinstance(name, str):
        raise MissionFileError(f"{top_at / 'name'}: expected a string, got {name!r}")
    window_size = _count(top, "window_size", top_at, DEFAULT_WINDOW_SIZE)
    rounds = _count(top, "rounds", top_at, 1)
    entries = top["tasks"]
    if not isinstance(entries, list) or not entries:
        raise MissionFileError(f"{top_at / 'tasks'}: expected a non-empty list of tasks, got {entries!r}")
    raw = [_task(entry, top_at / "tasks" / i) for i, entry in enumerate(entries)]
    _check_serves(raw, top_at / "tasks")
    tasks: list[TaskSpec] = []
    for k in range(1, rounds + 1):
        suffix = f"_r{k}" if rounds > 1 else ""
        tasks.extend(_renamed(spec, suffix, top_at) for spec in raw)
    try:
        return Mission(tuple(tasks), window_size, name)
    except ConfigError as exc:
        raise MissionFileError(f"{top_at}: {exc}") from exc


# --------------------------------------------------------------------------------------------------
def _base_line(entry: Mapping[str, Any], at: At) -> TaskSpec:
    serves = entry.get("serves")
    position = _vector(entry, "position", 2, at)
    _reachable(check_base_target, position, at / "position")
    return BaseLine(
        _name(entry["name"], at / "name"),
        _completion(entry, at),
        cast(tuple[float, float], position),
        _number(entry, "speed", at, positive=True),
        serves=None if serves is None else _name(serves, at / "serves"),
    )


def _ee_target(entry: Mapping[str, Any], at: At) -> TaskSpec:
    frame = entry.get("frame", "world")
    if frame not in ("world", "base"):
        raise MissionFileError(f"{at / 'frame'}: expected 'world' or 'base', got {frame!r}")
    position = _vector(entry, "position", 3, at)
    _reachable(lambda p, what: check_ee_target(p, frame, what), position, at / "position")
    return EETarget(_name(entry["name"], at / "name"), _completion(entry, at),
                    cast(tuple[float, float, float], position), frame)


def _reachable(check: Callable[[tuple[float, ...], str], None], position: tuple[float, ...], at: At) -> None:
    """``check`` (a :mod:`mm_description.workspace` check) of ``position``, refused as a MissionFileError."""
    try:
        check(position, "target")
    except InputError as exc:
        raise MissionFileError(f"{at}: {exc}; the robot cannot reach it") from exc


_KINDS: dict[str, tuple[Callable[[Mapping[str, Any], At], TaskSpec], tuple[str, ...], tuple[str, ...]]] = {
    "base_line": (_base_line, ("kind", "name", "position", "speed", "tolerance"), ("hold", "serves")),
    "ee_target": (_ee_target, ("kind", "name", "position", "tolerance"), ("hold", "frame")),
}
"""Task kinds: builder, required fields, optional fields."""


def _task(entry: object, at: At) -> TaskSpec:
    if not isinstance(entry, dict):
        raise MissionFileError(f"{at}: expected a mapping, got {entry!r}")
    if "kind" not in entry:
        raise MissionFileError(f"{at}: missing kind; known kinds: {', '.join(_KINDS)}")
    if entry["kind"] not in _KINDS:
        raise MissionFileError(f"{at / 'kind'}: {entry['kind']!r} is not a task kind; known kinds: {', '.join(_KINDS)}")
    build, required, optional = _KINDS[entry["kind"]]
    try:
        return build(_mapping(entry, at, required, optional), at)
    except MissionFileError:
        raise  # already names the file and the field
    except ConfigError as exc:
        raise MissionFileError(f"{at}: {exc}") from exc


def _completion(entry: Mapping[str, Any], at: At) -> Completion:
    tolerance = _number(entry, "tolerance", at, positive=True)
    hold = _number(entry, "hold", at, positive=False) if "hold" in entry else 0.0
    return Completion(tolerance, hold)


def _check_serves(tasks: list[TaskSpec], at: At) -> None:
    ee_names = sorted(spec.name for spec in tasks if isinstance(spec, EETarget))
    for i, spec in enumerate(tasks):
        if isinstance(spec, BaseLine) and spec.serves is not None and spec.serves not in ee_names:
            raise MissionFileError(f"{at / i / 'serves'}: {spec.serves!r} is not an ee_target of this "
                                   f"mission; ee_targets: {ee_names}")


def _renamed(spec: TaskSpec, suffix: str, at: At) -> TaskSpec:
    """``spec`` renamed for a repeated round (and its ``serves`` with it)."""
    if not suffix:
        return spec
    changes: dict[str, Any] = {"name": _name(spec.name + suffix, f"{at / 'rounds'} (task {spec.name!r} repeated)")}
    if isinstance(spec, BaseLine) and spec.serves is not None:
        changes["serves"] = spec.serves + suffix
    return replace(spec, **changes)


# --------------------------------------------------------------------------------------------------
def _mapping(value: object, at: At, required: tuple[str, ...], optional: tuple[str, ...]) -> dict[str, Any]:
    return mapping(value, at, required, optional, MissionFileError)


def _number(entry: Mapping[str, Any], key: str, at: At, *, positive: bool) -> float:
    """``entry[key]`` as a finite number, > 0 if ``positive`` else >= 0."""
    value = entry[key]
    bound = "> 0" if positive else ">= 0"
    number = float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan
    if not (math.isfinite(number) and (number > 0 or (number == 0 and not positive))):
        raise MissionFileError(f"{at / key}: expected a finite number {bound}, got {value!r}")
    return number


def _vector(entry: Mapping[str, Any], key: str, size: int, at: At) -> tuple[float, ...]:
    value, kind = entry[key], Vector(size, unit="m")
    try:
        return kind.parse(key, value if isinstance(value, list) else None)
    except SettingError:
        raise MissionFileError(f"{at / key}: expected {kind.expected()}, got {value!r}") from None


def _count(top: Mapping[str, Any], key: str, at: At, default: int) -> int:
    value = top.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise MissionFileError(f"{at / key}: expected an integer >= 1, got {value!r}")
    return value


def _name(value: object, where: At | str) -> str:
    try:
        return check_name(value, "task")
    except ValueError as exc:
        raise MissionFileError(f"{where}: {exc}") from exc
