"""The recorder in every run: the profile the CLI runs, the supervisor with it, ``htmpc-stack info``."""

from __future__ import annotations

import json
import os
import textwrap
from pathlib import Path

import pytest
from helpers import free_port, wait_until
from test_recordings_writer import write_run

from htmpc_stack.keys import Keys
from htmpc_stack.profile import ProfileError, load_profile
from htmpc_stack.profile_recorder import recording_files, recording_profile
from htmpc_stack.profiles import packaged_profile
from htmpc_stack.supervisor import Supervisor
from recordings.reader import read_recording
from stack_cli.main import main

FIXTURES = Path(__file__).parent / "fixtures"
SIM = packaged_profile("sim")


def test_up_and_demo_run_the_sim_profile_with_a_recorder_right_after_the_router(tmp_path):
    profile = recording_profile(load_profile(SIM), record=True)
    assert profile.groups[:3] == (("router",), ("recorder",), ("simplant",))
    assert profile.process("recorder").module == "recordings.recorder"
    assert profile.path == SIM  # the user's file: errors name its lines; the recorder runs on its defaults
    assert {n: p.settings for n, p in profile.processes.items() if n != "recorder"} == {
        n: p.settings for n, p in load_profile(SIM).processes.items()}
    assert recording_profile(profile, record=True) is profile  # already recorded
    bare = recording_profile(profile, record=False)  # --no-record
    assert "recorder" not in bare.processes and bare.groups == load_profile(SIM).groups
    assert recording_profile(load_profile(SIM), record=False) == load_profile(SIM)


def test_a_process_already_called_recorder_is_an_error(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(textwrap.dedent(f"""\
        robot: mm1
        router: tcp/127.0.0.1:{free_port()}
        groups: [[router], [recorder]]
        processes:
          router: {{module: htmpc_stack.router}}
          recorder: {{module: something.else}}
        """))
    with pytest.raises(ProfileError, match="called 'recorder'"):
        recording_profile(load_profile(path), record=True)


def test_the_supervisor_runs_the_recorder_first_and_its_file_has_the_run(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(FIXTURES), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("HTMPC_RECORD_DIR", str(tmp_path / "rec"))
    path = tmp_path / "p.yaml"
    path.write_text(textwrap.dedent(f"""\
        robot: testbot
        router: tcp/127.0.0.1:{free_port()}
        lease_ms: 1000
        groups: [[router], [a]]
        processes:
          router: {{module: htmpc_stack.router}}
          a: {{module: supervised_dummy}}
        """))
    profile = recording_profile(load_profile(path), record=True)
    sup = Supervisor(profile, tmp_path / "logs", startup_timeout_s=60)
    sup.start()
    try:
        files = recording_files(profile, sup.run_id)
        assert [f.name for f in files] == [f"{sup.run_id}-0.mcap"]
        status_a = Keys("testbot").status("a")
        wait_until(lambda: read_recording(files[0]).counts().get(status_a, 0) >= 2, "a's status in the recording",
                   timeout_s=60.0)
    finally:
        sup.stop()
    recording = read_recording(files[0])
    assert recording.truncated is None
    assert recording.metadata["run"]["run_id"] == sup.run_id
    assert recording.metadata["profile"]["path"] == str(path.resolve())
    assert json.loads(recording.metadata["settings"]["recorder"])["flush_interval_s"] == 1.0  # its defaults
    assert recording.counts()[Keys("testbot").status("recorder")] >= 1
    statuses = [m for m in recording.messages if m.topic == status_a]
    # From a's start (its first status or, if that put raced a's discovery of the recorder, the next one) to its
    # end: the recorder stops after the groups started after it.
    assert statuses[0].sequence <= 1
    assert b'"state":"stopping"' in statuses[-1].data


def test_info_describes_a_file_says_truncated_and_reports_corruption(tmp_path, capsys):
    writer, _ = write_run(tmp_path, n=1000, chunk_size=4096)
    writer.flush()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(writer.path.read_bytes())
    (path,) = writer.close()
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "finished" in out and Keys("mm1").state_base_pose in out and "BasePose" in out
    assert "2000 messages" in out and "metadata run:" in out and "run_id: rtest" in out
    assert main(["info", str(cut)]) == 0
    assert "TRUNCATED" in capsys.readouterr().out
    data = bytearray(path.read_bytes())
    data[400] ^= 0xFF  # inside the first chunk
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data)
    assert main(["info", str(bad)]) == 1
    captured = capsys.readouterr()
    assert "bad.mcap: corrupted" in captured.err and "byte offset" in captured.err
