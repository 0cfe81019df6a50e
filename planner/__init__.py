"""Task-space motion planning for sequential mobile manipulation: missions, the two architectures, the
task window. Pure library (no I/O), shared by the planner process and the experiments."""

from planner.architectures import (
    Architecture,
    EEWaypoint,
    HierarchicalTaskArchitecture,
    SingleTaskArchitecture,
    passing_waypoint,
    standoff_point,
)
from planner.mission import (
    ActiveTask,
    BaseLine,
    BasePoseTarget,
    Completion,
    EETarget,
    Measurement,
    Mission,
    TaskSpec,
)
from planner.window import WindowStatus, WindowTracker

__all__ = [
    "ActiveTask",
    "Architecture",
    "BaseLine",
    "BasePoseTarget",
    "Completion",
    "EETarget",
    "EEWaypoint",
    "HierarchicalTaskArchitecture",
    "Measurement",
    "Mission",
    "SingleTaskArchitecture",
    "TaskSpec",
    "WindowTracker",
    "WindowStatus",
    "passing_waypoint",
    "standoff_point",
]
