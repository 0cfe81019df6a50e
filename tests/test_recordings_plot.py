"""Plot (recordings/plot.py, ``htmpc-stack plot``): one PNG per figure for a recording with every kind, and a
warning for each figure it cannot draw (or draws without a part), naming the message, its channel and why."""

from __future__ import annotations

import json
from pathlib import Path

from recording_files import KEYS, T0, arm, controller_status, mission_recording, pose, write_recording

from recordings.plot import plot_recording
from stack_cli.main import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIGURES = {"task_errors.png", "base_path.png", "solve_times.png", "deadline_misses.png"}
SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "samples" / "delivery-sim.mcap"


def test_every_figure_is_written(tmp_path):
    path = mission_recording(tmp_path / "r.mcap")
    result = plot_recording(path, tmp_path / "plots")
    assert {p.name for p in result.written} == FIGURES and result.warnings == []
    for p in result.written:
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 5000


def test_cli(tmp_path, capsys):
    path = mission_recording(tmp_path / "r.mcap")
    assert main(["plot", str(path), "--out", str(tmp_path / "out")]) == 0
    out, err = capsys.readouterr()
    assert {line.rsplit("/", 1)[-1] for line in out.split()} == FIGURES and err == ""
    nothing = write_recording(tmp_path / "arm.mcap", [(KEYS.state_arm_joints, arm(T0), T0)])
    assert main(["plot", str(nothing), "--out", str(tmp_path / "none")]) == 2
    assert "nothing to plot" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "missing.mcap")]) == 2


def test_a_recording_without_solve_times_says_which_figures_it_could_not_draw(tmp_path, capsys):
    path = mission_recording(tmp_path / "r.mcap", drop_key=KEYS.ctrl_status)
    assert main(["plot", str(path), "--out", str(tmp_path / "out")]) == 0
    out, err = capsys.readouterr()
    assert {line.rsplit("/", 1)[-1] for line in out.split()} == {"base_path.png", "deadline_misses.png"}
    warnings = err.splitlines()
    assert warnings == [
        "htmpc-stack plot: warning: task_errors.png not drawn: the task errors: no ControllerStatus message in the "
        "recording (channel .../ctrl/status)",
        "htmpc-stack plot: warning: solve_times.png not drawn: the solve times: no ControllerStatus message in the "
        "recording (channel .../ctrl/status)",
        "htmpc-stack plot: warning: deadline_misses.png drawn without the controller's misses: no ControllerStatus "
        "message in the recording (channel .../ctrl/status)"], err


def test_messages_older_than_todays_are_named_with_the_field_that_fails(tmp_path):
    """As the sample of issue 21 was: its ControllerStatus lacked a field today's has; the figure is not drawn
    and the warning names the channel and the field."""
    old = json.loads(controller_status(T0).encode())
    del old["solve_time_ms"]
    entries = [(KEYS.state_base_pose, pose(T0), T0), (KEYS.ctrl_status, json.dumps(old).encode(), T0 + 1)]
    path = write_recording(tmp_path / "old.mcap", entries, schema_names={KEYS.ctrl_status: "ControllerStatus"})
    result = plot_recording(path, tmp_path / "out")
    assert [p.name for p in result.written] == ["base_path.png"]
    solve = next(w for w in result.warnings if w.startswith("solve_times.png"))
    assert solve == (f"solve_times.png not drawn: the solve times: none of its 1 ControllerStatus messages on "
                     f"{KEYS.ctrl_status} decodes with today's ControllerStatus (ControllerStatus.solve_time_ms: "
                     "missing): a recording older than the message")
    assert any(w.startswith("base_path.png drawn without the task targets: no TaskWindow") for w in result.warnings)



def test_the_shipped_sample_draws_all_four_figures(tmp_path):
    """The sample made with today's recorder (``make sample``); the one before issue 23 drew two, silently."""
    result = plot_recording(SAMPLE, tmp_path / "out")
    assert {p.name for p in result.written} == FIGURES and result.warnings == [], result.warnings
