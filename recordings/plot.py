"""Figures of one recording (``htmpc-stack plot FILE --out DIR``), in the look of the experiments' figures.

PNG files (each only if the recording has its data; :func:`plot_recording` says why one is not drawn, or drawn
without a part, naming the message type, its channel and, for messages older than today's, the field that fails):

- ``task_errors.png``: each window task's position error over time (ControllerStatus ``task_errors_m`` by
  ``window_ids``), with its tolerance when the task windows give it;
- ``base_path.png``: the base path (BasePose x, y) and the targets of the task windows (TaskWindow tasks:
  the last point of each reference; base targets as crosses, end-effector targets as circles);
- ``solve_times.png``: ControllerStatus ``solve_time_ms`` over time;
- ``deadline_misses.png``: deadline misses since start of each node (NodeStatus) and of the controller
  (ControllerStatus).

Time is the message stamp (``stamp_ns``) from the first stamp of the recording [s]. The look follows
``experiments/figures.py`` (Agg backend, 8 x 5 in, tight layout, 110 dpi, matplotlib's default cycle), kept
here rather than imported: the bus layer's command line loads this module, and the bus layer never imports
the experiments (import-linter).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

from stackbase.units import NS_PER_S

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from htmpc_stack.messages import (  # noqa: E402
    MESSAGE_TYPES,
    BasePose,
    ControllerStatus,
    Message,
    MessageError,
    NodeStatus,
    TaskWindow,
    decode,
)
from recordings.source import RecordingUnreadableError, iter_recorded  # noqa: E402

FIGURE_SIZE = (8, 5)
DPI = 110


def _save(fig: Figure, path: Path) -> Path:
    """As ``experiments.figures.save``: tight layout, 110 dpi PNG, figure closed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _new(size: tuple[float, float] = FIGURE_SIZE) -> tuple[Figure, Any]:
    return plt.subplots(1, 1, figsize=size)


CHANNELS: dict[type[Message], str] = {ControllerStatus: "ctrl/status", BasePose: "state/base/pose",
                                      TaskWindow: "plan/tasks", NodeStatus: "status/<node>"}
"""The messages the figures use and the channel (after the robot's key root) that carries each."""


@dataclass
class Undecodable:
    """Messages of one type the recording holds but today's messages do not decode (an older recording)."""

    count: int
    topics: set[str]
    error: str
    """The first one's decode error: the field that fails."""


class RecordingData:
    """The messages the figures use, decoded from a recording."""

    def __init__(self) -> None:
        self.t0: int | None = None
        self.status: list[ControllerStatus] = []
        self.poses: list[BasePose] = []
        self.windows: list[TaskWindow] = []
        self.nodes: dict[str, list[NodeStatus]] = defaultdict(list)
        self.skipped = 0
        self.undecodable: dict[type[Message], Undecodable] = {}

    def add(self, schema_name: str, data: bytes, topic: str = "?") -> None:
        cls = MESSAGE_TYPES.get(schema_name)
        if cls is None or cls not in CHANNELS:
            return
        try:
            message = decode(data, cls)
        except MessageError as exc:
            self.skipped += 1
            bad = self.undecodable.setdefault(cls, Undecodable(0, set(), str(exc)))
            bad.count += 1
            bad.topics.add(topic)
            return
        self.t0 = message.stamp_ns if self.t0 is None else min(self.t0, message.stamp_ns)
        if isinstance(message, ControllerStatus):
            self.status.append(message)
        elif isinstance(message, BasePose):
            self.poses.append(message)
        elif isinstance(message, TaskWindow):
            self.windows.append(message)
        elif isinstance(message, NodeStatus):
            self.nodes[message.node].append(message)

    def seconds(self, stamp_ns: int) -> float:
        return (stamp_ns - (self.t0 or 0)) / NS_PER_S

    def has(self, cls: type[Message]) -> bool:
        return bool({ControllerStatus: self.status, BasePose: self.poses, TaskWindow: self.windows,
                     NodeStatus: self.nodes}[cls])

    def why_missing(self, cls: type[Message]) -> str:
        """Why the recording gives no ``cls`` messages: none on its channel, or none that decodes (and why)."""
        name = cls.__name__
        bad = self.undecodable.get(cls)
        if bad is None:
            return f"no {name} message in the recording (channel .../{CHANNELS[cls]})"
        topics = ", ".join(sorted(bad.topics))
        return (f"none of its {bad.count} {name} messages on {topics} decodes with today's {name} ({bad.error}): "
                "a recording older than the message")


def load(path: str | Path) -> RecordingData:
    data = RecordingData()
    for m in iter_recorded(path):
        data.add(m.schema_name, m.data, m.topic)
    return data


def plot_task_errors(data: RecordingData, path: Path) -> Path:
    series: dict[str, tuple[list[float], list[float]]] = {}
    for s in sorted(data.status, key=lambda m: m.stamp_ns):
        for task, error in zip(s.window_ids, s.task_errors_m, strict=True):
            ts, es = series.setdefault(task, ([], []))
            ts.append(data.seconds(s.stamp_ns))
            es.append(error)
    tolerance = {t.id: t.tolerance_m for w in data.windows for t in w.tasks}
    fig, ax = _new()
    for task, (ts, es) in series.items():
        (line,) = ax.plot(ts, es, lw=1.5, label=task)
        if task in tolerance:
            ax.axhline(tolerance[task], color=line.get_color(), ls=":", lw=1.0)
    ax.set(xlabel="time [s]", ylabel="position error [m]", title="Task errors (dotted: tolerance)")
    ax.grid(alpha=0.3)
    if series:
        ax.legend(loc="upper right")
    return _save(fig, path)


