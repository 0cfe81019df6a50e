"""Item 5: profile values were not checked at load: ``lease_ms: "abc"`` or ``nice: high`` gave a traceback,
``lease_ms: 1.7`` became 1 ms and flooded the log with lost-token lines, ``max_restarts: two`` loaded and
later crashed the supervisor, negative restarts and backoffs were accepted, ``hardware: "false"`` read as
true, ``--startup-timeout -5`` was accepted and a flat ``groups:`` list gave a riddle.

Now the profile is validated completely at load, by one mechanism that names the file and the line of
the bad value, and ``htmpc-stack up`` refuses it before any process starts.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from .stack import REPO, SIM_PROFILE, child_env

pytestmark = pytest.mark.slow


def _profile_with(tmp_path: Path, edit: str, value: object) -> Path:
    """The sim profile with one value replaced (``edit`` is a dotted path), written as block YAML."""
    raw = yaml.safe_load(SIM_PROFILE.read_text())
    *parents, last = edit.split(".")
    node = raw
    for key in parents:
        node = node.setdefault(key, {})
    node[last] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False, default_flow_style=False))
    return path


def _line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), start=1) if text in line)


def _up(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "stack_cli", "up", "--log-dir", str(tmp_path / "logs"),
                           *args], cwd=REPO, env=child_env(), capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize(
    "edit, value, line_text, message",
    [
        ("lease_ms", "abc", "lease_ms", r"lease_ms 'abc': expected an integer >= 500 \[ms\]"),
        ("lease_ms", 1.7, "lease_ms", r"lease_ms 1.7: expected an integer >= 500"),
        ("lease_ms", 1, "lease_ms", r"lease_ms 1: expected an integer >= 500"),
        ("processes.htmpc.nice", "high", "nice: high", r"processes.htmpc: nice 'high': expected an integer"),
        ("processes.simplant.restart.max_restarts", "two", "max_restarts: two",
         r"processes.simplant.restart: max_restarts 'two': expected an integer >= 0"),
        ("processes.simplant.restart.max_restarts", -1, "max_restarts: -1",
         r"max_restarts -1: expected an integer >= 0"),
        ("processes.simplant.restart.backoff_s", -2.0, "backoff_s: -2.0",
         r"backoff_s -2.0: expected a finite number >= 0"),
        ("processes.ur10.hardware", "false", "hardware: 'false'",
         r"processes.ur10: hardware 'false': expected true or false"),
        ("processes.ur10.settings.watchdog_s", "fast", "watchdog_s: fast",
         r"processes.ur10.settings: watchdog_s 'fast': expected a finite number"),
        ("groups", ["router", "simplant"], "- router",
         r"groups\[0\]: each group is a list of process names started together, e.g. groups: \[\[router\]"),
    ],
)
def test_bad_profile_values_are_refused_at_load_with_their_line(tmp_path, edit, value, line_text, message):
    path = _profile_with(tmp_path, edit, value)
    result = _up(tmp_path, "--profile", str(path))
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"{path}:{_line_of(path, line_text)}: " in result.stderr, result.stderr
    assert re.search(message, result.stderr), result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "logs" / "run.json").exists()  # nothing was started


def test_a_negative_startup_timeout_is_refused(tmp_path):
    result = _up(tmp_path, "--startup-timeout", "-5")
    assert result.returncode == 2 and "startup-timeout" in result.stderr, result.stderr
    assert not (tmp_path / "logs" / "run.json").exists()
