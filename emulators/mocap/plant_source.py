"""Body sources for the mocap emulators: simplant over the bus (:class:`PlantBodySource`) and a trajectory file
(:class:`TrajectoryBodySource`, for tests and stand-alone runs).

:class:`PlantBodySource` captures, each frame, the newest ``plant/state/base`` (PlantBaseState: x, y, yaw) as
the rigid body ``base_name`` at position (x, y, ``marker_height_m``) with the quaternion of the yaw about z,
and the newest pose of every ``plant/bodies/<name>`` (TrackedBody). Ids: the base 1, the other bodies 2, 3, ...
in the order they first appear (stable for the run). Nothing is captured before the plant's first base state.
"""

from __future__ import annotations

import csv
import math
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from emulators.mocap.source import CaptureFrame, RigidBodySample
from htmpc_stack.messages import PlantBaseState, TrackedBody
from htmpc_stack.node import Latest
from stackbase.errors import ConfigError

BASE_ID = 1
COLUMNS = ("t", "name", "x", "y", "z", "qx", "qy", "qz", "qw")


class PlantBodySource:
    """``base``: subscription to ``plant/state/base``; ``bodies``: to ``plant/bodies/*`` (see the module)."""

    def __init__(self, base: Latest[PlantBaseState], bodies: Latest[TrackedBody], *, base_name: str = "base",
                 marker_height_m: float = 0.0) -> None:
        self._base = base
        self._bodies = bodies
        self._base_name = base_name
        self._height = float(marker_height_m)
        self._ids: dict[str, int] = {base_name: BASE_ID}
        self._ids_lock = threading.Lock()  # a server's command thread lists the bodies while its data thread captures
        self._number = 0

    def bodies(self) -> Sequence[tuple[str, int]]:
        for body in self._bodies.by_key().values():
            self._id(body.name)
        with self._ids_lock:
            return list(self._ids.items())

    def _id(self, name: str) -> int:
        with self._ids_lock:
            if name not in self._ids:
                self._ids[name] = max(self._ids.values()) + 1
            return self._ids[name]

    def capture(self, now_ns: int) -> CaptureFrame | None:
        base = self._base.get()
        if base is None:
            return None
        half = 0.5 * base.yaw
        samples = [RigidBodySample(self._base_name, BASE_ID, (base.x, base.y, self._height),
                                   (0.0, 0.0, math.sin(half), math.cos(half)))]
        for body in sorted(self._bodies.by_key().values(), key=lambda b: b.name):
            if body.name == self._base_name:
                continue
            px, py, pz = body.position
            qx, qy, qz, qw = body.quaternion
            samples.append(RigidBodySample(body.name, self._id(body.name), (px, py, pz), (qx, qy, qz, qw)))
        frame = CaptureFrame(self._number, now_ns, tuple(samples))
        self._number += 1
        return frame


class TrajectoryFileError(ConfigError):
    """A trajectory file that cannot be read: the message names the file and the line."""


@dataclass(frozen=True)
class _Row:
    t: float
    position: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]


