"""Scenes: the named people, places and objects an instruction may refer to, where they are, and the mocap
body that moves each of them live.

Scene file format (YAML; world frame: x, y on the floor, z up; SI units)::

    name: delivery                 # optional label
    entities:
      - name: Red                  # how people call it (case-insensitive; letters, digits, spaces, '_', '-')
        kind: person               # person, place or object
        aliases: [person 1]        # optional: other names; one alias shared by several entities makes a
                                   # reference by it ambiguous ("chair")
        position: [0.0, 2.0]       # (x, y) [m]: where the end effector goes (a person's hand-over point)
        height: 0.8                # optional: z of that point [m] (default 0.8, the delivery mission's)
        body: person_1             # optional: the mocap body whose pose moves the entity (Scene.update)
        body_standoff: 0.35        # optional: the body stands this far beyond `position`, away from the
                                   # origin [m] (simplant's people stand 0.35 m behind their hand-over point)
        heading: 0.0               # optional: the single-task architecture's base heading there [rad]
        body_heights: {head: 1.2}  # optional: a person's own heights of body parts [m] (seated, say); the
                                   # others are a standing adult's (planner.language.lexicon.BODY_HEIGHTS_M)

Every error names the file, the line and the field. Positions are checked against the workspace
(:mod:`mm_description.workspace`): the base workspace for (x, y), the arm's reach for the height.

Reference by name (:meth:`Scene.lookup`): case-insensitive, articles ("the", "a", "an") dropped, '_' and '-'
read as spaces; the kind words ``person``/``place``/``object`` refer to every entity of that kind. A name
that fits several entities is ambiguous. Typo policy: a word that is one edit (insertion, deletion,
substitution or swap of two neighbouring letters) from a name or alias of at least 4 characters is taken
for it when exactly one entity is that close, and never changes a number ("chair 9" is not "chair 1");
otherwise it is refused with the closest known names.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal, cast, get_args

from htmpc_stack.yaml_doc import At, YamlDoc, load_yaml, mapping, parse_yaml
from mm_description.workspace import check_base_target, check_ee_target
from planner.language.errors import InstructionError, SceneError
from planner.language.lexicon import BODY_HEIGHTS_M
from stackbase.checks import Vector
from stackbase.errors import InputError, SettingError

EntityKind = Literal["person", "place", "object"]
ENTITY_KINDS: tuple[EntityKind, ...] = get_args(EntityKind)
DEFAULT_HEIGHT_M = 0.8
"""Hand-over height when an entity gives none [m] (the delivery mission's EE z)."""
TYPO_MIN_CHARS = 4
"""Only names and aliases this long or longer accept a one-edit misspelling."""
SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
DEFAULT_SCENE = SCENES_DIR / "delivery.yaml"

_NAME = re.compile(r"^[a-z0-9][a-z0-9 _'-]{0,63}$", re.IGNORECASE)
_ARTICLES = ("the", "a", "an")
_ENTITY_REQUIRED = ("name", "kind", "position")
_ENTITY_OPTIONAL = ("aliases", "height", "body", "body_standoff", "heading", "body_heights")


def normalize(text: str) -> str:
    """A reference as compared: lowercase, '_' and '-' as spaces, no leading article, single spaces."""
    words = re.sub(r"[_\-]", " ", text.lower()).split()
    while words and words[0] in _ARTICLES:
        words = words[1:]
    return " ".join(words)


@dataclass(frozen=True)
class SceneEntity:
    """A person, place or object of the scene.

    Attributes:
        name: its name (as written in the scene file).
        kind: person, place or object.
        position: (x, y) where the end effector goes [m], world.
        height: z of the hand-over point [m].
        aliases: other names it answers to.
        body: the mocap body that moves it, or None (static).
        body_standoff: distance of the body beyond ``position``, away from the origin [m].
        heading: single-task base heading at it [rad], or None (then the architecture's rule).
        body_heights: (body part, height [m]) pairs of its own ("head height" for a seated person), over the
            standing adult's figures of :data:`planner.language.lexicon.BODY_HEIGHTS_M`.
    """

    name: str
    kind: EntityKind
    position: tuple[float, float]
    height: float = DEFAULT_HEIGHT_M
    aliases: tuple[str, ...] = ()
    body: str | None = None
    body_standoff: float = 0.0
    heading: float | None = None
    body_heights: tuple[tuple[str, float], ...] = ()

    def body_height(self, part: str) -> float:
        """The height of ``part`` ("head", "waist", ...) [m]: its own, else a standing adult's."""
        own = dict(self.body_heights)
        return own.get(part, BODY_HEIGHTS_M[part])

    @property
    def target(self) -> tuple[float, float, float]:
        """The hand-over point (x, y, height) [m], world."""
        return (self.position[0], self.position[1], self.height)

    @property
    def slug(self) -> str:
        """The name as a task-name part: lowercase letters, digits and '_'."""
        return re.sub(r"[^a-z0-9]+", "_", self.name.lower()).strip("_") or "entity"


@dataclass
class Scene:
    """The entities an instruction may name. :meth:`update` moves one from its mocap body (live)."""

    entities: tuple[SceneEntity, ...]
    name: str = "scene"
    _index: dict[str, list[str]] = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.entities = tuple(self.entities)
        if not self.entities:
            raise SceneError(f"scene {self.name!r}: no entities")
        names = [normalize(e.name) for e in self.entities]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise SceneError(f"scene {self.name!r}: entity names must be unique; repeated: {repeated}")
        bodies = [e.body for e in self.entities if e.body is not None]
        repeated = sorted({b for b in bodies if bodies.count(b) > 1})
        if repeated:
            raise SceneError(f"scene {self.name!r}: each body moves one entity; repeated: {repeated}")
        self._index = {}
        for entity, key in zip(self.entities, names, strict=True):
            self._index.setdefault(key, []).append(entity.name)
        for entity in self.entities:
            for alias in entity.aliases:
                key = normalize(alias)
                if key in names and key != normalize(entity.name):
                    raise SceneError(f"scene {self.name!r}: alias {alias!r} of {entity.name!r} is the name of "
                                     f"another entity")
                if entity.name not in self._index.setdefault(key, []):
                    self._index[key].append(entity.name)

    # ----------------------------------------------------------------------------------------------
    def __iter__(self) -> Iterator[SceneEntity]:
        return iter(self.entities)

    def names(self, kind: EntityKind | None = None) -> list[str]:
        """Entity names (of ``kind``, if given), in file order."""
        return [e.name for e in self.entities if kind is None or e.kind == kind]

    def entity(self, name: str) -> SceneEntity:
        """The entity called exactly ``name`` (case-insensitive, no aliases); the error lists the known ones."""
        for e in self.entities:
            if normalize(e.name) == normalize(name):
                return e
        raise InstructionError(f"{name!r} is not in the scene {self.name!r}; known: {', '.join(self.names())}",
                               "unknown_name")

    def references(self) -> Mapping[str, tuple[str, ...]]:
        """Every name and alias as compared (:func:`normalize`) -> the names of the entities it refers to."""
        return {key: tuple(names) for key, names in self._index.items()}

    def of_kind(self, kind: EntityKind) -> list[SceneEntity]:
        return [e for e in self.entities if e.kind == kind]

    def lookup(self, text: str, kinds: Sequence[EntityKind] = ENTITY_KINDS) -> SceneEntity:
        """The one entity ``text`` names, among ``kinds`` (see the module docstring for the rules and the typo
        policy); an unknown, ambiguous or wrong-kind reference raises an :class:`InstructionError`."""
        key = normalize(text)
        if not key:
            raise InstructionError(f"an empty name; known: {', '.join(self.names())}", "incomplete")
        if key in ENTITY_KINDS or key in ("people", "persons", "someone", "somebody"):
            kind = cast(EntityKind, "person" if key not in ENTITY_KINDS else key)
            found = self.of_kind(kind)
            if len(found) == 1:
                return self._kind_checked(found[0], text, kinds)
            raise InstructionError(f"{text!r} is ambiguous: the scene has {len(found)} of kind {kind} "
                                   f"({', '.join(e.name for e in found)}); name one", "ambiguous")
        matches = self._index.get(key)
        if matches is None:
            matches = self._typo(key, text)
        if len(matches) > 1:
            raise InstructionError(f"{text!r} is ambiguous: it could be {', '.join(matches)}; name one", "ambiguous")
        return self._kind_checked(self.entity(matches[0]), text, kinds)

    def update(self, body_name: str, position: Sequence[float]) -> SceneEntity | None:
        """The mocap body ``body_name`` is at ``position`` (x, y[, z]) [m]: move the entity it carries (its
        hand-over point ``body_standoff`` short of the body, toward the origin) and return it moved; None if
        no entity follows that body. A non-finite position raises an InputError."""
        for i, entity in enumerate(self.entities):
            if entity.body != body_name:
                continue
            if len(position) < 2 or not all(math.isfinite(float(v)) for v in position[:2]):
                raise InputError(f"body {body_name!r}: expected a finite (x, y[, z]) position [m], got {position!r}")
            x, y = float(position[0]), float(position[1])
            distance = math.hypot(x, y)
            if entity.body_standoff > 0:
                if not distance > entity.body_standoff:
                    raise InputError(f"body {body_name!r} at ({x:g}, {y:g}) m is within its standoff "
                                     f"{entity.body_standoff:g} m of the origin")
                scale = 1.0 - entity.body_standoff / distance
                x, y = x * scale, y * scale
            moved = replace(entity, position=(x, y))
            self.entities = (*self.entities[:i], moved, *self.entities[i + 1:])
            return moved
        return None

    # ----------------------------------------------------------------------------------------------
    def _kind_checked(self, entity: SceneEntity, text: str, kinds: Sequence[EntityKind]) -> SceneEntity:
        if entity.kind not in kinds:
            fitting = [e.name for e in self.entities if e.kind in kinds]
            raise InstructionError(f"{text!r} is {entity.name}, a {entity.kind}; this needs a "
                                   f"{' or '.join(kinds)}: {', '.join(fitting)}", "unknown_action")
        return entity

    def _typo(self, key: str, text: str) -> list[str]:
        """Entities one edit from ``key`` by a name or alias of >= TYPO_MIN_CHARS characters (the typo policy)."""
        close: list[str] = []
        for known, entities in self._index.items():
            if (len(known) >= TYPO_MIN_CHARS and _digits(key) == _digits(known)
                    and edit_distance(key, known) <= 1):
                close.extend(e for e in entities if e not in close)
        if close:
            return close
        ranked = sorted(self._index, key=lambda k: (edit_distance(key, k), k))
        closest = list(dict.fromkeys(self._index[k][0] for k in ranked))[:3]
        raise InstructionError(f"{text!r} is not in the scene {self.name!r}; closest: {', '.join(closest)}; "
                               f"known: {', '.join(self.names())}", "unknown_name")


def _digits(text: str) -> list[str]:
    """The numbers in a name: a typo never changes one ("chair 9" is not "chair 1")."""
    return re.findall(r"\d+", text)


def edit_distance(a: str, b: str) -> int:
    """Optimal-string-alignment distance: insertions, deletions, substitutions and neighbour swaps."""
    d = [[i + j if i * j == 0 else 0 for j in range(len(b) + 1)] for i in range(len(a) + 1)]
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return d[len(a)][len(b)]


# --------------------------------------------------------------------------------------------------
def load_scene(path: str | Path = DEFAULT_SCENE) -> Scene:
    """Read and check the scene file at ``path``; every error names the file, the line and the field."""
    return parse_scene_document(load_yaml(path, SceneError, "scene file"))


def parse_scene(text: str, source: str = "<scene>") -> Scene:
    """The scene in YAML ``text``; ``source`` names it in errors."""
    return parse_scene_document(parse_yaml(text, source, SceneError))


def parse_scene_document(doc: YamlDoc) -> Scene:
    top_at = At(doc)
    top = _mapping(doc.data, top_at, ("entities",), ("name",))
    name = top.get("name", Path(doc.source).stem)
    if not isinstance(name, str):
        raise SceneError(f"{top_at / 'name'}: expected a string, got {name!r}")
    entries = top["entities"]
    if not isinstance(entries, list) or not entries:
        raise SceneError(f"{top_at / 'entities'}: expected a non-empty list of entities, got {entries!r}")
    entities = [_entity(entry, top_at / "entities" / i) for i, entry in enumerate(entries)]
    try:
        return Scene(tuple(entities), name)
    except SceneError as exc:
        raise SceneError(f"{top_at / 'entities'}: {exc}") from exc


def _entity(entry: object, at: At) -> SceneEntity:
    e = _mapping(entry, at, _ENTITY_REQUIRED, _ENTITY_OPTIONAL)
    name = _text(e["name"], at / "name")
    kind = e["kind"]
    if kind not in ENTITY_KINDS:
        raise SceneError(f"{at / 'kind'}: {kind!r} is not a kind; known kinds: {', '.join(ENTITY_KINDS)}")
    position = e["position"]
    try:
        x, y = Vector(2, unit="m").parse("position", position if isinstance(position, list) else None)
    except SettingError:
        raise SceneError(f"{at / 'position'}: expected 2 finite numbers (x, y) [m], got {position!r}") from None
    xy = (x, y)
    height = _number(e, "height", at, DEFAULT_HEIGHT_M)
    try:
        check_base_target(xy, f"entity {name!r} position")
        check_ee_target((*xy, height), "world", f"entity {name!r}")
    except InputError as exc:
        raise SceneError(f"{at / 'position'}: {exc}; the robot cannot reach it") from exc
    aliases = e.get("aliases", [])
    if not isinstance(aliases, list):
        raise SceneError(f"{at / 'aliases'}: expected a list of names, got {aliases!r}")
    body = e.get("body")
    if body is not None and not (isinstance(body, str) and body):
        raise SceneError(f"{at / 'body'}: expected a body name, got {body!r}")
    standoff = _number(e, "body_standoff", at, 0.0)
    if standoff < 0:
        raise SceneError(f"{at / 'body_standoff'}: expected a number >= 0 [m], got {standoff!r}")
    heading = e.get("heading")
    if heading is not None and not _is_number(heading):
        raise SceneError(f"{at / 'heading'}: expected a finite number [rad], got {heading!r}")
    parts = e.get("body_heights", {})
    if not isinstance(parts, dict):
        raise SceneError(f"{at / 'body_heights'}: expected a mapping of body part to height [m], got {parts!r}")
    for part, value in parts.items():
        if part not in BODY_HEIGHTS_M:
            raise SceneError(f"{at / 'body_heights' / str(part)}: {part!r} is not a body part; known: "
                             f"{', '.join(BODY_HEIGHTS_M)}")
        if not _is_number(value) or not float(value) > 0:
            raise SceneError(f"{at / 'body_heights' / str(part)}: expected a height > 0 [m], got {value!r}")
        try:
            check_ee_target((*xy, float(value)), "world", f"entity {name!r} {part} height")
        except InputError as exc:
            raise SceneError(f"{at / 'body_heights' / str(part)}: {exc}; the robot cannot reach it") from exc
    return SceneEntity(name, cast(EntityKind, kind), xy, height,
                       tuple(_text(a, at / "aliases" / i) for i, a in enumerate(aliases)), body, standoff,
                       None if heading is None else float(heading),
                       tuple((str(p), float(v)) for p, v in parts.items()))


def _mapping(value: object, at: At, required: tuple[str, ...], optional: tuple[str, ...]) -> Mapping[str, Any]:
    return mapping(value, at, required, optional, SceneError)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _number(entry: Mapping[str, Any], key: str, at: At, default: float) -> float:
    value = entry.get(key, default)
    if not _is_number(value):
        raise SceneError(f"{at / key}: expected a finite number, got {value!r}")
    return float(value)


def _text(value: object, at: At) -> str:
    if not (isinstance(value, str) and _NAME.match(value.strip()) and normalize(value)):
        raise SceneError(f"{at}: expected a name (letters, digits, spaces, '_', '-', at most 64), got {value!r}")
    return value.strip()
