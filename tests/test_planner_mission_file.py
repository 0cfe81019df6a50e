"""planner.mission_file errors: a configuration error that names the file and the field once."""

from __future__ import annotations

from pathlib import Path

import pytest

from planner.mission_file import MissionFileError, load_mission
from stackbase.errors import ConfigError, StackError


def test_a_bad_mission_file_is_a_configuration_error_naming_the_field_once(tmp_path: Path) -> None:
    assert issubclass(MissionFileError, ConfigError) and issubclass(MissionFileError, StackError)
    path = tmp_path / "bad.yaml"
    path.write_text("tasks: [{kind: base_line, name: b, position: [1.0, 0.0], speed: fast, tolerance: 0.5}]")
    with pytest.raises(MissionFileError) as info:
        load_mission(path)
    assert str(info.value) == f"{path}:1: tasks[0].speed: expected a finite number > 0, got 'fast'"


def test_errors_point_at_the_line_of_the_bad_value(tmp_path) -> None:
    path = tmp_path / "lines.yaml"
    path.write_text("name: lines\n"
                    "tasks:\n"
                    "  - kind: base_line\n"
                    "    name: b\n"
                    "    position: [1.0, 0.0]\n"
                    "    speed: 0.5\n"
                    "    tolerance: -1\n")
    with pytest.raises(MissionFileError, match=rf"^{path}:7: tasks\[0\]\.tolerance: expected a finite number > 0"):
        load_mission(path)


@pytest.mark.parametrize(
    "task, message",
    [
        ("{kind: base_line, name: far, position: [500.0, 0.0], speed: 0.5, tolerance: 0.5}",
         r":1: tasks\[0\]\.position: target \(500, 0\) m is outside the base workspace \|x\|, \|y\| <= 10 m"),
        ("{kind: ee_target, name: high, position: [0.0, 2.0, 3.5], tolerance: 0.02}",
         r"tasks\[0\]\.position: target height 3.5 m is above the highest the EE can reach, 2.61 m"),
        ("{kind: ee_target, name: low, position: [0.0, 2.0, -0.2], tolerance: 0.02}", r"under the floor"),
        ("{kind: ee_target, name: near, position: [3.0, 0.0, 0.8], frame: base, tolerance: 0.02}",
         r"in the base frame is farther than the arm reaches, 2.31 m"),
        ("{kind: ee_target, name: away, position: [20.0, 0.0, 0.8], tolerance: 0.02}", r"beyond reach of the base"),
    ],
)
def test_unreachable_targets_are_refused_at_load(tmp_path, task: str, message: str) -> None:
    path = tmp_path / "unreachable.yaml"
    path.write_text(f"tasks: [{task}]\n")
    with pytest.raises(MissionFileError, match=message) as info:
        load_mission(path)
    assert "the robot cannot reach it" in str(info.value)


def test_the_shipped_missions_are_reachable() -> None:
    from planner.node import MISSIONS_DIR

    missions = sorted(MISSIONS_DIR.glob("*.yaml"))
    assert missions
    for path in missions:
        assert len(load_mission(path)) > 0
