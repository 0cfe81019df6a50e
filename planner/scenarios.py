"""The paper's task-space scenarios (REFERENCE.md, "Delivery tasks"): waypoints only, no controller."""

from __future__ import annotations

from planner.architectures import EEWaypoint

DELIVERY_EE_TARGETS: tuple[tuple[float, float, float], ...] = ((0.0, 2.0, 0.8), (2.5, -1.0, 0.8), (-2.5, -1.0, 0.8))
"""EE targets of the three people served, in serving order, world [m]."""
DELIVERY_ST_HEADINGS: tuple[float, ...] = (0.0, -1.57, 1.57)
"""Base headings of the single-task baseline at each person [rad] (the authors' values)."""
DELIVERY_CHAIRS: tuple[tuple[float, float], ...] = ((0.0, -3.0), (-3.25, -1.0), (-3.25, 1.0), (0.0, 3.0),
                                                    (3.25, 1.0), (3.25, -1.0))
"""Chair positions of the delivery scene, world (x, y) [m]."""

PATH_TEST_START = (0.0, 0.0)
"""Architecture path test (Fig. 10): base start and line end [m]."""
PATH_TEST_LINE_END = (3.0, 0.0)
PATH_TEST_EE1_XY = (1.5, -2.0)
"""EE waypoint 1 (x, y) [m]; its height is one of ``PATH_TEST_EE1_HEIGHTS`` [m]."""
PATH_TEST_EE1_HEIGHTS: tuple[float, ...] = (0.8, 2.0, 1.8, 2.4)
PATH_TEST_EE2 = (3.5, -1.0, 1.0)
"""EE waypoint 2 [m]."""


def delivery_waypoints(rounds: int = 4) -> list[EEWaypoint]:
    """The delivery EE waypoints for ``rounds`` rounds, named ``ee_<round>_<person>`` (1-based)."""
    return [EEWaypoint(target, name=f"ee_{r + 1}_{p + 1}")
            for r in range(rounds) for p, target in enumerate(DELIVERY_EE_TARGETS)]


def delivery_headings(rounds: int = 4) -> list[float]:
    """ST-Arch base headings matching :func:`delivery_waypoints` [rad]."""
    return list(DELIVERY_ST_HEADINGS) * rounds
