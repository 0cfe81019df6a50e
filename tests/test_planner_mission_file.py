"""planner.mission_file errors: a configuration error that names the file and the field once."""

from __future__ import annotations

from pathlib import Path

import pytest

from mm_description.errors import ConfigError, StackError
from planner.mission_file import MissionFileError, load_mission


def test_a_bad_mission_file_is_a_configuration_error_naming_the_field_once(tmp_path: Path) -> None:
    assert issubclass(MissionFileError, ConfigError) and issubclass(MissionFileError, StackError)
    path = tmp_path / "bad.yaml"
    path.write_text("tasks: [{kind: base_line, name: b, position: [1.0, 0.0], speed: fast, tolerance: 0.5}]")
    with pytest.raises(MissionFileError) as info:
        load_mission(path)
    assert str(info.value) == f"{path}: tasks[0].speed: expected a finite number > 0, got 'fast'"
