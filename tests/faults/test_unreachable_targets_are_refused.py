"""Item 6: mission files were not checked against the robot: a base target at x = 500 m loaded, then
crashed the planner mid-mission; an EE target at z = 3.5 m was accepted and tried until the timeout.

Now every target is checked against the robot description's workspace when the mission loads, and
``htmpc-stack demo`` refuses the mission before any process starts, naming the file, the line and the
bound the target breaks.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from .stack import REPO, SIM_PROFILE, child_env

pytestmark = pytest.mark.slow

DELIVERY = REPO / "planner" / "missions" / "delivery.yaml"


def _mission_with(tmp_path: Path, task: int, position: list[float]) -> Path:
    raw = yaml.safe_load(DELIVERY.read_text())
    raw["tasks"][task]["position"] = position
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _profile_running(tmp_path: Path, mission: Path) -> Path:
    raw = yaml.safe_load(SIM_PROFILE.read_text())
    raw["processes"]["planner"]["settings"]["mission"] = str(mission)
    path = tmp_path / "profile.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


@pytest.mark.parametrize(
    "task, position, message",
    [
        (0, [500.0, 0.0], r"tasks\[0\]\.position: target \(500, 0\) m is outside the base workspace"),
        (1, [0.0, 2.0, 3.5], r"tasks\[1\]\.position: target height 3.5 m is above the highest the EE can reach"),
    ],
)
def test_unreachable_targets_are_refused_before_anything_starts(tmp_path, task, position, message):
    import re

    mission = _mission_with(tmp_path, task, position)
    profile = _profile_running(tmp_path, mission)
    result = subprocess.run([sys.executable, "-m", "stack_cli", "demo", "--profile", str(profile),
                             "--log-dir", str(tmp_path / "logs"), "--timeout", "30"], cwd=REPO, env=child_env(),
                            capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert result.returncode == 2, result.stdout + result.stderr
    assert re.search(message, result.stderr), result.stderr
    assert f"{mission}:" in result.stderr and "the robot cannot reach it" in result.stderr
    assert "nothing was started" in result.stderr
    assert not (tmp_path / "logs" / "run.json").exists()