def plot_base_path(data: RecordingData, path: Path) -> Path:
    fig, ax = _new(size=(8, 6))
    if data.poses:
        poses = sorted(data.poses, key=lambda m: m.stamp_ns)
        ax.plot([p.x for p in poses], [p.y for p in poses], color="tab:blue", lw=1.5, label="base path")
        ax.plot(poses[0].x, poses[0].y, "o", color="tab:blue", ms=5, label="start")
    targets: dict[str, tuple[str, tuple[float, ...]]] = {}
    for w in data.windows:
        for t in w.tasks:
            targets[t.id] = (t.kind, t.reference.points[-1])
    for task, (kind, point) in targets.items():
        marker = "o" if kind == "ee" else "x"  # base and base_pose targets
        ax.plot(point[0], point[1], marker, color="tab:red", ms=8, mfc="none" if kind == "ee" else None)
        ax.annotate(task, (point[0], point[1]), textcoords="offset points", xytext=(5, 5), fontsize=8)
    if targets:
        ax.plot([], [], "x", color="tab:red", label="base target")
        ax.plot([], [], "o", color="tab:red", mfc="none", label="EE target (x, y)")
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Base path and targets")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    return _save(fig, path)


def plot_solve_times(data: RecordingData, path: Path) -> Path:
    status = sorted(data.status, key=lambda m: m.stamp_ns)
    fig, ax = _new()
    ax.plot([data.seconds(s.stamp_ns) for s in status], [s.solve_time_ms for s in status], color="tab:blue", lw=1.0)
    ax.set(xlabel="time [s]", ylabel="solve time [ms]", title="Controller solve times")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_deadline_misses(data: RecordingData, path: Path) -> Path:
    fig, ax = _new()
    for node, reports in sorted(data.nodes.items()):
        reports = sorted(reports, key=lambda m: m.stamp_ns)
        ax.step([data.seconds(r.stamp_ns) for r in reports], [r.deadline_misses for r in reports], where="post",
                lw=1.5, label=f"{node} (NodeStatus)")
    if data.status:
        status = sorted(data.status, key=lambda m: m.stamp_ns)
        ax.step([data.seconds(s.stamp_ns) for s in status], [s.deadline_misses for s in status], where="post",
                lw=1.5, ls="--", color="black", label="controller (ControllerStatus)")
    ax.set(xlabel="time [s]", ylabel="deadline misses since start", title="Deadline misses")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    return _save(fig, path)


@dataclass(frozen=True)
class FigureSpec:
    """One figure: its file, how it is drawn, and what each message type gives it (``needed``: not drawn
    without it; otherwise it is drawn with what there is, as long as one of its inputs is there)."""

    name: str
    draw: Callable[[RecordingData, Path], Path]
    inputs: tuple[tuple[type[Message], str], ...]
    needed: tuple[type[Message], ...] = ()


FIGURES = (
    FigureSpec("task_errors.png", plot_task_errors,
               ((ControllerStatus, "the task errors"), (TaskWindow, "the tolerances")), needed=(ControllerStatus,)),
    FigureSpec("base_path.png", plot_base_path, ((BasePose, "the base path"), (TaskWindow, "the task targets"))),
    FigureSpec("solve_times.png", plot_solve_times, ((ControllerStatus, "the solve times"),),
               needed=(ControllerStatus,)),
    FigureSpec("deadline_misses.png", plot_deadline_misses,
               ((NodeStatus, "the nodes' misses"), (ControllerStatus, "the controller's misses"))),
)


@dataclass
class PlotResult:
    """What :func:`plot_recording` did: the files written, and one warning per figure not drawn or drawn
    without a part (its file name, then what is missing and why)."""

    written: list[Path] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def plot_recording(path: str | Path, out: Path) -> PlotResult:
    """Write the figures of the recording at ``path`` into ``out``. Raises RecordingUnreadableError for an
    unreadable file or one with nothing to plot."""
    data = load(path)
    result = PlotResult()
    for figure in FIGURES:
        missing = [(cls, part) for cls, part in figure.inputs if not data.has(cls)]
        blocking = [(cls, part) for cls, part in missing if cls in figure.needed]
        if blocking or len(missing) == len(figure.inputs):
            why = "; ".join(f"{part}: {data.why_missing(cls)}" for cls, part in blocking or missing)
            result.warnings.append(f"{figure.name} not drawn: {why}")
            continue
        result.written.append(figure.draw(data, out / figure.name))
        result.warnings += [f"{figure.name} drawn without {part}: {data.why_missing(cls)}" for cls, part in missing]
    if not result.written:
        raise RecordingUnreadableError(f"{path}: nothing to plot (no ControllerStatus, BasePose, TaskWindow or "
                                       "NodeStatus messages)\n  " + "\n  ".join(result.warnings))
    return result