class TrajectoryBodySource:
    """Poses from a trajectory file: rows ``t, name, x, y, z, qx, qy, qz, qw`` (t [s] from the first capture,
    world frame, metres, unit quaternions); CSV with that header line, or YAML, a list of mappings with those
    keys. Between rows of a body its position is interpolated linearly and its orientation by normalised
    linear interpolation; before its first row a body holds that row, after its last the last (``loop``:
    the trajectory restarts after its last time). Ids 1, 2, ... in order of first appearance."""

    def __init__(self, path: str | Path, *, loop: bool = False) -> None:
        self.path = Path(path)
        self.loop = loop
        self._tracks: dict[str, list[_Row]] = {}
        for line, values in self._rows():
            self._tracks.setdefault(values[0], []).append(self._row(line, values))
        if not self._tracks:
            raise TrajectoryFileError(f"{self.path}: no samples")
        for rows in self._tracks.values():
            rows.sort(key=lambda r: r.t)
        self._duration = max(rows[-1].t for rows in self._tracks.values())
        self._start_ns: int | None = None
        self._number = 0

    def _rows(self) -> list[tuple[int, tuple[str, ...]]]:
        try:
            text = self.path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise TrajectoryFileError(f"{self.path}: cannot read the trajectory ({error})") from None
        if self.path.suffix.lower() in (".yaml", ".yml"):
            return self._yaml_rows(text)
        reader = csv.reader(text.splitlines())
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != COLUMNS:
            raise TrajectoryFileError(f"{self.path}:1: expected the header {','.join(COLUMNS)}, got {header}")
        rows = []
        for values in reader:
            if not values or values[0].lstrip().startswith("#"):
                continue
            if len(values) != len(COLUMNS):
                raise TrajectoryFileError(f"{self.path}:{reader.line_num}: expected {len(COLUMNS)} values "
                                          f"({','.join(COLUMNS)}), got {len(values)}")
            rows.append((reader.line_num, (values[1].strip(), values[0], *values[2:])))
        return rows

    def _yaml_rows(self, text: str) -> list[tuple[int, tuple[str, ...]]]:
        try:
            root = yaml.compose(text)
        except yaml.YAMLError as error:
            mark = getattr(error, "problem_mark", None)
            where = f":{mark.line + 1}" if mark is not None else ""
            raise TrajectoryFileError(f"{self.path}{where}: not YAML ({error})") from None
        if not isinstance(root, yaml.SequenceNode):
            line = root.start_mark.line + 1 if root is not None else 1
            raise TrajectoryFileError(f"{self.path}:{line}: expected a list of samples ({', '.join(COLUMNS)})")
        rows = []
        for node in root.value:
            line = node.start_mark.line + 1
            if not isinstance(node, yaml.MappingNode):
                raise TrajectoryFileError(f"{self.path}:{line}: a sample must be a mapping of {', '.join(COLUMNS)}")
            item = {key.value: value for key, value in node.value}
            if set(item) != set(COLUMNS) or not all(isinstance(v, yaml.ScalarNode) for v in item.values()):
                raise TrajectoryFileError(f"{self.path}:{line}: a sample needs exactly the keys {', '.join(COLUMNS)} "
                                          f"with plain values, got {sorted(item)}")
            rows.append((line, (item["name"].value, *(item[c].value for c in COLUMNS if c != "name"))))
        return rows

    def _row(self, line: int, values: tuple[str, ...]) -> _Row:
        name, *numbers = values
        if not name:
            raise TrajectoryFileError(f"{self.path}:{line}: empty body name")
        try:
            t, x, y, z, qx, qy, qz, qw = (float(v) for v in numbers)
        except ValueError as error:
            raise TrajectoryFileError(f"{self.path}:{line}: {error}") from None
        if not all(math.isfinite(v) for v in (t, x, y, z, qx, qy, qz, qw)) or t < 0:
            raise TrajectoryFileError(f"{self.path}:{line}: values must be finite and t >= 0")
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        if abs(norm - 1.0) > 1e-3:
            raise TrajectoryFileError(f"{self.path}:{line}: quaternion norm {norm:.6g} is not 1")
        return _Row(t, (x, y, z), (qx / norm, qy / norm, qz / norm, qw / norm))

    def bodies(self) -> Sequence[tuple[str, int]]:
        return [(name, i + 1) for i, name in enumerate(self._tracks)]

    def capture(self, now_ns: int) -> CaptureFrame | None:
        if self._start_ns is None:
            self._start_ns = now_ns
        t = (now_ns - self._start_ns) / 1e9
        if self.loop and self._duration > 0:
            t = math.fmod(t, self._duration)
        samples = tuple(RigidBodySample(name, body_id, *self.pose(name, t)) for name, body_id in self.bodies())
        frame = CaptureFrame(self._number, now_ns, samples)
        self._number += 1
        return frame

    def pose(self, name: str, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """Body ``name``'s pose at ``t`` [s] of the trajectory."""
        rows = self._tracks[name]
        if t <= rows[0].t:
            return rows[0].position, rows[0].quaternion
        for a, b in zip(rows, rows[1:], strict=False):
            if a.t <= t <= b.t:
                s = (t - a.t) / (b.t - a.t) if b.t > a.t else 1.0
                pa, pb = a.position, b.position
                qa, qb = a.quaternion, b.quaternion
                sign = -1.0 if sum(x * y for x, y in zip(qa, qb, strict=True)) < 0 else 1.0
                q = [(1 - s) * x + s * sign * y for x, y in zip(qa, qb, strict=True)]
                norm = math.sqrt(sum(v * v for v in q))
                return ((pa[0] + s * (pb[0] - pa[0]), pa[1] + s * (pb[1] - pa[1]), pa[2] + s * (pb[2] - pa[2])),
                        (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm))
        return rows[-1].position, rows[-1].quaternion
