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
    BasePose,
    Completion,
    EETarget,
    Measurement,
    Mission,
    TaskSpec,
)
from planner.window import TaskWindow, WindowStatus

__all__ = [
    "ActiveTask",
    "Architecture",
    "BaseLine",
    "BasePose",
    "Completion",
    "EETarget",
    "EEWaypoint",
    "HierarchicalTaskArchitecture",
    "Measurement",
    "Mission",
    "SingleTaskArchitecture",
    "TaskSpec",
    "TaskWindow",
    "WindowStatus",
    "passing_waypoint",
    "standoff_point",
]
