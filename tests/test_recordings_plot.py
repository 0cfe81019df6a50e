"""Plot (recordings/plot.py, ``htmpc-stack plot``): one PNG per figure for a recording with every kind."""

from __future__ import annotations

from recording_files import KEYS, T0, arm, mission_recording, write_recording

from recordings.plot import plot_recording
from stack_cli.main import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = {"task_errors.png", "base_path.png", "solve_times.png", "deadline_misses.png"}


def test_every_figure_is_written(tmp_path):
    path = mission_recording(tmp_path / "r.mcap")
    written = plot_recording(path, tmp_path / "plots")
    assert {p.name for p in written} == FIGURES
    for p in written:
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000


def test_cli(tmp_path, capsys):
    path = mission_recording(tmp_path / "r.mcap")
    assert main(["plot", str(path), "--out", str(tmp_path / "out")]) == 0
    assert {line.rsplit("/", 1)[-1] for line in capsys.readouterr().out.split()} == FIGURES
    nothing = write_recording(tmp_path / "arm.mcap", [(KEYS.state_arm_joints, arm(T0), T0)])
    assert main(["plot", str(nothing), "--out", str(tmp_path / "none")]) == 2
    assert "nothing to plot" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "missing.mcap")]) == 2
